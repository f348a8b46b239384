"""`scooplab import ddh-logger`: the paper A authors' logger JSON, in its three layouts, written here (the
authors' repository has no licence: its files are not copied into this one)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scooplab.cli import main
from scooplab.experiments.scooping.ddh_logger import read
from scooplab.importing.trials import ImportProblem
from scooplab.log.mcap_io import read_trial
from scooplab.robots import ddh
from tests.ddh_logs import PRESCOOP, columns_arm_log, columns_log, samples_log


@pytest.fixture
def logs(tmp_path):
    paths = {}
    for name, data in (("samples", samples_log()), ("columns", columns_log()), ("columns+arm", columns_arm_log()),
                       ("arm-spd-on-t2", columns_arm_log(spd_on_t2=True))):
        p = tmp_path / f"{name}.json"
        p.write_bytes(data)
        paths[name] = p
    return paths


def _import(args):
    return CliRunner().invoke(main, ["import", "ddh-logger", *map(str, args)], catch_exceptions=False)


def test_three_layouts_import_with_channels_clock_event_and_provenance(logs, tmp_path):
    run = tmp_path / "run"
    srcs = [logs["samples"], logs["columns"], logs["columns+arm"]]
    r = _import([*srcs, "-o", run, "--set", "object=domino_block", "--set", "method=scoop", "--set", "outcome=success",
                 *(a for s in srcs for a in ("--source", f"lab/rig@abc123:{s.name}"))])
    assert r.exit_code == 0, r.output
    assert "3 trial(s)" in r.output
    for layout in ("samples", "columns", "columns+arm"):
        assert f": {layout} -> " in r.output
    trials = {read_trial(p).meta["imported"]["layout"]: read_trial(p) for p in (run / "trials").glob("*.mcap")}
    arm = trials["columns+arm"]
    doc = json.loads(logs["columns+arm"].read_bytes())
    obs = arm.channels["obs"]
    assert obs.fields == ("t", "L0.pos", "L1.pos", "R0.pos", "R1.pos", "tcp.vz")
    assert obs.units[1] == "turns" and obs.units[-1] == "m/s"
    assert np.array_equal(obs.tick, doc["t"]) and np.allclose(obs.time_s, np.asarray(doc["t"]) / 1000)  # irregular
    assert np.allclose(ddh.theta_from_turns(obs.column("R1.pos"), "R1"), doc["R1"], atol=1e-9)  # the calibration
    assert "L0.vel" not in obs.fields  # a field the log lacks is absent, not zero
    assert arm.channels["obs_arm"].fields == ("t", "tcp.z") and np.array_equal(arm.channels["obs_arm"].tick, doc["t2"])
    assert arm.channels["logger"].fields == ("psi_deg",) and np.array_equal(arm.channels["logger"].tick, doc["t3"])
    cmd = arm.channels["cmd"]
    assert cmd.column("L1.pos_gain")[0] == 30 and cmd.column("R0.pos_gain")[-1] == 100
    col = [e for e in arm.events if e.kind == "collision_detected"]
    assert col[0].tick == doc["t_col"][0] and col[0].detail["source"].startswith("t_col")
    assert 0 < col[0].detail["psi_deg"] < 90 and col[0].detail["tcp_vz"] == pytest.approx(-0.4)
    meta = arm.meta
    imp = meta["imported"]
    assert imp["format"] == "ddh-logger" and imp["source"] == "lab/rig@abc123:columns+arm.json"
    import hashlib

    assert imp["sha256"] == hashlib.sha256(logs["columns+arm"].read_bytes()).hexdigest()
    assert meta["condition"] == {"object": "domino_block", "method": "scoop"} and meta["outcome"] == "success"
    assert meta["params"]["smack_vel_m_s"] == pytest.approx(0.4)
    assert meta["params"]["slow_dist_m"] == pytest.approx(0.02)
    assert meta["params"]["finger_scoop_stiffness"] == 50 and meta["scene"] == "ddh_rig"
    # the other layouts: where their collision time came from
    assert trials["columns"].events[0].detail["source"].startswith("t_cmd")
    assert trials["samples"].events[0].detail["source"].startswith("command change")
    assert trials["samples"].meta["imported"]["start_unix_s"] == pytest.approx(1643108777.834)
    assert "cmd" in trials["samples"].channels and "L0.pos_gain" not in trials["samples"].channels["cmd"].fields


def test_speed_on_the_height_thread_goes_with_its_clock(logs, tmp_path):
    imp = read(logs["arm-spd-on-t2"].read_bytes(), "x.json", {})
    assert "tcp.vz" not in imp.channels["obs"].fields
    assert imp.channels["obs_arm"].fields == ("t", "tcp.z", "tcp.vz")


def test_same_bytes_are_one_trial_and_report_replay_work(logs, tmp_path):
    copy = tmp_path / "copy.json"
    copy.write_bytes(logs["columns+arm"].read_bytes())
    run = tmp_path / "run"
    r = _import([logs["columns+arm"], copy, "-o", run, "--set", "outcome=success", "--set", "object=domino_block"])
    assert r.exit_code == 0 and "the same bytes as trial" in r.output and "1 trial(s)" in r.output
    assert len(list((run / "trials").glob("*.mcap"))) == 1
    rep = CliRunner().invoke(main, ["report", str(run)])
    assert rep.exit_code == 0, rep.output
    assert "1 trials counted (1 success" in rep.output
    trial = next((run / "trials").glob("*.mcap"))
    rp = CliRunner().invoke(main, ["replay", str(trial), "--rrd", str(tmp_path / "t.rrd")])
    assert rp.exit_code == 0, rp.output
    assert "labelled, not re-judged: success" in rp.output and "no controller replay" in rp.output
    assert (tmp_path / "t.rrd").stat().st_size > 1000


@pytest.mark.parametrize("content,expected", [
    (b'{"t": [0, 10], "L0": [1, 2]', "not JSON"),
    (b'{"foo": [1, 2]}', "no t, L0, L1, R0, R1"),
    (b'[1, 2, 3]', "not of samples"),
    (b'"text"', "a JSON str"),
    (json.dumps({"t": [], **{a: [] for a in PRESCOOP}}).encode(), "a logged trial has at least 2"),
    (json.dumps({"t": [0, 10, 10], **{a: [1, 2, 3] for a in PRESCOOP}}).encode(), "not strictly increasing"),
    (json.dumps({"t": [0, 10, 20], **{a: [1, 2] for a in PRESCOOP}}).encode(), "no clock has as many"),
    (json.dumps({"t": [0, 10], **{a: [1, "x"] for a in PRESCOOP}}).encode(), "not a number"),
    (json.dumps({"t": [0, 10], "t_col": [500], **{a: [1, 2] for a in PRESCOOP}}).encode(), "outside the log's clock"),
    (json.dumps({"t": [0, 10], **{a: [1, 2] for a in PRESCOOP}, "outcome": [1, 2]}).encode(), None),
])
def test_bad_logs_one_line_nothing_written_the_others_go_on(logs, tmp_path, content, expected):
    bad = tmp_path / "bad.json"
    bad.write_bytes(content)
    run = tmp_path / "run"
    r = CliRunner().invoke(main, ["import", "ddh-logger", str(bad), str(logs["columns"]), "-o",
                                                  str(run)])
    if expected is None:  # a foreign extra column is left out and noted, the log still imports
        assert r.exit_code == 0 and "2 trial(s)" in r.stdout
        return
    assert r.exit_code == 1, r.stdout
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"Error: {bad}: ") and expected in lines[0], r.stderr
    assert "nothing written for it" in lines[0] and "Traceback" not in r.stderr
    assert [p.name.startswith("ddh-logger__columns") for p in (run / "trials").glob("*.mcap")] == [True]


def test_a_protocol_run_directory_is_refused(logs, tmp_path):
    run = tmp_path / "run"
    (run / "trials").mkdir(parents=True)
    (run / "run.json").write_text(json.dumps({"protocol_name": "x", "protocol_sha256": "00"}))
    r = CliRunner().invoke(main, ["import", "ddh-logger", str(logs["columns"]), "-o", str(run)])
    assert r.exit_code == 2 and "holds a run of a protocol" in r.stderr
    assert not list((run / "trials").glob("*.mcap"))


def test_conditions_file_declares_per_source(logs, tmp_path):
    cond = tmp_path / "c.toml"
    cond.write_text('[[source]]\nmatch = "*columns.json"\noutcome = "failure"\nobject = "go_stone"\n')
    run = tmp_path / "run"
    r = _import([logs["columns"], logs["samples"], "-o", run, "--set", "object=domino_block", "--conditions", cond])
    assert r.exit_code == 0, r.output
    by = {read_trial(p).meta["imported"]["layout"]: read_trial(p).meta for p in (run / "trials").glob("*.mcap")}
    assert by["columns"]["outcome"] == "failure" and by["columns"]["condition"]["object"] == "go_stone"
    assert by["samples"]["outcome"] == "unlabelled" and by["samples"]["condition"]["object"] == "domino_block"
    cond.write_text("[[source]]\nobject = 1\n")
    r = CliRunner().invoke(main, ["import", "ddh-logger", str(logs["columns"]), "-o", str(run),
                                                  "--conditions", str(cond)])
    assert r.exit_code == 2 and "has no match" in r.stderr


SEEDS = [samples_log(12), columns_log(12), columns_arm_log(40)]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(which=st.integers(0, 2), cut=st.floats(0, 1), flips=st.lists(st.tuples(st.floats(0, 1), st.integers(0, 255)),
                                                                  max_size=4))
def test_fuzz_truncations_and_flips_are_a_trial_or_one_problem(which, cut, flips):
    data = bytearray(SEEDS[which][: max(1, int(len(SEEDS[which]) * cut))] if cut < 0.999 else SEEDS[which])
    for pos, byte in flips:
        data[int(pos * (len(data) - 1))] = byte
    try:
        imp = read(bytes(data), "f.json", {})
    except ImportProblem as e:
        assert "\n" not in str(e) and str(e)
        return
    for ch in imp.channels.values():
        assert np.all(np.diff(ch.tick) > 0) and ch.values.shape == (len(ch.tick), len(ch.fields))
