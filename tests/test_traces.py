"""`scooplab traces`: runs aligned at an event, a simulated run as median and band, real trials as lines, errors
on the coarser clock, peaks and paper A's named figures."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from click.testing import CliRunner

from scooplab.cli import main
from scooplab.log.mcap_write import write_trial
from scooplab.log.trial_log import Channel, Event, TrialLog
from scooplab.robots import ddh
from scooplab.traces.compare import trace_error

PRESCOOP = {"L0": 26.88, "L1": -16.42, "R0": -12.34, "R1": 62.67}
GRASP = {"L0": 29.75, "L1": 1.78, "R0": -29.75, "R1": -1.78}


def _angles(t_s: np.ndarray, t_col: float, shift_deg: float = 0.0) -> dict[str, np.ndarray]:
    k = np.clip((t_s - t_col) / 0.15, 0.0, 1.0)
    return {a: PRESCOOP[a] + k * (GRASP[a] - PRESCOOP[a]) + shift_deg for a in PRESCOOP}


def _sim_trial(path, i: int, t_col: float):
    dt = 0.002
    tick = np.arange(0, 600)
    t = tick * dt
    ang = _angles(t, t_col)
    vz = np.where(t < t_col, -0.4, np.minimum(0.4, -0.4 + (t - t_col) * 4.0))
    fields = ("t", "L0.pos", "L1.pos", "R0.pos", "R1.pos", "tcp.z", "tcp.vz")
    vals = np.column_stack([t, *(ddh.turns_from_theta(ang[a], a) for a in PRESCOOP), 0.25 - 0.01 * t, vz])
    log = TrialLog(meta={"trial_id": f"sim{i}", "protocol_name": "sim", "paper": "A", "scene": "ddh_scoop",
                         "controller": "scooping", "condition": {}, "params": {"lift_vel_m_s": 0.4,
                                                                               "gripper_tilt_deg": 60.0},
                         "rep": i, "seed": i, "outcome": "success", "reason": "", "criterion": "held_at_lift_end",
                         "control_timestep_s": dt, "n_ticks": len(tick)},
                   channels={"obs": Channel(fields, tick, t, vals)},
                   events=[Event(int(t_col / dt), t_col, "collision_detected", {}),
                           Event(599, 599 * dt, "outcome", {"outcome": "success", "reason": ""})])
    write_trial(path, log)


@pytest.fixture
def runs(tmp_path):
    sim = tmp_path / "domino-sim"
    (sim / "trials").mkdir(parents=True)
    for i, t_col in enumerate((0.5, 0.52, 0.54)):
        _sim_trial(sim / "trials" / f"sim{i}.mcap", i, t_col)
    rng = np.random.default_rng(1)
    real = []
    for name, shift in (("same", 0.0), ("shifted", 2.0)):
        t = np.cumsum(np.r_[0, rng.integers(5, 30, 60)])  # ms, irregular
        t_col = int(t[30])
        ang = _angles(t / 1000, t_col / 1000, shift)
        doc = {"t": t.tolist(), **{a: ang[a].tolist() for a in ang}, "t_col": [t_col],
               "UR_Z_SPD": np.where(t < t_col, -0.4, np.minimum(0.4, -0.4 + (t - t_col) * 0.004)).tolist()}
        p = tmp_path / f"{name}.json"
        p.write_text(json.dumps(doc))
        real.append(p)
    r = CliRunner().invoke(main, ["import", "ddh-logger", *map(str, real), "-o", str(tmp_path / "rig"),
                                  "--set", "lift_vel_m_s=0.4"])
    assert r.exit_code == 0, r.output
    return tmp_path / "rig", sim


def test_traces_writes_groups_tables_and_errors(runs, tmp_path):
    rig, sim = runs
    out = tmp_path / "tr"
    r = CliRunner().invoke(main, ["traces", str(rig), str(sim), "--window", "-0.1", "0.4", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "rig: 2 real (imported) trial(s)" in r.output and "domino-sim: 3 simulated trial(s)" in r.output
    for g in ("link_angles", "psi", "tip_heights", "arm"):
        assert (out / f"traces_{g}.png").stat().st_size > 5000
    rows = list(csv.DictReader((out / "traces.csv").read_text().splitlines()))
    err = {(row["trial"].split("__")[1], row["series"]): float(row["rms_error_vs_domino-sim"])
           for row in rows if row["kind"] == "real"}
    assert err[("same", "L0 angle")] < 0.05          # the same curve, sampled elsewhere: no error but interpolation
    assert err[("shifted", "L0 angle")] == pytest.approx(2.0, abs=0.05)   # a 2 deg offset is a 2 deg RMS error
    table = csv.DictReader((out / "figures.csv").read_text().splitlines())
    figs = {(row["trial"], row["figure"]): row for row in table}
    med = figs[("(median)", "arm_zero_crossing_s")]
    assert float(med["value"]) == pytest.approx(0.1, abs=0.01)   # -0.4 + 4 t crosses zero at 0.1 s
    assert float(figs[("(median)", "time_to_lift_speed_s")]["value"]) == pytest.approx(0.1975, abs=0.01)
    assert "RMS error of rig's trials against domino-sim's median" in r.output


def test_trace_error_uses_the_coarser_clock():
    fine_t = np.linspace(0, 1, 1001)
    coarse_t = np.array([0.0, 0.5, 1.0])
    # a wiggle the coarse log never sampled does not count against it
    err, n = trace_error((coarse_t, np.zeros(3)), (fine_t, np.sin(2 * np.pi * fine_t)), (0.0, 1.0))
    assert n == 3 and err < 1e-9


def test_traces_bad_input_is_one_line(tmp_path):
    r = CliRunner().invoke(main, ["traces", str(tmp_path)])
    assert r.exit_code == 2 and "not a run directory" in r.stderr
    (tmp_path / "trials").mkdir()
    r = CliRunner().invoke(main, ["traces", str(tmp_path), "--window", "1", "0"])
    assert r.exit_code == 2 and "T1 must be after T0" in r.stderr
    r = CliRunner().invoke(main, ["traces", str(tmp_path)])
    assert r.exit_code == 2 and "nothing to align" in r.stderr
