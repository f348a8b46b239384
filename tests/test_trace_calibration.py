"""Calibration on traces (`[reference] source = "traces"`): the fit logs alone make the objective, a log's own
settings are checked against the base protocol, and the report gives fit and held-out errors apart."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from scooplab.cli import main
from scooplab.study.spec import StudyError, load
from scooplab.study.trace_reference import logs, objective
from tests.ddh_logs import authors_like_run
from tests.test_traces import _sim_trial

STUDY = Path(__file__).resolve().parents[1] / "scooplab" / "protocols" / "studies" / "scooping-traces.toml"


def _study_copy(tmp_path: Path, **replace: str) -> Path:
    text = STUDY.read_text().replace('protocol = "../scooping/domino-logged.toml"',
                                     f'protocol = "{STUDY.parent.parent / "scooping" / "domino-logged.toml"}"')
    for old, new in replace.items():
        text = text.replace(old, new)
    path = tmp_path / "study.toml"
    path.write_text(text)
    return path


@pytest.fixture
def sim_run(tmp_path):
    sim = tmp_path / "sim"
    (sim / "trials").mkdir(parents=True)
    for i, t_col in enumerate((0.5, 0.52)):
        _sim_trial(sim / "trials" / f"s{i}.mcap", i, t_col)
    return sim


def test_held_out_logs_never_reach_the_objective(tmp_path, monkeypatch, sim_run):
    values = []
    for shift in (0.0, 40.0):  # the held-out log 40 deg off, or not: the objective cannot tell
        root = tmp_path / f"r{shift:g}"
        authors_like_run(root, held_shift_deg=shift)
        monkeypatch.chdir(root)
        ref = load(_study_copy(root)).reference.traces
        fit, held = logs(ref)
        assert len(fit) == 4 and len(held) == 1 and "21c0f80" in held[0].meta["imported"]["source"]
        values.append(objective(ref, fit, sim_run)[0])
    assert values[0] == values[1] and values[0] > 0


def test_a_log_at_other_settings_is_refused(tmp_path, monkeypatch):
    run = authors_like_run(tmp_path)
    monkeypatch.chdir(tmp_path)
    trial = next((run / "trials").glob("*930ed59*.mcap"))
    src = tmp_path / "logs" / "930ed59.json"
    doc = json.loads(src.read_text())
    doc["cmd_spd"] = [0, 0, -0.47, -0.47, 0.47, 0.47, 0, 0]  # the arm slammed at hss_domino_fast's 0.47 m/s
    src.write_text(json.dumps(doc))
    trial.unlink()
    r = CliRunner().invoke(main, ["import", "ddh-logger", str(src), "-o", str(run), "--source",
                                  "JS-RML/high_speed_scooping@930ed59:media/plot_light/data.json"])
    assert r.exit_code == 0, r.output
    with pytest.raises(StudyError, match=r"ran at smack_vel_m_s = 0.47, the base protocol's conditions at 0.4"):
        load(_study_copy(tmp_path))
    shutil.rmtree(run)
    with pytest.raises(StudyError, match=r"not a run directory of imported logs .*scooplab import"):
        load(_study_copy(tmp_path))


@pytest.mark.slow
def test_a_trace_calibration_runs_and_reports_fit_and_held_out(tmp_path, monkeypatch):
    authors_like_run(tmp_path)
    monkeypatch.chdir(tmp_path)
    study = _study_copy(tmp_path, **{"budget = 40": "budget = 1"})
    r = CliRunner().invoke(main, ["calibrate", str(study), "-o", str(tmp_path / "st"), "--reps", "1", "-j", "1"])
    assert r.exit_code == 0, r.output
    assert "summed squared trace error" in r.output and "over 4 fit logs" in r.output
    rep = CliRunner().invoke(main, ["report", str(tmp_path / "st")])
    assert rep.exit_code == 0, rep.output
    assert "fit: 4 log(s), trace error" in rep.output and "held out: 1 log(s), trace error" in rep.output
    assert (tmp_path / "st" / "report" / "trace_errors.csv").is_file()
    assert (tmp_path / "st" / "report" / "traces_link_angles.png").stat().st_size > 5000
