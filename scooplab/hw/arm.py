"""The arm that carries the hand: a UR10 through ur_rtde, or a simulated arm with the same speedL semantics.

Interface (what the rig plant and the safety layer use; units m, m/s, m/s^2, the robot's base frame, TCP
translation only, as in the authors' scripts):

    speedl(v_xyz, acc)   approach the TCP velocity v at acceleration acc (UR speedL, rotation 0)
    stopl(acc)           decelerate to rest (UR stopL)
    tcp()                (x, y, z, vx, vy, vz): the actual TCP position and velocity
    kick()               feed the arm's watchdog (the UR stops the program when it starves)
    close()

`SimulatedArm` integrates `scooplab.robots.speedl.SpeedlProfile` (the simulated carriage's own profile) on
a clock, wall time by default, so an emulated rig run moves exactly as the simulation's carriage. `URArm`
wraps ur_rtde's RTDEControlInterface / RTDEReceiveInterface (the `rig` extra; imported lazily), every call
under a deadline (`scooplab.hw.deadline`), and refuses speeds and accelerations beyond its limits before
sending anything.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from typing import Any, Protocol

from scooplab.hw.deadline import Deadline, HardwareError
from scooplab.robots.speedl import SpeedlProfile

UR10_SPEED_MAX_M_S = 1.0   # TCP speed the rig config may allow at most (UR10: ~1 m/s typical tool speed)
UR10_ACC_MAX_M_S2 = 25.0   # and the acceleration (above the configs' largest reversal, 11 m/s^2)


class Arm(Protocol):
    def speedl(self, v_xyz: tuple[float, float, float], acc: float) -> None: ...
    def stopl(self, acc: float) -> None: ...
    def tcp(self) -> tuple[float, float, float, float, float, float]: ...
    def kick(self) -> None: ...
    def close(self) -> None: ...


def check_motion(v_xyz, acc: float, v_max: float, a_max: float) -> None:
    """Raise HardwareError for a commanded TCP speed or acceleration beyond the rig's limits (nothing sent)."""
    speed = sum(float(c) ** 2 for c in v_xyz) ** 0.5
    if not speed <= v_max:
        raise HardwareError(f"arm: refusing speedl at {speed:.3g} m/s: the rig allows {v_max:g} m/s")
    if not 0.0 <= float(acc) <= a_max:
        raise HardwareError(f"arm: refusing acceleration {float(acc):.3g} m/s^2: the rig allows 0..{a_max:g}")


class SimulatedArm:
    """A speedL arm on a clock: the TCP starts at `x0` (m, base frame) at rest.

    `clock` returns seconds (default time.monotonic); each call integrates the profile up to now in steps of
    at most `dt_s`, so the motion does not depend on how often it is polled. `latency_s` and `reverse_acc`
    go to the profile (`SpeedlProfile`: command latency, s; the acceleration while the TCP still moves
    against a new command, m/s^2); the defaults (0, None) are the ideal speedl. Give the simulated
    carriage's values so the emulated rig moves as the simulation does.
    """

    def __init__(self, x0=(0.0, 0.0, 0.0), v_max: float = UR10_SPEED_MAX_M_S, a_max: float = UR10_ACC_MAX_M_S2,
                 clock: Callable[[], float] = time.monotonic, dt_s: float = 0.002, *, latency_s: float = 0.0,
                 reverse_acc: float | None = None):
        self.v_max, self.a_max = float(v_max), float(a_max)
        self.latency_s, self.reverse_acc = latency_s, reverse_acc
        self.profile = self.new_profile(x0)
        self._clock, self._dt = clock, float(dt_s)
        self._t = clock()
        self.kicks = 0

    def new_profile(self, x0=(0.0, 0.0, 0.0)) -> SpeedlProfile:
        """A fresh profile at rest at `x0` with this arm's limits, latency and reversal acceleration."""
        return SpeedlProfile(self.v_max, self.a_max, x0, latency_s=self.latency_s, reverse_acc=self.reverse_acc)

    def _advance(self) -> None:
        now = self._clock()
        while now - self._t > 1e-12:
            h = min(self._dt, now - self._t)
            self.profile.step(h)
            self._t += h

    def speedl(self, v_xyz, acc: float) -> None:
        check_motion(v_xyz, acc, self.v_max, self.a_max)
        self._advance()
        self.profile.command(v_xyz, acc)

    def stopl(self, acc: float) -> None:
        check_motion((0.0, 0.0, 0.0), acc, self.v_max, self.a_max)
        self._advance()
        self.profile.stop(acc)

    def tcp(self) -> tuple[float, float, float, float, float, float]:
        self._advance()
        x, v = self.profile.x, self.profile.v
        return (x[0], x[1], x[2], v[0], v[1], v[2])

    def kick(self) -> None:
        self.kicks += 1

    def close(self) -> None:
        pass


