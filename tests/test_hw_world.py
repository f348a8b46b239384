"""The emulated world behind the rig (scooplab.hw.emulated_world) and the rig's side of its link
(scooplab.hw.world_link): the line protocol, the arm it carries, its watchdog, and hostile replies."""

from __future__ import annotations

import json
import os
import time

import pytest

from scooplab.experiments.scooping.criteria import HeldAtLiftEnd
from scooplab.hw.deadline import HardwareError, HardwareTimeout
from scooplab.hw.emulated_world import BOARD_OWNED, WorldLines, WorldPlant, execute_world_line
from tests.hw_helpers import SLACK_S


@pytest.fixture(scope="module")
def world():
    w = WorldPlant()
    yield w
    w.scene.close()


def _reply(world, line: str) -> str:
    return execute_world_line(world, line.encode("utf-8", "surrogateescape")).decode().rstrip("\n")


def test_a_reset_rebuilds_the_scene_and_names_its_bodies_and_truth(world):
    info = json.loads(_reply(world, 'reset {"object": "go_stone"}').removeprefix("ok "))
    names = [b[0] for b in info["bodies"]]
    assert names[:2] == ["table", "object"] and "faceR" in names and "bevelL" in names
    assert info["truth_fields"][:2] == ["world_t", "world_lag_s"] and "obj_pinched" in info["truth_fields"]
    truth = _reply(world, "truth").split()
    assert len(truth) == len(info["truth_fields"])
    assert float(truth[0]) == 0.0  # the world's clock restarts with the scene
    tcp = [float(v) for v in _reply(world, "tcp").split()]
    assert len(tcp) == 6 and tcp[2] > 0.3  # the gripper frame starts above the table, at rest


def test_bad_requests_get_an_error_line_and_change_nothing(world):
    _reply(world, 'reset {"object": "go_stone"}')
    before = _reply(world, "tcp")
    for line in ("speedl 0 0 nan 1", "speedl 1 2", "stopl", "fly 1", 'reset {"object": "anvil"}', "reset [1]",
                 "reset {not json", "\xff\xfe"):
        assert _reply(world, line).startswith("error"), line
    assert _reply(world, f'reset {{"{BOARD_OWNED[0]}": 1.0}}').startswith("error ValueError: the emulated boards own")
    assert _reply(world, "kick") == ""  # no reply, as the ODrive's silent commands
    assert _reply(world, "tcp") == before


def test_the_carriage_follows_speedl_and_its_watchdog_stops_it_when_starved(world):
    _reply(world, 'reset {"object": "go_stone"}')
    z0 = float(_reply(world, "tcp").split()[2])
    assert _reply(world, "speedl 0 0 -0.1 5") == "ok"
    for _ in range(100):  # 50 ms at 2 kHz, no torque on the motors
        world.step([0.0] * 4)
    x = [float(v) for v in _reply(world, "tcp").split()]
    assert x[5] == pytest.approx(-0.1, abs=0.01) and x[2] < z0
    for _ in range(400):  # 200 ms without a request: the RTDE-like watchdog (0.1 s) stops the carriage
        world.step([0.0] * 4)
    assert abs(float(_reply(world, "tcp").split()[5])) < 1e-3
    events = json.loads(_reply(world, "events"))
    assert [k for k, _ in events] == ["arm_watchdog"] and events[0][1]["starved_s"] > 0.1
    assert json.loads(_reply(world, "events")) == []  # taken once


def test_world_lines_split_on_newlines_and_drop_an_oversized_line():
    lines = WorldLines(max_bytes=16)
    assert lines.feed(b"tcp\ntru") == [b"tcp"]
    assert lines.feed(b"th\n") == [b"truth"]
    assert lines.feed(b"x" * 40) == [] and lines.feed(b"\nstate\n") == [b"state"]  # the long one never arrives


def test_the_world_link_reads_the_emulated_world_and_drives_its_arm(world):
    from scooplab.hw.emulator import OdriveEmulator
    from scooplab.hw.world_link import WorldArm, WorldLink

    with OdriveEmulator(world=world) as emu:
        link = WorldLink(emu.world_path, timeout_s=0.5)
        bodies = link.reset({"object": "go_stone", "object_dx_m": 0.002})
        assert bodies[1][:2] == ["object", "cylinder"]
        arm = WorldArm(link, v_max=0.6, a_max=10.0)
        with pytest.raises(HardwareError, match="refusing speedl"):
            arm.speedl((0.0, 0.0, -0.9), 1.0)  # beyond the rig's limit: refused before anything is sent
        arm.speedl((0.0, 0.0, -0.05), 5.0)
        time.sleep(0.05)
        arm.kick()
        tcp, truth, n_events = link.state()
        assert tcp[5] == pytest.approx(-0.05, abs=1e-3) and truth["world_t"] > 0.0 and n_events == 0
        assert truth["obj.x"] == pytest.approx(world.scene.truth()["obj.x"], abs=1e-6)
        assert len(link.poses()) == 7 * len(bodies)
        with pytest.raises(HardwareError, match="refused"):
            link.request("fly")
        link.close()
    assert emu.internal_errors == []


def test_a_silent_or_garbled_world_is_a_hardware_fault_within_the_deadline():
    from scooplab.hw.world_link import WorldLink

    master, slave = os.openpty()
    try:
        import tty

        tty.setraw(slave)
        link = WorldLink(os.ttyname(slave), timeout_s=0.02)
        link.truth_fields = ("world_t",)
        t0 = time.monotonic()
        with pytest.raises(HardwareTimeout, match="no reply to 'truth' within 20 ms"):
            link.truth()
        assert time.monotonic() - t0 < 0.02 + SLACK_S
        os.write(master, b"1.0 oops\n")
        with pytest.raises(HardwareError, match="not numbers"):
            link.floats("truth", pending=("truth", time.monotonic(), 0.1))
        os.write(master, b"stale reply\n")  # left over from an abandoned request: dropped, not taken as the next
        time.sleep(0.01)
        pending = link.begin("tcp")
        os.write(master, b"0 0 0.3 0 0 0\n")
        assert link.finish(pending) == "0 0 0.3 0 0 0"
        link.close()
    finally:
        os.close(master)
        os.close(slave)


def test_the_scene_criterion_on_a_rig_without_a_world_is_an_error_not_a_crash():
    judge = HeldAtLiftEnd({"hold_s": 0.2, "max_time_s": 6.0})
    outcome, reason = judge.update(0.1, {"loop_dt_s": 0.002}, {"phase": 1.0})
    assert outcome == "error" and "world = true" in reason
