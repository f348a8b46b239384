"""A protocol's [calibration]: validated, applied like defaults, logged per trial, and read back by the report as
which Table I cells were fitted and how the held-out ones compare with the paper."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from test_report_tactile import FAST, MID, SLOW, Trials

from scooplab.experiments.tactile.report.tactile import table1, tactile_report
from scooplab.protocol import ProtocolError, loads
from scooplab.report.calibration import cells, fit_problem, paper_rows, run_calibration, summary_line
from scooplab.report.constants import evidence_table

FIT = '[{ group = "predictive", delay_ms = 0 }, { group = "reactive", offset_mm = [57, 69] }]'
BASE = """
[protocol]
name = "cal"
paper = "B"
scene = "tactile_ball"
seed = 3

{extra}

[[conditions]]
controller = "predictive"
lead_time_s = [0.17, 0.04]
ball_speed_m_s = 0.8044
offset_mm = [0.0, 57.5]
repetitions = 2
{cond}
"""


def protocol(calibration: str = f"[calibration]\nstudy = \"s1\"\nfit = {FIT}\nvalues = {{ splay_open_deg = 31.5 }}",
             extra: str = "", cond: str = ""):
    return loads(BASE.format(extra=f"{extra}\n{calibration}", cond=cond).encode(), "cal.toml")


def test_the_values_apply_like_defaults_and_the_trials_are_the_same_trials():
    cal = protocol()
    plain = protocol(calibration="", extra="[defaults]\nsplay_open_deg = 31.5")
    a, b = cal.trials(), plain.trials()
    assert [(t.trial_id, t.seed, t.params) for t in a] == [(t.trial_id, t.seed, t.params) for t in b]
    assert a[0].params["splay_open_deg"] == 31.5
    assert cal.calibration.record() == {"study": "s1", "fit": [{"group": "predictive", "delay_ms": 0},
                                                               {"group": "reactive", "offset_mm": [57, 69]}],
                                        "values": {"splay_open_deg": 31.5}}
    assert plain.calibration is None


@pytest.mark.parametrize("calibration, expected", [
    (f'[calibration]\nstudy = "s"\nfit = {FIT}\nvalues = {{ ball_restitution = 0.0 }}', "assumed constants only"),
    (f'[calibration]\nstudy = "s"\nfit = {FIT}\nvalues = {{ splay_open_deg = 70.0 }}', "plausible range 20 .. 60"),
    (f'[calibration]\nstudy = "s"\nfit = {FIT}\nvalues = {{ splay_open_dg = 30.0 }}', "unknown parameter"),
    (f'[calibration]\nstudy = "s"\nfit = {FIT}\nvalues = {{}}', "expected a table of the fitted values"),
    (f'[calibration]\nstudy = "s"\nfit = {FIT}\nvalues = {{ splay_open_deg = 30.0 }}\nseed = 1', "unknown key"),
    ('[calibration]\nstudy = "s"\nfit = [{ delay = 0 }]\nvalues = { splay_open_deg = 30.0 }', "unknown row key"),
    ('[calibration]\nstudy = "s"\nfit = [{ offset_mm = 5 }]\nvalues = { splay_open_deg = 30.0 }', "matches no row"),
    ('[calibration]\nstudy = "s"\nfit = [{ speed_m_s = [0.8044, 0.8955, 0.9866] }]\n'
     'values = { splay_open_deg = 30.0 }', "every reference row is fitted"),
    ('[calibration]\nstudy = "s"\nfit = []\nvalues = { splay_open_deg = 30.0 }', "list of row filters"),
    (f'[calibration]\nstudy = "a/b"\nfit = {FIT}\nvalues = {{ splay_open_deg = 30.0 }}', "calibration.study"),
])
def test_a_bad_calibration_is_one_line_naming_the_key(calibration, expected):
    with pytest.raises(ProtocolError) as e:
        protocol(calibration)
    assert expected in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("extra, cond", [("[defaults]\nsplay_open_deg = 30.0", ""),
                                         ("", "splay_open_deg = [30.0, 40.0]"),
                                         ("[noise]\nsplay_open_deg = { uniform = [25.0, 35.0] }", "")])
def test_a_fitted_value_is_set_once(extra, cond):
    with pytest.raises(ProtocolError, match="calibration|noise"):
        protocol(extra=extra, cond=cond)


def test_a_calibration_needs_a_paper():
    text = BASE.format(extra=f'[calibration]\nstudy = "s"\nfit = {FIT}\nvalues = {{ splay_open_deg = 30.0 }}',
                       cond="").replace('paper = "B"', 'paper = ""')
    with pytest.raises(ProtocolError, match="names no paper"):
        loads(text.encode(), "cal.toml")


def test_fit_problem_is_the_studies_rule_too():
    rows = paper_rows("B")
    assert len(rows) == 84
    assert fit_problem("B", [{"group": "predictive", "delay_ms": 0}], rows) is None
    assert sum(1 for r in rows if r["group"] == "reactive") == 21


RECORD = {"study": "s1", "fit": [{"group": "predictive", "delay_ms": 0},
                                 {"group": "reactive", "offset_mm": [57, 69]}], "values": {"splay_open_deg": 31.5}}


def calibrated_run(record=RECORD) -> pd.DataFrame:
    t = Trials()
    t.add("predictive", SLOW, 0.0, 0.17, success=96, failure=4)      # fit; paper 96.08 %
    t.add("predictive", SLOW, 0.0, 0.04, success=50, failure=50)     # held out; paper 92.52 %: off by 42 pp
    t.add("reactive", SLOW, 0.0, success=90, failure=10)             # held out; paper 93.48 %
    t.add("reactive", MID, 57.5, success=0, failure=10)              # fit
    t.add("predictive", FAST, -23.0, 0.17, success=3)                # negative offset: no Table I cell
    df = t.frame()
    df["scene"] = "tactile_ball"
    df["splay_open_deg"] = 31.5
    df["calibration"] = json.dumps(record) if record else None
    return df


def test_each_cell_is_marked_fit_or_held_out_and_compared_with_the_paper():
    df = calibrated_run()
    rec, problem = run_calibration(df)
    assert problem == "" and rec == RECORD
    c = cells("B", df, rec["fit"]).set_index(["offset_mm", "speed_m_s", "group"])
    assert len(c) == 4
    assert c.loc[(0, SLOW, "predictive")].set_index("delay_ms").loc[0, "fit"]
    held = c.loc[(0, SLOW, "predictive")].set_index("delay_ms").loc[-133]
    assert not held["fit"] and not held["within"] and held["diff_pp"] == pytest.approx(50 - 92.52, abs=0.01)
    assert not c.loc[(0, SLOW, "reactive"), "fit"].item() and c.loc[(0, SLOW, "reactive"), "within"].item()
    assert c.loc[(57, MID, "reactive"), "fit"].item()
    line = summary_line("B", df)
    assert "study s1 (splay_open_deg = 31.5)" in line
    assert "held out 1 of 2 (50 %), fit" in line

    t = table1(df).set_index(["offset_mm", "speed_m_s", "delay_ms"])
    assert t.loc[(0, SLOW, 0), ["control_role", "reactive_role"]].tolist() == ["fit", "held out"]
    assert t.loc[(0, SLOW, -133), ["control_role", "reactive_role"]].tolist() == ["held out", "held out"]
    assert t.loc[(57, MID, 0), "reactive_role"] == "fit"  # a reactive group alone: one row, under delay 0
    text = tactile_report(df, None)
    assert "role c/r" in text and "fit/held" in text and "Calibrated by study s1" in text


def test_uncalibrated_and_mixed_runs():
    plain = calibrated_run(record=None)
    assert run_calibration(plain) == (None, "")
    assert summary_line("B", plain).startswith("Uncalibrated") and "2 of 4 (50 %)" in summary_line("B", plain)
    assert set(table1(plain)["control_role"]) == {""}
    assert "role c/r" not in tactile_report(plain, None)
    mixed = pd.concat([calibrated_run(), plain.iloc[:3]], ignore_index=True)
    rec, problem = run_calibration(mixed)
    assert rec is None and "different calibrations" in problem
    assert "no held-out figure" in summary_line("B", mixed)


def test_a_fitted_constant_is_listed_as_calibrated():
    table = evidence_table(calibrated_run()).set_index("name")
    assert table.loc["splay_open_deg", ["evidence", "value", "plausible"]].tolist() == ["calibrated", "31.5", "20-60"]
    assert table.loc["pivot_y_m", "evidence"] == "assumed"
    assert evidence_table(calibrated_run(record=None)).set_index("name").loc["splay_open_deg", "evidence"] == "assumed"


def test_a_trial_logs_the_calibration_and_the_index_reads_it(tmp_path):
    from scooplab.log.mcap_io import write_trial
    from scooplab.report.index import load_index
    from scooplab.runner.trial import run_trial

    proto = protocol()
    spec = proto.trials()[0]
    log = run_trial(proto, spec)
    assert log.meta["calibration"] == RECORD
    (tmp_path / "trials").mkdir()
    write_trial(tmp_path / "trials" / f"{spec.trial_id}.mcap", log)
    trials, problems = load_index(tmp_path)
    assert not problems and run_calibration(trials) == (RECORD, "")
    assert "calibration" not in run_trial(protocol(calibration=""), spec).meta


# -- shipped calibrations, used by name (issue 21) -------------------------------------------------------------
# The values the shipped protocols pasted inline before they named the files (scooping-calibrate: refitted in issue
# 23, the dynamics on the authors' logged traces, the fracture forces on the counts): naming them must change nothing.
SHIPPED = {
    "tactile-calibrate": {
        "study": "tactile-calibrate",
        "fit": [{"group": "predictive", "delay_ms": 0}, {"group": "reactive", "offset_mm": [57, 69]}],
        "values": {"splay_open_deg": 22.58588309610484, "pivot_y_m": 0.04093672837675473,
                   "carriage_latency_s": 0.017802015420503747, "carriage_acc_m_s2": 3.316551059107821}},
    "scooping-calibrate": {
        "study": "scooping-calibrate",
        "fit": [{"row": [1, 3, 4, 7, 9, 11]}],
        "values": {"motor_phase_resistance_ohm": 11.628151743824727, "rotor_inertia_kg_m2": 5.588625058169731e-05,
                   "arm_latency_s": 0.055312443009319534, "arm_reverse_acc_m_s2": 0.6311388405410536,
                   "digit_friction": 0.5743192073053511, "cracker_break_force_n": 3.344067078952511,
                   "chip_break_force_n": 3.1190992492012923}},
}
OWN = ('[protocol]\nname = "mine"\n{paper}scene = "{scene}"\nseed = 1\n\n[calibration]\n{cal}\n\n'
       '[[conditions]]\n{cond}\n')
TACTILE_COND = 'controller = ["predictive", "reactive"]\nball_speed_m_s = 0.7\noffset_mm = [5.0, 30.0, 50.0]\n' \
               'repetitions = 3'


def own(cal: str = 'use = "tactile-calibrate"', paper: str = "", scene: str = "tactile_ball",
        cond: str = TACTILE_COND) -> str:
    return OWN.format(paper=f'paper = "{paper}"\n' if paper else "", scene=scene, cal=cal, cond=cond)


def test_the_shipped_calibrations_are_files_checked_as_a_protocol_checks_them():
    from pathlib import Path

    from scooplab import calibrations
    from scooplab.protocol import check_calibration

    assert calibrations.names() == ["scooping-calibrate", "scooping-traces", "tactile-calibrate"]
    assert calibrations.for_scene("tactile_ball") == ["tactile-calibrate"]
    assert calibrations.for_scene("ddh_scoop") == ["scooping-calibrate", "scooping-traces"]
    assert calibrations.for_scene("ddh_rig") == []
    root = Path(__file__).resolve().parents[1]
    for name, record in SHIPPED.items():
        cal = check_calibration(name)
        assert {"study": cal.study, "fit": list(cal.fit), "values": cal.values} == record
        assert f"results/studies/{cal.study}/" in cal.path.read_text()
        assert (root / "results" / "studies" / cal.study).is_dir()
    with pytest.raises(calibrations.CalibrationError, match="did you mean 'tactile-calibrate'"):
        calibrations.load("tactile-calibrat")


@pytest.mark.parametrize("path, name", [("tactile/table1.toml", "tactile-calibrate"),
                                        ("tactile/fig3.toml", "tactile-calibrate"),
                                        ("tactile/quick.toml", "tactile-calibrate"),
                                        ("scooping/table1.toml", "scooping-calibrate")])
def test_the_shipped_protocols_name_their_calibration_and_run_the_values_they_pasted(path, name):
    from scooplab.cli import embedded_protocol
    from scooplab.protocol import load

    proto = load(embedded_protocol(path))
    assert proto.calibration.use == name and proto.calibration.record() == SHIPPED[name]
    assert "[calibration.values]" not in proto.text.decode()  # stated once, in the calibration's file
    for spec in proto.trials(reps=1)[:3]:
        assert all(spec.params[k] == v for k, v in SHIPPED[name]["values"].items())


def test_a_users_own_protocol_without_a_paper_uses_a_shipped_calibration(tmp_path):
    from click.testing import CliRunner

    from scooplab.cli import main

    path = tmp_path / "mine.toml"
    path.write_text(own())
    r = CliRunner().invoke(main, ["validate", str(path)])
    assert r.exit_code == 0 and "18 trials" in r.output, r.output
    proto = loads(path.read_bytes(), path)
    assert proto.calibration.record() == SHIPPED["tactile-calibrate"]
    assert all(t.params["splay_open_deg"] == 22.58588309610484 for t in proto.trials())
    plain = loads(own(cal="").replace("[calibration]\n", "").encode())
    assert [t.trial_id for t in plain.trials()] == [t.trial_id for t in proto.trials()]  # ids and seeds kept
    assert [t.seed for t in plain.trials()] == [t.seed for t in proto.trials()]


@pytest.mark.parametrize("text, expected", [
    (own('use = "scooping-calibrate"'), 'calibration.use: scooping-calibrate calibrates scene ddh_scoop, not this '
     'protocol\'s scene tactile_ball; shipped for tactile_ball: use = "tactile-calibrate"'),
    (own('use = "tactile-calibrat"'), "calibration.use: unknown calibration 'tactile-calibrat'; did you mean "
     "'tactile-calibrate'? shipped: scooping-calibrate, scooping-traces, tactile-calibrate"),
    (own('use = "tactile-calibrate"\nstudy = "mine"'), "calibration.study: use = ... names a shipped calibration"),
    (own('use = "tactile-calibrate"', paper="A"), "tactile-calibrate was fitted on paper B's Table I rows; this "
     "protocol is paper A's"),
    (own(f'study = "mine"\nfit = {FIT}\nvalues = {{ splay_open_deg = 30.0 }}'), "[protocol] names no paper; "
     'shipped for tactile_ball: use = "tactile-calibrate"'),
    (own('use = "tactile-calibrate"', cond=TACTILE_COND + "\nsplay_open_deg = 30.0"),
     "conditions.splay_open_deg: set by [calibration] (study tactile-calibrate)"),
    (own('usee = "tactile-calibrate"'), "calibration.usee: unknown key; expected use, study, fit, values; did you "
     "mean 'use'?"),
])
def test_a_bad_use_of_a_calibration_is_one_line(tmp_path, text, expected):
    from click.testing import CliRunner

    from scooplab.cli import main

    path = tmp_path / "mine.toml"
    path.write_text(text)
    r = CliRunner().invoke(main, ["validate", str(path)])
    assert r.exit_code == 2 and r.output.count("\n") == 1, r.output
    assert r.output.startswith(f"Error: {path}:") and expected in r.output, r.output


def test_validating_a_calibration_file_says_what_it_is():
    from click.testing import CliRunner

    from scooplab.calibrations import path_of
    from scooplab.cli import main

    r = CliRunner().invoke(main, ["validate", str(path_of("tactile-calibrate"))])
    assert r.exit_code == 2
    assert 'a calibration file, not a protocol: a protocol on scene \'tactile_ball\' uses it by name, ' \
           '[calibration] use = "tactile-calibrate"' in r.output


def test_describe_model_says_which_model_runs_and_imports_no_plant():
    import subprocess
    import sys

    code = ("import sys; from scooplab.calibrations import describe_model as d, load\n"
            "c = load('tactile-calibrate')\n"
            "print(d('tactile_ball', {'study': c.study, 'fit': list(c.fit), 'values': c.values}))\n"
            "print(d('tactile_ball', None)); print(d('ddh_rig', None))\n"
            "print('pybullet' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.splitlines() == [
        "model: tactile_ball calibrated by study tactile-calibrate (splay_open_deg = 22.59, pivot_y_m = 0.04094, "
        "carriage_latency_s = 0.0178, carriage_acc_m_s2 = 3.317)",
        'model: tactile_ball on its declared assumed values (no [calibration]; a shipped calibration exists: '
        '[calibration] use = "tactile-calibrate")',
        "model: ddh_rig on its declared assumed values (no [calibration])",
        "False"]


def test_a_pinned_record_replays_the_values_the_trial_logged():
    """A replay passes the trial's logged record: `use` then runs the logged values, not today's file."""
    logged = {**SHIPPED["tactile-calibrate"], "values": {"splay_open_deg": 30.0}}
    proto = loads(own().encode(), "mcap:protocol.toml", pinned=logged)
    assert proto.calibration.record() == logged and proto.trials()[0].params["splay_open_deg"] == 30.0
    assert loads(own().encode()).calibration.record() == SHIPPED["tactile-calibrate"]


def test_a_trial_of_a_protocol_using_a_calibration_logs_its_record():
    from scooplab.runner.trial import run_trial

    proto = loads(own(paper="B").encode(), "mine.toml")
    log = run_trial(proto, proto.trials(reps=1)[0])
    assert log.meta["calibration"] == SHIPPED["tactile-calibrate"]