class URArm:
    """A UR arm over ur_rtde. `control` / `receive` may be given (tests pass strict fakes); otherwise they are
    created for `host`. Every call waits at most `timeout_s`; a call that overruns wedges the arm (further
    calls fail at once) so the safety sequence can go on to the hand."""

    def __init__(self, host: str = "", *, v_max: float = UR10_SPEED_MAX_M_S, a_max: float = UR10_ACC_MAX_M_S2,
                 timeout_s: float = 0.05, watchdog_hz: float = 10.0, control: Any = None, receive: Any = None):
        self.v_max, self.a_max = float(v_max), float(a_max)
        self._dl = Deadline("arm", timeout_s)
        if control is None or receive is None:
            try:
                import rtde_control
                import rtde_receive
            except ImportError:
                raise HardwareError("arm: ur_rtde is not installed; pip install -e '.[rig]'") from None
            connect = max(1.0, 20 * timeout_s)  # connecting takes longer than a control call
            control = self._dl.call("connect", rtde_control.RTDEControlInterface, host, timeout_s=connect)
            receive = self._dl.call("connect", rtde_receive.RTDEReceiveInterface, host, timeout_s=connect)
        self._c, self._r = control, receive
        if watchdog_hz > 0 and not self._dl.call("setWatchdog", self._c.setWatchdog, float(watchdog_hz)):
            raise HardwareError("arm: the controller refused setWatchdog")

    def speedl(self, v_xyz, acc: float) -> None:
        check_motion(v_xyz, acc, self.v_max, self.a_max)
        xd = [float(v_xyz[0]), float(v_xyz[1]), float(v_xyz[2]), 0.0, 0.0, 0.0]
        if not self._dl.call("speedL", self._c.speedL, xd, float(acc)):
            raise HardwareError("arm: speedL was refused by the controller")

    def stopl(self, acc: float) -> None:
        check_motion((0.0, 0.0, 0.0), acc, self.v_max, self.a_max)
        self._dl.call("stopL", self._c.stopL, float(acc))

    def tcp(self) -> tuple[float, float, float, float, float, float]:
        pose = self._dl.call("getActualTCPPose", self._r.getActualTCPPose)
        speed = self._dl.call("getActualTCPSpeed", self._r.getActualTCPSpeed)
        try:
            out = tuple(float(v) for v in (*pose[:3], *speed[:3]))
        except (TypeError, ValueError, IndexError):
            raise HardwareError(f"arm: malformed TCP state {pose!r} / {speed!r}") from None
        if len(out) != 6:
            raise HardwareError(f"arm: malformed TCP state {pose!r} / {speed!r}")
        return out  # type: ignore[return-value]

    def kick(self) -> None:
        self._dl.call("kickWatchdog", self._c.kickWatchdog)

    def close(self) -> None:
        for what, fn in (("stopScript", getattr(self._c, "stopScript", None)),
                         ("disconnect", getattr(self._c, "disconnect", None)),
                         ("disconnect", getattr(self._r, "disconnect", None))):
            if fn is not None:
                with contextlib.suppress(HardwareError):
                    self._dl.call(what, fn)
        self._dl.close()
