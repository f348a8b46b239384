"""`scooplab report` over a 15,600-trial run of paper B's full Table I: cold, warm and after one file changed
(a benchmark, not a test).

The run is SYNTHETIC, built for timing only (15,600 real trials take ~45 minutes): a handful of real trials are
run with `scooplab.runner.trial.run_trial`, then for each of the 15,600 trial specs of
protocols/tactile/table1.toml a real MCAP trial file is written through the project's writer
(`scooplab.log.mcap_io.write_trial`) with that spec's metadata (trial id, condition, params with the noise
realised from the spec's seed, seed, rep) and the channels, events and geometry of a real trial of the same
controller. Its outcome is drawn from the spec's seed with the success rate of its Table I cell in
results/paper_b/table1/table1.csv (|offset| for negative offsets), its reason says "synthetic", and its
metadata has ``"synthetic": "bench_report"``. Its report is NOT a result. The run is built once and kept under
DIR (default /tmp/scooplab-bench-report, ~3.5 GB); a later call reuses it (and completes an interrupted build).

Timed, each as the wall time of the command ``scooplab report RUN_DIR`` (a fresh process: imports, index,
Table I, findings, figures and files written to RUN_DIR/report), measured in one run:

* cold, index cache file removed (page cache warm);
* cold, index cache file removed and the OS page cache dropped (``sync; echo 3 > /proc/sys/vm/drop_caches``,
  root only; otherwise reported as not measured);
* warm (index cache present, nothing changed);
* after touching one trial file (same bytes, new mtime), and after replacing one (rewritten with the other
  outcome): the report must show the change; the file is then restored.

plus, in this process, how the time splits: the index alone (cold and warm) and the report from the index.

The report directory keeps what an unchanged run would only recompute: its figures are drawn again only when
what they show changed (`scooplab.report.figure_cache`), and the exact tests' results are kept there so that
scipy is not imported (`scooplab.report.stats_memo`). So "cold" and "warm" above keep RUN_DIR/report (the
index is what they differ in); the split below also times the report with those removed (figures drawn).

Usage: python bench/bench_report.py [DIR] [--rebuild] [-j N] [--repeat N]
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from scooplab.cli import embedded_protocol
from scooplab.log.mcap_io import read_meta, read_trial, write_trial
from scooplab.protocol import load
from scooplab.report import index
from scooplab.runner.run_dir import trial_path
from scooplab.runner.trial import trial_params

sys.path.insert(0, str(Path(__file__).resolve().parent))
from load_guard import add_force_option, check_idle  # noqa: E402

N_TRIALS = 15_600
MARK = "bench_report"
VERSION = 1  # of the synthetic run's recipe; a different one is rebuilt
RATES_CSV = Path(__file__).resolve().parents[1] / "results" / "paper_b" / "table1" / "table1.csv"
LEADS = {0.30: -133, 0.17: 0, 0.04: 133}
#: The real trials whose channels the synthetic ones carry: (controller, lead, speed, offset) of rep 0.
TEMPLATES = [("predictive", 0.17, 0.8955, 0.0), ("predictive", 0.17, 0.8955, 69.0),
             ("reactive", None, 0.8955, 46.0), ("reactive", None, 0.9866, 0.0)]


# ------------------------------------------------------------------------------------------- the synthetic run
def _rates() -> dict[tuple, float]:
    """{(controller, table offset, speed, delay or None): success proportion} from the recorded full run."""
    out: dict[tuple, float] = {}
    with RATES_CSV.open() as f:
        for r in csv.DictReader(f):
            off, spd, dl = int(r["offset_mm"]), round(float(r["speed_m_s"]), 4), int(r["delay_ms"])
            out[("predictive", off, spd, dl)] = float(r["control_success_pct"]) / 100
            out[("reactive", off, spd, None)] = float(r["reactive_success_pct"]) / 100
    return out


def _rate(rates: dict, spec) -> float:
    c = spec.condition
    off = math.floor(abs(float(c["offset_mm"])) + 1e-6)
    dl = LEADS[round(float(c["lead_time_s"]), 2)] if spec.controller == "predictive" else None
    return rates[(spec.controller, off, round(float(c["ball_speed_m_s"]), 4), dl)]


def _spec_of(specs, controller, lead, speed, offset):
    for s in specs:
        c = s.condition
        if (s.controller == controller and s.rep == 0 and c["ball_speed_m_s"] == speed and c["offset_mm"] == offset
                and (lead is None or c["lead_time_s"] == lead)):
            return s
    raise LookupError((controller, lead, speed, offset))


def _templates(proto, specs, tdir: Path) -> dict[str, list]:
    """Real trials (run once, kept as MCAP files in tdir), by controller."""
    from scooplab.runner.trial import close_plants, run_trial

    tdir.mkdir(parents=True, exist_ok=True)
    out: dict[str, list] = {}
    for t in TEMPLATES:
        spec = _spec_of(specs, *t)
        path = tdir / f"{spec.trial_id}.mcap"
        if not path.exists():
            t0 = time.perf_counter()
            write_trial(path, run_trial(proto, spec))
            print(f"  real trial {spec.trial_id}: {time.perf_counter() - t0:.2f} s", flush=True)
        out.setdefault(spec.controller, []).append(read_trial(path))
    close_plants()
    return out


def _synthetic_log(proto, spec, template, rates, flip: bool = False):
    params, drawn, _ = trial_params(proto, spec)
    rate = _rate(rates, spec)
    success = bool(np.random.default_rng(spec.seed).random() < rate) != flip
    meta = dict(template.meta)
    meta.update({"trial_id": spec.trial_id, "controller": spec.controller, "condition": spec.condition,
                 "rep": spec.rep, "seed": spec.seed, "params": params, "noise": drawn,
                 "outcome": "success" if success else "failure",
                 "reason": f"synthetic (bench_report): drawn at the recorded rate {rate:.3f}",
                 "synthetic": MARK})
    return type(template)(meta=meta, channels=template.channels, events=template.events,
                          geometry=template.geometry, attachments=template.attachments)


def _write_range(args) -> int:
    """Worker: write the synthetic trials specs[lo:hi] that are not there yet."""
    lo, hi, run, tdir = args
    proto = load(embedded_protocol("tactile/table1.toml"))
    specs = proto.trials()
    templates = {k: [read_trial(p) for p in sorted(tdir.glob(f"{k}__*.mcap"))] for k in ("predictive", "reactive")}
    rates = _rates()
    n = 0
    for i in range(lo, hi):
        spec = specs[i]
        path = trial_path(run, spec.trial_id)
        if path.exists():
            continue
        pool = templates[spec.controller]
        write_trial(path, _synthetic_log(proto, spec, pool[spec.seed % len(pool)], rates))
        n += 1
    return n


def build_run(root: Path, workers: int, rebuild: bool) -> Path:
    """The synthetic run directory (built, completed or reused)."""
    from concurrent.futures import ProcessPoolExecutor

    run, tdir, mark = root / "run", root / "templates", root / "run" / "SYNTHETIC.json"
    proto = load(embedded_protocol("tactile/table1.toml"))
    specs = proto.trials()
    assert len(specs) == N_TRIALS, len(specs)
    if rebuild or (mark.exists() and json.loads(mark.read_text()).get("version") != VERSION):
        shutil.rmtree(root, ignore_errors=True)
    have = len(index.trial_files(run)) if (run / "trials").is_dir() else 0
    if have == N_TRIALS and mark.exists():
        print(f"reusing the synthetic run {run} ({have} trial files)")
        return run
    print(f"building the synthetic run {run} ({have} of {N_TRIALS} trial files there)", flush=True)
    (run / "trials").mkdir(parents=True, exist_ok=True)
    mark.write_text(json.dumps({"version": VERSION, "synthetic": MARK, "note": __doc__.splitlines()[0]}))
    (run / "protocol.toml").write_bytes(proto.text)
    _templates(proto, specs, tdir)
    t0 = time.perf_counter()
    step = math.ceil(N_TRIALS / (workers * 8))
    jobs = [(lo, min(lo + step, N_TRIALS), run, tdir) for lo in range(0, N_TRIALS, step)]
    done = 0
    with ProcessPoolExecutor(workers) as ex:
        for n in ex.map(_write_range, jobs):
            done += n
            print(f"\r  wrote {done} trial files ({time.perf_counter() - t0:.0f} s)", end="", flush=True)
    print()
    assert len(index.trial_files(run)) == N_TRIALS
    return run


# ---------------------------------------------------------------------------------------------------- timing
def drop_os_cache() -> bool:
    """Empty the OS page cache (root only)."""
    try:
        os.sync()
        with open("/proc/sys/vm/drop_caches", "w") as f:
            f.write("3\n")
        return True
    except OSError:
        return False


CPU: dict[str, list[float]] = {}  # CPU seconds (user + system) of each timed child, by what was timed


def cli_report(run: Path, what: str = "") -> float:
    """Wall time of `scooplab report RUN` in a fresh process (its output checked, not shown); its CPU time
    (user + system, which other load on the machine barely changes) goes to CPU[what]."""
    import resource

    import scooplab

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(Path(scooplab.__file__).parents[1]), *filter(None, [os.environ.get("PYTHONPATH")])])}
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "scooplab.cli", "report", str(run)], capture_output=True, text=True,
                       env=env)
    dt = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    CPU.setdefault(what, []).append(ru1.ru_utime - ru0.ru_utime + ru1.ru_stime - ru0.ru_stime)
    if r.returncode != 0 or "Traceback" in r.stderr:
        raise SystemExit(f"scooplab report failed:\n{r.stdout[-2000:]}\n{r.stderr[-4000:]}")
    return dt


def _clear_index_cache(run: Path) -> None:
    (run / index.CACHE_NAME).unlink(missing_ok=True)


def _outcome_in_report(run: Path, trial_id: str) -> str:
    df, _ = index.load_index(run)
    return str(df.set_index("trial_id").loc[trial_id, "outcome"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", nargs="?", type=Path, default=Path("/tmp/scooplab-bench-report"))
    ap.add_argument("--rebuild", action="store_true", help="build the synthetic run again")
    ap.add_argument("-j", "--workers", type=int, default=2, help="processes writing the synthetic run")
    ap.add_argument("--repeat", type=int, default=3, help="warm and after-change timings: median of N")
    add_force_option(ap)
    args = ap.parse_args()
    loaded = check_idle(args.force)  # '' on an idle machine, else the mark beside every figure
    run = build_run(args.dir, args.workers, args.rebuild)
    print(f"SYNTHETIC run (a timing bench, not a result): {N_TRIALS} trial files written by write_trial from "
          "real trials' channels, outcomes drawn at the recorded run's rates")
    size = sum(p.stat().st_size for p in index.trial_files(run))
    print(f"{run}: {N_TRIALS} trials, {size / 1e9:.2f} GB")
    res: dict[str, float] = {}
    rep = args.repeat

    def timed(what: str, before=None) -> None:
        """Median wall time of `rep` runs of the report, `before()` run untimed before each."""
        walls = []
        for _ in range(rep):
            if before is not None:
                before()
            walls.append(cli_report(run, what))
        res[what] = statistics.median(walls)

    def no_cache_file() -> None:
        _clear_index_cache(run)

    def nothing_cached() -> None:
        _clear_index_cache(run)
        drop_os_cache()

    _clear_index_cache(run)
    cli_report(run)  # load the trial files' tails into the page cache, write the index cache once
    timed("cold (no index cache file; page cache warm)", no_cache_file)
    if drop_os_cache():
        timed("cold (no index cache file; OS page cache dropped)", nothing_cached)
        timed("cold OS cache, index cache file present", drop_os_cache)
    else:
        print("cold OS cache: not measured (writing /proc/sys/vm/drop_caches needs root)")
    cli_report(run)
    timed("warm (index cache present, nothing changed)")

    proto = load(embedded_protocol("tactile/table1.toml"))
    spec = proto.trials()[N_TRIALS // 2]
    path = trial_path(run, spec.trial_id)
    before = path.read_bytes()
    stat0 = path.stat()
    timed("after touching one trial file (same bytes, new mtime)",
          lambda: os.utime(path, ns=(time.time_ns(), time.time_ns())))
    orig = read_meta(path)["outcome"]
    template = read_trial(path)
    try:
        write_trial(path, _synthetic_log(proto, spec, template, _rates(), flip=True))
        what = "after replacing one trial file (the other outcome)"
        res[what] = cli_report(run, what)
        now = _outcome_in_report(run, spec.trial_id)
        assert now != orig, (now, orig)
        print(f"replaced {path.name}: outcome {orig} -> {now} in the index (size {stat0.st_size} -> "
              f"{path.stat().st_size} bytes)")
    finally:
        path.write_bytes(before)
        os.utime(path, ns=(time.time_ns(), time.time_ns()))
    assert _outcome_in_report(run, spec.trial_id) == orig

    # in process: the index alone, cold (no cache file) and warm, and the report from the index
    from scooplab.experiments.tactile.report.tactile import tactile_report

    _clear_index_cache(run)
    t0 = time.perf_counter()
    df, _ = index.load_index(run)
    split = {"index, no index cache file (page cache warm)": time.perf_counter() - t0}
    t0 = time.perf_counter()
    df, _ = index.load_index(run)
    split["index, warm"] = time.perf_counter() - t0
    out = args.dir / "report-out"
    from scooplab.report.figure_cache import CACHE_NAME as FIGURES_KEPT

    (out / FIGURES_KEPT).unlink(missing_ok=True)
    t0 = time.perf_counter()
    tactile_report(df, out, "table")
    split["report from the index (Table I, findings, figures drawn, files)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    tactile_report(df, out, "table")
    split["report from the index (Table I, findings, figures up to date, files)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    tactile_report(df, None, "table")
    split["report from the index, no files (Table I, findings)"] = time.perf_counter() - t0

    warm = res["warm (index cache present, nothing changed)"]
    cpu = {k: statistics.median(v) for k, v in CPU.items() if k}
    print(f"\n`scooplab report RUN_DIR` over {N_TRIALS} trials, median of {rep} (wall s, ratio to warm; CPU s of the "
          f"process; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores at the end):")
    for k, v in res.items():
        print(f"  {v:7.2f} s  x{v / warm:5.1f}  cpu {cpu[k]:6.2f} s  {k}{loaded}")
    print("in this process (s):")
    for k, v in split.items():
        print(f"  {v:7.2f} s  {k}{loaded}")
    cold = max(v for k, v in res.items() if k.startswith("cold (no index"))
    print(f"budgets: warm {warm:.2f} s <= 5 s: {'met' if warm <= 5 else 'NOT met'}; "
          f"cold {cold:.2f} s <= 60 s: {'met' if cold <= 60 else 'NOT met'}{loaded}")


if __name__ == "__main__":
    main()
