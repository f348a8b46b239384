"""End to end: the shipped small calibration (3 evaluations, -j 2), its best.toml, its trials replayed and
re-simulated, and its report."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from scooplab.cli import main
from scooplab.log.mcap_io import read_meta, read_trial
from scooplab.protocol import loads
from scooplab.study import storage
from tests.study_helpers import STUDIES, load_optuna

pytestmark = pytest.mark.slow


def _ok(*args):
    result = CliRunner().invoke(main, [str(a) for a in args])
    assert result.exit_code == 0, (args, result.output)
    return result.output


def test_the_small_calibration_end_to_end(tmp_path):
    study_dir = tmp_path / "study"
    out = _ok("calibrate", STUDIES / "tactile-calibrate-small.toml", "-j", "2", "-o", study_dir)
    assert [line.split(":")[0] for line in out.splitlines() if line.startswith("evaluation ")] == \
        ["evaluation 0", "evaluation 1", "evaluation 2"]

    study = load_optuna(study_dir, "tactile-calibrate-small")
    assert storage.counted(study) == (3, 0)
    complete = [t for t in study.trials if t.state.name == "COMPLETE"]
    assert len(complete) == 3 and all(t.value < float("inf") for t in complete)
    assert all(t.user_attrs["fit_rows"] == 8 and t.user_attrs["fit_rows_missing"] == 0 for t in complete)
    assert all(2.0 <= t.params["joint_speed_rad_s"] <= 6.0 for t in complete)

    best = study_dir / "best.toml"
    assert best.is_file() and "valid" in _ok("validate", best)
    best_value = min(complete, key=lambda t: t.value).params["joint_speed_rad_s"]
    assert f"joint_speed_rad_s = {best_value!r}" in best.read_text()
    cal = loads(best.read_bytes(), best).calibration  # the best values as the protocol's [calibration]
    assert cal.study == "tactile-calibrate-small" and cal.values == {"joint_speed_rad_s": best_value}
    assert cal.fit and all("joint_speed_rad_s" not in c.values for c in loads(best.read_bytes(), best).conditions)

    names = None
    for t in complete:
        trials = sorted((study_dir / t.user_attrs["eval_dir"] / "trials").glob("*.mcap"))
        assert len(trials) == 12 * 3  # 9 predictive + 3 reactive combinations, 3 repetitions
        assert any("offset_mm=46" in p.name for p in trials)  # the held-out rows were run, not fitted
        assert names is None or [p.name for p in trials] == names  # the same trials (seeds) in each evaluation
        names = [p.name for p in trials]
        meta = read_meta(trials[0])  # the sampled value reaches the trial's parameters and its attached protocol
        assert meta["params"]["joint_speed_rad_s"] == t.params["joint_speed_rad_s"]
        attached = loads(read_trial(trials[0]).attachments["protocol.toml"])
        assert attached.defaults["joint_speed_rad_s"] == t.params["joint_speed_rad_s"]
        assert "PASS  rejudge" in _ok("replay", trials[0])
    assert "PASS  resim" in _ok("replay", trials[-1], "--resim")

    report = _ok("report", study_dir)
    assert "held-out rows" in report and "fit rows" in report
