"""Safety on the rig: every command bounded by the rig's limits before anything is sent, and the fault sequence.

On any fault, timeout or Ctrl-C: stop the arm first (it carries the hand into the table at up to 0.47 m/s),
then disarm every board that answers, all at once and each under its own deadline, so one silent board can
neither keep the others armed nor delay them; then refuse the next trial until the errors are cleared
(`Interlock`). `emergency_stop` returns what it did and when, for the trial's log.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Protocol

from scooplab.hw.deadline import HardwareError
from scooplab.hw.rig_config import AXES, Limits
from scooplab.robots import ddh


class SafetyError(HardwareError):
    """A command outside the rig's limits, or a trial refused while the interlock is tripped."""


def _finite(*values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values)


def check_command(limits: Limits, cmd: dict[str, float]) -> None:
    """Raise SafetyError if a controller command (the slam controllers' COMMAND_FIELDS: per axis input_pos in
    reference turns, pos_gain, vel_gain, bandwidth; arm.vx/vy/vz, arm.acc) leaves the rig's limits."""
    thetas = {}
    for a in AXES:
        pos, kp, kv, bw = (cmd.get(f"{a}.{k}") for k in ("input_pos", "pos_gain", "vel_gain", "bandwidth"))
        if not _finite(pos, kp, kv, bw):
            raise SafetyError(f"axis {a}: refusing a non-finite or missing command ({pos}, {kp}, {kv}, {bw})")
        if not 0.0 <= kp <= limits.pos_gain_max:
            raise SafetyError(f"axis {a}: refusing pos_gain {kp:g}: the rig allows 0..{limits.pos_gain_max:g}")
        if not 0.0 <= kv <= limits.vel_gain_max:
            raise SafetyError(f"axis {a}: refusing vel_gain {kv:g}: the rig allows 0..{limits.vel_gain_max:g}")
        if not 0.0 < bw <= limits.bandwidth_max:
            raise SafetyError(f"axis {a}: refusing input_filter_bandwidth {bw:g}: the rig allows "
                              f"(0, {limits.bandwidth_max:g}]")
        if cmd.get(f"{a}.armed", 1.0) not in (0.0, 1.0):
            raise SafetyError(f"axis {a}: refusing armed = {cmd.get(f'{a}.armed')!r}: expected 1 (closed loop) or 0 "
                              "(idle)")
        theta = float(ddh.theta_from_turns(pos, a))
        lo, hi = limits.theta_deg
        if not lo <= theta <= hi:
            raise SafetyError(f"axis {a}: refusing a set point at {theta:.1f} deg: the rig allows {lo:g}..{hi:g}")
        thetas[a] = theta
    for side, (a0, a1) in ddh.SIDE_AXES.items():
        a2 = abs(thetas[a0] - thetas[a1]) / 2.0
        if a2 > limits.a2_max_deg:
            raise SafetyError(f"finger {side}: refusing set points with a2 = {a2:.1f} deg: the rig allows "
                              f"{limits.a2_max_deg:g} (the five-bar is singular at {ddh.A2_SINGULAR_DEG:.2f})")
    v = [cmd.get(k) for k in ("arm.vx", "arm.vy", "arm.vz")]
    acc = cmd.get("arm.acc")
    if not _finite(*v, acc):
        raise SafetyError(f"arm: refusing a non-finite or missing speedl ({v}, {acc})")
    speed = math.sqrt(sum(c * c for c in v))
    if speed > limits.arm_speed_max_m_s:
        raise SafetyError(f"arm: refusing speedl at {speed:.3g} m/s: the rig allows {limits.arm_speed_max_m_s:g}")
    if not 0.0 <= acc <= limits.arm_acc_max_m_s2:
        raise SafetyError(f"arm: refusing acceleration {acc:.3g} m/s^2: the rig allows "
                          f"0..{limits.arm_acc_max_m_s2:g}")


class Stoppable(Protocol):
    def stopl(self, acc: float) -> None: ...


class Disarmable(Protocol):
    name: str

    def disarm(self) -> None: ...


@dataclass
class StopRecord:
    """What emergency_stop did: (seconds since it began, step, ok, detail) in order."""

    reason: str
    steps: list[tuple[float, str, bool, str]] = field(default_factory=list)

    def ok(self) -> bool:
        return all(ok for _, _, ok, _ in self.steps)

    def as_event(self) -> dict:
        return {"reason": self.reason, "steps": [list(s) for s in self.steps], "ok": self.ok()}


def emergency_stop(reason: str, arm: Stoppable | None, boards: Iterable[Disarmable], stop_acc: float,
                   clock: Callable[[], float] = time.monotonic) -> StopRecord:
    """Arm first, then every board at once (one thread each, so a silent board's deadline does not delay the
    others); a step that fails is recorded and the sequence goes on. Steps are listed arm first, then the
    boards in the order given, each with the time it finished."""
    rec = StopRecord(reason)
    t0 = clock()
    if arm is not None:
        try:
            arm.stopl(stop_acc)
            rec.steps.append((clock() - t0, "arm.stopl", True, f"{stop_acc:g} m/s^2"))
        except Exception as e:  # noqa: BLE001 - a failing arm must not keep the hand armed
            rec.steps.append((clock() - t0, "arm.stopl", False, f"{type(e).__name__}: {e}"))
    boards = list(boards)
    results: list[tuple[float, str, bool, str] | None] = [None] * len(boards)

    def disarm(i: int, board: Disarmable) -> None:
        try:
            board.disarm()
            results[i] = (clock() - t0, f"{board.name}.disarm", True, "idle")
        except Exception as e:  # noqa: BLE001 - disarm the boards that answer
            results[i] = (clock() - t0, f"{board.name}.disarm", False, f"{type(e).__name__}: {e}")

    threads = [threading.Thread(target=disarm, args=(i, b), daemon=True) for i, b in enumerate(boards)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()  # each disarm is bounded by its board's own deadline
    rec.steps += [r for r in results if r is not None]
    return rec


class Interlock:
    """After a fault the rig refuses the next trial until the operator has cleared the errors."""

    def __init__(self):
        self.tripped: str | None = None

    def trip(self, reason: str) -> None:
        if self.tripped is None:
            self.tripped = reason

    def check(self) -> None:
        if self.tripped is not None:
            raise SafetyError(f"refusing the next trial: {self.tripped}; clear the axis errors and re-arm first")

    def clear(self) -> None:
        self.tripped = None
