"""The pytest plugin on logged trials (scooplab.testing, scooplab.pytest_plugin), as a researcher's suite uses it:
tested with pytest's own pytester over the golden logs."""

from __future__ import annotations

import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import scooplab.replay  # noqa: F401  (imported here: pytester's in-process runs drop modules they import,
import scooplab.testing  # noqa: F401   and numpy cannot be imported twice in one process)

pytest_plugins = ["pytester"]

GOLDEN = Path(__file__).parent / "golden"
PAPER_B = sorted(str(p) for p in GOLDEN.glob("*.mcap") if p.name.startswith(("predictive", "reactive")))

USER_TEST = """
import pytest
from scooplab.testing import assert_controller_replays, assert_outcome, assert_resim_matches

@pytest.mark.scooplab_logs({pattern!r})
def test_logged(scooplab_trial):
    assert_controller_replays(scooplab_trial{overrides})
    assert_outcome(scooplab_trial)
"""


def user_test(pytester, pattern: str, overrides: str = "") -> None:
    pytester.makepyfile(test_user=USER_TEST.format(pattern=pattern, overrides=overrides))


@pytest.fixture
def logs(tmp_path) -> Path:
    """The two paper B golden trials in a run directory of their own (RUN/trials/*.mcap)."""
    (tmp_path / "run" / "trials").mkdir(parents=True)
    for p in PAPER_B:
        shutil.copy(p, tmp_path / "run" / "trials")
    return tmp_path / "run"


def test_each_logged_trial_is_one_passing_test_named_by_its_id(pytester, logs):
    user_test(pytester, str(logs / "trials" / "*.mcap"))
    r = pytester.runpytest("-v")
    r.assert_outcomes(passed=2)
    r.stdout.fnmatch_lines(["*test_logged?predictive__lead_time_s=0.17__*PASSED*",
                            "*test_logged?reactive__ball_speed_m_s=0.9866__offset_mm=46__r000? PASSED*"])


def test_k_selects_trials_by_condition(pytester, logs):
    user_test(pytester, str(logs))  # a run directory stands for its trials
    pytester.runpytest("-k", "reactive").assert_outcomes(passed=1, deselected=1)


def test_a_controller_change_fails_and_says_where(pytester, logs):
    user_test(pytester, str(logs / "trials" / "reactive*.mcap"), overrides=", lift_height_m=0.07")
    r = pytester.runpytest()
    r.assert_outcomes(failed=1)
    r.stdout.fnmatch_lines(["*the reactive controller with lift_height_m=0.07 does not reproduce the logged "
                            "commands: * values differ (bit for bit); first at tick * (t = * s, phase lift) field "
                            "lift_z_target: logged 0.05, replayed 0.07*"])


def test_a_tolerance_and_an_unknown_override(pytester, logs):
    from scooplab.testing import assert_controller_replays, load_trial

    trial = load_trial(logs / "trials" / Path(PAPER_B[1]).name)
    assert load_trial(trial.path) is trial  # one object per file for the session
    assert_controller_replays(trial, atol=1e-12)
    with pytest.raises(AssertionError, match=r"values differ \(within 0.03\); first at tick \d+ .* field phase"):
        assert_controller_replays(trial, atol=0.03, lift_height_m=0.07)  # the set point within 30 mm, not the phase
    with pytest.raises(ValueError, match="unknown parameter.*lift_hieght_m"):
        assert_controller_replays(trial, lift_hieght_m=0.07)
    assert trial.outcome in ("success", "failure") and set(trial.channels) >= {"obs", "cmd", "truth"}
    assert "tick" in trial.channels["cmd"] and "kind" in trial.events and trial.params["ball_speed_m_s"] == 0.9866


def test_a_truncated_file_is_one_failing_test_naming_it(pytester, logs):
    good = logs / "trials" / Path(PAPER_B[0]).name
    (logs / "trials" / "cut.mcap").write_bytes(good.read_bytes()[:20000])
    user_test(pytester, str(logs / "trials" / "*.mcap"))
    r = pytester.runpytest()
    r.assert_outcomes(passed=2, failed=1)
    r.stdout.fnmatch_lines(["*TrialFileError: *cut.mcap: corrupt MCAP*"])


def test_the_command_line_option_and_what_is_missing(pytester, logs):
    pytester.makepyfile(test_opt="def test_opt(scooplab_trial):\n    assert scooplab_trial.seed >= 0\n")
    pytester.runpytest("--scooplab-logs", str(logs)).assert_outcomes(passed=2)
    r = pytester.runpytest()  # no marker, no option: the fixture says what it needs (a set-up error)
    r.assert_outcomes(errors=1)
    r.stdout.fnmatch_lines(["*scooplab_trial needs trial files*"])
    r = pytester.runpytest("--scooplab-logs", str(logs / "nothing-*.mcap"))
    r.assert_outcomes(errors=1)
    r.stdout.fnmatch_lines(["*no trial file matches*nothing-*"])


def test_scooplab_test_over_a_run_with_junit_xml(tmp_path, logs):
    (logs / "trials" / "cut.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\0" * 100)
    xml = tmp_path / "out.xml"
    r = subprocess.run([sys.executable, "-m", "scooplab", "test", str(logs), "--junit-xml", str(xml)],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "1 failed, 2 passed" in r.stdout and "cut.mcap" in r.stdout
    cases = ET.parse(xml).getroot().iter("testcase")
    outcome = {c.get("name"): "failed" if c.find("failure") is not None else "passed" for c in cases}
    assert outcome == {"test_trial_replays[cut]": "failed",
                       "test_trial_replays[predictive__lead_time_s=0.17__ball_speed_m_s=0.8955__offset_mm=23__r000]":
                       "passed",
                       "test_trial_replays[reactive__ball_speed_m_s=0.9866__offset_mm=46__r000]": "passed"}
    (logs / "trials" / "cut.mcap").unlink()
    r = subprocess.run([sys.executable, "-m", "scooplab", "test", str(logs), "--no-resim", "-k", "reactive"],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0 and "1 passed, 1 deselected" in r.stdout, r.stdout + r.stderr
