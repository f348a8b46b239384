"""The rig's arm: the simulated speedL arm against the simulation's carriage profile, URArm against a strict
fake of ur_rtde (methods, argument shapes, a controller that stops answering), and the deadline layer."""

from __future__ import annotations

import threading
import time

import pytest

from scooplab.hw.arm import SimulatedArm, URArm
from scooplab.hw.deadline import Deadline, HardwareError, HardwareTimeout
from scooplab.robots.speedl import SpeedlProfile
from tests.hw_helpers import SLACK_S


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_simulated_arm_follows_the_speedl_profile_of_the_simulated_carriage():
    clock = FakeClock()
    arm = SimulatedArm((0.0, 0.0, 0.4), clock=clock, dt_s=0.001)
    ref = SpeedlProfile(1.0, 25.0, (0.0, 0.0, 0.4))
    arm.speedl((0.0, 0.0, -0.47), 0.47)  # the slam of hss_domino_fast
    ref.command((0.0, 0.0, -0.47), 0.47)
    for _ in range(1500):
        ref.step(0.001)
    clock.t = 1.5
    x, y, z, vx, vy, vz = arm.tcp()
    assert (x, y, z) == pytest.approx(tuple(ref.x), abs=1e-12) and vz == pytest.approx(ref.v[2], abs=1e-12)
    assert vz == pytest.approx(-0.47)  # reached the slam speed after 1 s at 0.47 m/s^2
    # the analytic profile, to the 1 ms steps' semi-implicit Euler error (a T dt / 2 = 0.24 mm)
    assert z == pytest.approx(0.4 - 0.5 * 0.47 * 1.0 - 0.47 * 0.5, abs=3e-4)
    arm.stopl(5.0)
    clock.t = 1.5 + 0.47 / 5.0 + 0.01
    assert arm.tcp()[5] == 0.0


def test_simulated_arm_refuses_motion_beyond_its_limits_and_sends_nothing():
    arm = SimulatedArm(clock=FakeClock(), v_max=0.5, a_max=5.0)
    with pytest.raises(HardwareError, match="refusing speedl at 0.6 m/s"):
        arm.speedl((0.0, 0.0, -0.6), 1.0)
    with pytest.raises(HardwareError, match="refusing acceleration 6"):
        arm.speedl((0.0, 0.0, -0.1), 6.0)
    with pytest.raises(HardwareError):
        arm.speedl((float("nan"), 0.0, 0.0), 1.0)
    assert arm.profile.v_cmd == [0.0, 0.0, 0.0]


class StrictControl:
    """ur_rtde.RTDEControlInterface's methods used by URArm, with its argument shapes checked."""

    def __init__(self, hang: threading.Event | None = None):
        self.calls: list[tuple] = []
        self.hang = hang

    def _maybe_hang(self):
        if self.hang is not None and self.hang.is_set():
            time.sleep(10)

    def setWatchdog(self, min_frequency: float = 10.0) -> bool:
        assert isinstance(min_frequency, float)
        self.calls.append(("setWatchdog", min_frequency))
        return True

    def kickWatchdog(self) -> bool:
        self._maybe_hang()
        self.calls.append(("kickWatchdog",))
        return True

    def speedL(self, xd: list, acceleration: float = 0.25, time: float = 0.0) -> bool:
        assert isinstance(xd, list) and len(xd) == 6 and all(isinstance(v, float) for v in xd)
        self._maybe_hang()
        self.calls.append(("speedL", tuple(xd), acceleration))
        return True

    def stopL(self, a: float = 10.0, asynchronous: bool = False) -> None:
        self.calls.append(("stopL", a))

    def stopScript(self) -> None:
        self.calls.append(("stopScript",))

    def disconnect(self) -> None:
        self.calls.append(("disconnect",))


class StrictReceive:
    def __init__(self, pose=(0.1, 0.2, 0.3, 0.0, 3.14, 0.0), speed=(0.0, 0.0, -0.4, 0.0, 0.0, 0.0)):
        self.pose, self.speed = pose, speed

    def getActualTCPPose(self) -> list:
        return list(self.pose)

    def getActualTCPSpeed(self) -> list:
        return list(self.speed)

    def disconnect(self) -> None:
        pass


def test_urarm_speaks_ur_rtde_and_bounds_before_sending():
    c = StrictControl()
    arm = URArm(control=c, receive=StrictReceive(), v_max=0.5, a_max=12.0)
    assert c.calls == [("setWatchdog", 10.0)]
    arm.speedl((0.0, 0.0, -0.47), 0.47)
    arm.kick()
    arm.stopl(5.0)
    assert c.calls[1:] == [("speedL", (0.0, 0.0, -0.47, 0.0, 0.0, 0.0), 0.47), ("kickWatchdog",), ("stopL", 5.0)]
    with pytest.raises(HardwareError, match="refusing"):
        arm.speedl((0.0, 0.0, 0.6), 1.0)
    assert len(c.calls) == 4  # nothing sent
    assert arm.tcp() == (0.1, 0.2, 0.3, 0.0, 0.0, -0.4)
    arm.close()
    assert ("stopScript",) in c.calls


def test_urarm_rejects_a_malformed_tcp_reply():
    arm = URArm(control=StrictControl(), receive=StrictReceive(pose=("x",)))
    with pytest.raises(HardwareError, match="malformed TCP state"):
        arm.tcp()


def test_a_silent_controller_times_out_within_its_deadline_and_wedges_the_arm():
    hang = threading.Event()
    arm = URArm(control=StrictControl(hang), receive=StrictReceive(), timeout_s=0.05)
    hang.set()
    t0 = time.perf_counter()
    with pytest.raises(HardwareTimeout, match="speedL did not return within 50 ms"):
        arm.speedl((0.0, 0.0, -0.1), 1.0)
    assert time.perf_counter() - t0 < 0.05 + SLACK_S   # gave up at the deadline, not after the 10 s hang
    with pytest.raises(HardwareError, match="refusing kickWatchdog"):  # wedged: refused, not queued behind the
        arm.kick()                                                      # hung call (that would time out)


def test_deadline_names_a_driver_exception_on_one_line():
    dl = Deadline("board0", 0.1)

    def boom():
        raise OSError("libusb: device gone")

    with pytest.raises(HardwareError, match=r"^board0: read failed: OSError: libusb: device gone$"):
        dl.call("read", boom)
    assert dl.call("read", lambda: 42) == 42  # an exception is not a wedge
    dl.close()


def test_urarm_without_ur_rtde_says_how_to_install(monkeypatch):
    import builtins

    real = builtins.__import__

    def no_rtde(name, *a, **k):
        if name.startswith("rtde_"):
            raise ImportError(name)
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_rtde)
    with pytest.raises(HardwareError, match=r"ur_rtde is not installed; pip install -e '\.\[rig\]'"):
        URArm("192.168.1.2")
