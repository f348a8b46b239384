"""`scooplab report` stays fast where it can (bench/bench_report.py times it over 15,600 trials): the report's
command imports no plotting stack, a report re-run over an unchanged run does not draw its figures again
(`scooplab.report.figure_cache`), while any change to what a figure shows draws it again, and it imports no
scipy when the tests' results are kept beside the report (`scooplab.report.stats_memo`)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from scooplab.cli import main
from scooplab.log.mcap_io import read_trial, write_trial
from scooplab.report.figure_cache import CACHE_NAME

ROOT = Path(__file__).resolve().parents[1]
PNGS = ("fig5_success_vs_offset.png", "generic_success_vs_offset_mm.png")
HEAVY = ("matplotlib", "scipy.stats", "scipy.special", "pyarrow.parquet", "optuna", "rerun", "rich.console")

_PROBE = """
import sys
from scooplab.cli import main
try:
    main(sys.argv[1:], standalone_mode=False)
finally:
    print("IMPORTED:" + ",".join(m for m in {heavy!r} if m in sys.modules), file=sys.stderr)
"""


def _python(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env, cwd=ROOT)


def _imported(r: subprocess.CompletedProcess) -> list[str]:
    line = [x for x in r.stderr.splitlines() if x.startswith("IMPORTED:")][-1]
    return [m for m in line[len("IMPORTED:"):].split(",") if m]


def _report(run: Path) -> tuple[str, dict[str, tuple[int, bytes]]]:
    r = CliRunner().invoke(main, ["report", str(run)])
    assert r.exit_code == 0, r.output
    pngs = {n: ((run / "report" / n).stat().st_mtime_ns, (run / "report" / n).read_bytes()) for n in PNGS}
    return r.output, pngs


#: What `scooplab report RUN_DIR` imports to make a paper's report, figures included (drawn or not).
REPORT_PATH = ("scooplab.cli", "scooplab.report.command", "scooplab.report.summary", "scooplab.report.generic",
               "scooplab.experiments.tactile.report.tactile", "scooplab.experiments.tactile.report.tactile_figures",
               "scooplab.experiments.scooping.report.scooping",
               "scooplab.experiments.scooping.report.scooping_figures")


def test_importing_the_report_imports_no_plotting_stack():
    code = f"import sys, {', '.join(REPORT_PATH)}; print(sorted(m for m in {HEAVY!r} if m in sys.modules))"
    r = _python("-c", code)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]", r.stdout


@pytest.mark.slow
def test_a_warm_report_draws_no_figure_and_imports_no_matplotlib(run_copy):
    run, _ = run_copy
    first, pngs = _report(run)
    assert all(b[:8] == b"\x89PNG\r\n\x1a\n" for _, b in pngs.values())
    # a fresh process over the unchanged run: the same text, the figures left as they were, matplotlib unused
    r = _python("-c", _PROBE.format(heavy=HEAVY), "report", str(run))
    assert r.returncode == 0, r.stderr
    assert r.stdout == first
    # nor scipy: the tests' results were kept beside the report (scooplab.report.stats_memo)
    assert not {"matplotlib", "scipy.stats", "scipy.special"} & set(_imported(r)), r.stderr
    again, pngs_again = _report(run)
    assert again == first
    assert pngs_again == pngs  # same bytes and the same modification time: not drawn again


@pytest.mark.slow
def test_a_figure_is_drawn_again_when_what_it_shows_changes(run_copy):
    run, _ = run_copy
    first, pngs = _report(run)
    # a trial rewritten with the other outcome: the report and both figures change
    path = sorted((run / "trials").glob("predictive__*.mcap"))[0]
    log = read_trial(path)
    meta = {**log.meta, "outcome": "failure" if log.meta["outcome"] == "success" else "success"}
    write_trial(path, type(log)(meta=meta, channels=log.channels, events=log.events, geometry=log.geometry,
                                attachments=log.attachments))
    changed, pngs2 = _report(run)
    assert changed != first
    for n in PNGS:
        assert pngs2[n][0] != pngs[n][0], f"{n} not drawn again"
        assert pngs2[n][1] != pngs[n][1], f"{n} drawn as before"
    # a figure deleted or edited by hand is drawn again, the other left alone
    (run / "report" / PNGS[0]).unlink()
    (run / "report" / PNGS[1]).write_bytes(b"not a png")
    again, pngs3 = _report(run)
    assert again == changed
    assert pngs3[PNGS[0]][1] == pngs2[PNGS[0]][1] and pngs3[PNGS[1]][1] == pngs2[PNGS[1]][1]
    # an unreadable cache file: everything is drawn again, nothing fails
    (run / "report" / CACHE_NAME).write_text("{not json")
    mtimes = {n: (run / "report" / n).stat().st_mtime_ns for n in PNGS}
    assert _report(run)[0] == changed
    assert all((run / "report" / n).stat().st_mtime_ns != mtimes[n] for n in PNGS)


def test_the_figures_key_is_by_value():
    import numpy as np
    import pandas as pd

    from scooplab.report.figure_cache import digest

    a = pd.DataFrame({"x": [1.0, 2.0], "s": ["a", "b"]})
    assert digest(a) == digest(pd.DataFrame({"x": np.array([1.0, 2.0]), "s": ["a", "b"]}))
    assert digest(a) != digest(pd.DataFrame({"x": [1.0, 2.0 + 1e-12], "s": ["a", "b"]}))
    assert digest(a) != digest(pd.DataFrame({"x": [1.0, 2.0], "s": ["a", 1]}).astype({"s": object}))
    b = a.copy()
    b.attrs["factors"] = ["x"]
    assert digest(a) != digest(b)


def test_kept_test_results_are_scipys_bit_for_bit_and_only_for_its_version(tmp_path):
    import json

    from scipy import special
    from scipy.stats import fisher_exact

    from scooplab.report import stats, stats_memo

    cases = [(3, 17, 11, 19), (0, 5, 5, 5), (40, 100, 61, 100)]
    stats_memo._MEMO.clear()
    with stats_memo.kept_in(tmp_path):
        first = [stats.fisher_p(*c) for c in cases] + [stats.chi2_2x2(*c) for c in cases]
        first.append(stats.wilson_interval(7, 9))
    saved = json.loads((tmp_path / stats_memo.MEMO_NAME).read_text())
    assert len(saved["results"]) == 2 * len(cases) + 1
    stats_memo._MEMO.clear()
    with stats_memo.kept_in(tmp_path):  # from the file alone
        again = [stats.fisher_p(*c) for c in cases] + [stats.chi2_2x2(*c) for c in cases]
        again.append(stats.wilson_interval(7, 9))
    assert again == first
    assert [fisher_exact([[a, b - a], [c, d - c]])[1] for a, b, c, d in cases] == first[:3]
    assert [float(special.chdtrc(1, x)) for x, _ in first[3:6]] == [p for _, p in first[3:6]]
    # a file of another scipy version (or edited) is not used
    saved["scipy"] = "0.0"
    saved["results"] = {k: [0.5] * len(v) for k, v in saved["results"].items()}
    (tmp_path / stats_memo.MEMO_NAME).write_text(json.dumps(saved))
    stats_memo._MEMO.clear()
    with stats_memo.kept_in(tmp_path):
        assert [stats.fisher_p(*c) for c in cases] == first[:3]


def test_results_this_process_already_knows_are_kept_in_a_new_report_directory(tmp_path):
    """A report directory's file gets every result its report asked for, also one this process had computed for
    another report (else a fresh process re-reporting it would import scipy again)."""
    import json

    from scooplab.report import stats_memo
    from scooplab.report.stats import fisher_p

    with stats_memo.kept_in(tmp_path / "a"):
        p = fisher_p(3, 10, 7, 10)
    with stats_memo.kept_in(tmp_path / "b"):
        assert fisher_p(3, 10, 7, 10) == p
    kept = json.loads((tmp_path / "b" / stats_memo.MEMO_NAME).read_text())["results"]
    assert kept["fisher:3,10,7,10"] == [p]
