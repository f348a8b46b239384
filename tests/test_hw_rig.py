"""The rig plant ("ddh_rig") against emulated boards in their own process: a rig protocol end to end with plain
`scooplab run`, and the fault path (a board that stops answering, a command beyond the limits)."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from scooplab import controllers
from scooplab.hw.deadline import HardwareError
from scooplab.hw.safety import SafetyError
from scooplab.sim.physics import PhysicsSpec

pytest.importorskip("serial")
SPEC = PhysicsSpec(timestep_s=0.002, control_timestep_s=0.002)


OWNER_VAR, OWNER = "SCOOPLAB_TEST_OWNER", str(os.getpid())


@pytest.fixture(autouse=True)
def _owned(monkeypatch):
    """Mark every process this test starts, so that the emulators of a test in another xdist worker are not
    counted as this test's (they are started alike, with the same command line)."""
    monkeypatch.setenv(OWNER_VAR, OWNER)


def _emulator_pids() -> list[int]:
    """The board emulators started from this test process that are still alive, orphaned ones included (the mark
    is in the environment they were started with)."""
    mark, out = f"{OWNER_VAR}={OWNER}".encode(), []
    for pid in os.listdir("/proc"):
        if pid.isdigit():
            try:
                cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
                env = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
            except OSError:
                continue
            if b"emulate" in cmd and b"scooplab" in cmd and mark in env:
                out.append(int(pid))
    return out


@pytest.mark.slow
def test_the_emulated_rig_protocol_scoops_a_simulated_object_end_to_end(tmp_path):
    import scooplab
    from scooplab.cli import embedded_protocol
    from scooplab.log.mcap_io import read_trial
    from scooplab.protocol import load
    from scooplab.replay import replay
    from scooplab.report.summary import build
    from scooplab.runner import pool

    protocol = load(embedded_protocol("scooping/rig-emulated.toml"))
    result = pool.run(protocol, tmp_path / "run", workers=2, rerun="all")  # a rig runs one trial at a time
    assert _emulator_pids() == []  # started and stopped by the run itself
    df = scooplab.load_trials(tmp_path / "run")
    print("outcomes", result.counts, "loop_hz", df["loop_hz_mean"].tolist(), df["reason"].tolist())
    # every trial ran to a judged end through the ASCII links (no error, no abort) and the world's Go stone was
    # scooped: the simulated Go stone scoop succeeds 27/30 at 4 kHz; this world runs at 2 kHz in real time
    assert set(df["outcome"]) <= {"success", "failure"}
    assert (df["outcome"] == "success").sum() >= 1
    # the control loop's rate is measured and reported, not asserted: it is the machine's speed (410-430 Hz on an
    # idle machine one day, 97-200 Hz on slower ones); its summary is the logged loop periods' own mean
    for path in df["path"]:
        verdicts = {v.check: v for v in replay(path, resim=True)}
        assert verdicts["controller"].ok and verdicts["rejudge"].ok and verdicts["resim"].skipped
        log = read_trial(path)
        assert {"obs", "cmd", "truth", "truth_poses"} <= set(log.channels)
        assert {"obj.z", "obj_pinched", "world_lag_s", "loop_dt_s", "vbus_L_v"} <= set(log.channels["truth"].fields)
        dt = log.channels["truth"].column("loop_dt_s")[2:]  # as the summary: the first ticks include the arming
        row = df[df["path"] == path].iloc[0]
        assert (dt > 0).all() and row["loop_hz_mean"] == pytest.approx(1.0 / dt.mean(), rel=1e-9)
    success = df[df["outcome"] == "success"]
    assert success["object_pinched.t"].notna().all()
    text = build(tmp_path / "run")
    assert "Rig control loop over 3 trials" in text and "Trials not in Table I: none" in text


@pytest.fixture
def plant():
    from scooplab.hw.rig_plant import RigPlant

    p = RigPlant(SPEC)
    yield p
    for pid in _emulator_pids():
        os.kill(pid, signal.SIGCONT)
    p.close()
    assert _emulator_pids() == []


CALL_S = 0.1  # the emulator shares 2 cores with the test: rig-emulated.toml's deadline, not the real rig's 20 ms


def _params(**extra):
    ctrl = controllers.REGISTRY["scooping"]
    return {**{k: v.default for k, v in ctrl.PARAMS.items()}, "emulate": True, "emulated_call_timeout_s": CALL_S,
            **extra}


def _run_ticks(plant, ctrl, obs, n, done=None):
    for _ in range(n):
        plant.apply(ctrl.step(obs))
        plant.advance()
        obs = plant.observe()
        if done is not None:
            done.append(obs["t"])
    return obs


def test_a_board_that_stops_answering_stops_the_arm_disarms_and_locks_the_rig(plant):
    params = _params()
    ctrl = controllers.make("scooping", params)
    obs = plant.reset(params, np.random.default_rng(0))
    obs = _run_ticks(plant, ctrl, obs, 150)  # armed, settling on the prescoop set points
    (pid,) = _emulator_pids()
    os.kill(pid, signal.SIGSTOP)  # both boards fall silent mid-trial
    done: list[float] = []
    t0 = time.monotonic()
    with pytest.raises(HardwareError, match=r"no reply .* within \d+ ms"):
        _run_ticks(plant, ctrl, obs, 100, done)
    # caught by the first tick's call deadline (a tick whose replies were already in flight may complete), and the
    # stop sequence bounded by its calls' deadlines: the arm's stop and two silent disarms; the bound is loose on
    # purpose, as the machine's speed is not under test (a 20 ms deadline took under 0.1 s on an idle machine)
    assert len(done) <= 1
    assert time.monotonic() - t0 < 20 * CALL_S
    rec = plant.stops[-1]
    assert rec.steps[0][1] == "arm.stopl" and rec.steps[0][2]  # the arm first, and it stopped
    prof = plant.arm.profile  # the stop acts after the UR10's latency: the last command, in effect or queued
    last = list(prof.pending[-1][1]) if prof.pending else prof.v_cmd
    assert last == [0.0, 0.0, 0.0]
    assert [s[2] for s in rec.steps[1:]] == [False, False]  # neither silent board could confirm its disarm
    assert plant.events[-1][0] == "emergency_stop"
    os.kill(pid, signal.SIGCONT)
    with pytest.raises(SafetyError, match="refusing the next trial"):
        plant.reset(params, np.random.default_rng(1))


def test_a_command_beyond_the_rigs_limits_is_refused_before_anything_is_sent(plant):
    params = _params()
    ctrl = controllers.make("scooping", params)
    obs = plant.reset(params, np.random.default_rng(0))
    obs = _run_ticks(plant, ctrl, obs, 5)
    cmd = {**ctrl.step(obs), "arm.vz": -0.9}  # faster than the default limit (0.6 m/s)
    with pytest.raises(HardwareError, match="refusing speedl at 0.9 m/s"):
        plant.apply(cmd)
    prof = plant.arm.profile  # the stop acts after the UR10's latency: the last command, in effect or queued
    last = list(prof.pending[-1][1]) if prof.pending else prof.v_cmd
    assert last == [0.0, 0.0, 0.0]
    assert plant.interlock.tripped is not None
    plant.clear_interlock()
    obs = plant.reset(params, np.random.default_rng(1))  # cleared: the rig takes a trial again
    assert obs["t"] >= 0.0
