"""A rig's own description (TOML): boards and ports, encoder calibration, the limits safety enforces, the arm.

Controllers and logs speak the reference calibration of `scooplab.robots.ddh` (the authors'
ddh_scooping.yaml), so a rig whose encoders were zeroed differently is translated at the boundary: raw
board turns -> link angle (this rig's calibration) -> reference turns, and back for set points. The same
protocol then runs on any rig, and its logs compare with the simulation's channel for channel.

Example (every key optional except [boards]; the defaults are the reference calibration and the limits
below):

    [boards]
    transport = "ascii"              # or "usb" (the odrive package)
    L = "/dev/ttyACM0"               # the board of finger L: axis0 = L0, axis1 = L1 (ascii: a serial port)
    R = "/dev/ttyACM1"               #                     R: axis0 = R0, axis1 = R1 (usb: a serial number)
    baud = 115200
    [calibration]                    # per axis: encoder turns at the motor's zero, direction, link angle there
    L0 = { offset_turns = -0.3436, dir = -1, link_offset_deg = 45.0 }
    [limits]
    pos_gain_max = 500.0             # (turn/s)/turn
    vel_gain_max = 5.0               # Nm/(turn/s)
    bandwidth_max = 1000.0           # input_filter_bandwidth, 1/s
    a2_max_deg = 44.0                # half-opening below the five-bar's singular 44.43 deg
    theta_deg = [-180.0, 180.0]      # link angles a set point may ask for
    arm_speed_max_m_s = 0.6
    arm_acc_max_m_s2 = 15.0
    [arm]
    host = "192.168.1.10"            # ur_rtde; omit (or simulated = true) for the simulated arm
    [timing]
    call_timeout_s = 0.02            # every board call
    arm_timeout_s = 0.05             # every arm call
    watchdog_timeout_s = 0.1         # the ODrive watchdog while armed
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from scooplab.robots import ddh

AXES = ("L0", "L1", "R0", "R1")
BOARD_AXES = {"L": ("L0", "L1"), "R": ("R0", "R1")}  # board -> (axis0, axis1)


class RigConfigError(Exception):
    """A rig file that cannot be used: str() is `file: key: what is wrong`."""


@dataclass(frozen=True)
class Calibration:
    """One axis: encoder turns at the motor's zero, direction (+-1), link angle there (deg)."""

    offset_turns: float
    dir: int
    link_offset_deg: float

    def theta(self, raw_turns: float) -> float:
        return 360.0 * self.dir * (raw_turns - self.offset_turns) + self.link_offset_deg

    def raw(self, theta_deg: float) -> float:
        return (theta_deg - self.link_offset_deg) / (360.0 * self.dir) + self.offset_turns


def reference_calibration() -> dict[str, Calibration]:
    return {a: Calibration(ddh.MOTOR_OFFSET_TURNS[a], ddh.MOTOR_DIR[a], ddh.LINK_OFFSET_DEG[a]) for a in AXES}


@dataclass(frozen=True)
class Limits:
    pos_gain_max: float = 500.0
    vel_gain_max: float = 5.0
    bandwidth_max: float = 1000.0
    a2_max_deg: float = 44.0
    theta_deg: tuple[float, float] = (-180.0, 180.0)
    arm_speed_max_m_s: float = 0.6
    arm_acc_max_m_s2: float = 15.0


@dataclass(frozen=True)
class RigConfig:
    path: str
    transport: str
    boards: dict[str, str]            # "L" / "R" -> port (ascii) or serial number (usb)
    baud: int = 115200
    calibration: dict[str, Calibration] = field(default_factory=reference_calibration)
    limits: Limits = field(default_factory=Limits)
    arm_host: str = ""                # "" = the simulated arm
    call_timeout_s: float = 0.02
    arm_timeout_s: float = 0.05
    watchdog_timeout_s: float = 0.1

    # raw board turns <-> the reference turns that controllers and logs use
    def to_reference(self, axis: str, raw_turns: float) -> float:
        return ddh.turns_from_theta(self.calibration[axis].theta(raw_turns), axis)

    def from_reference(self, axis: str, ref_turns: float) -> float:
        return self.calibration[axis].raw(ddh.theta_from_turns(ref_turns, axis))


def _num(path: str, key: str, value: Any, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
        raise RigConfigError(f"{path}: {key}: expected a number in {lo:g} .. {hi:g}, got {value!r}")
    return float(value)


def _table(path: str, doc: dict, name: str, known: set[str]) -> dict:
    tab = doc.get(name, {})
    if not isinstance(tab, dict):
        raise RigConfigError(f"{path}: [{name}]: expected a table")
    for k in tab:
        if k not in known:
            raise RigConfigError(f"{path}: {name}.{k}: unknown key; expected one of {', '.join(sorted(known))}")
    return tab


def loads(text: str, path: str = "<rig>") -> RigConfig:
    """Parse and check a rig file. Raises RigConfigError (one line) for anything unusable."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise RigConfigError(f"{path}: not TOML: {e}") from None
    for k in doc:
        if k not in ("boards", "calibration", "limits", "arm", "timing"):
            raise RigConfigError(f"{path}: [{k}]: unknown table; expected boards, calibration, limits, arm, timing")
    boards = _table(path, doc, "boards", {"transport", "L", "R", "baud"})
    transport = boards.get("transport", "ascii")
    if transport not in ("ascii", "usb"):
        raise RigConfigError(f"{path}: boards.transport: expected \"ascii\" or \"usb\", got {transport!r}")
    ports = {}
    for side in ("L", "R"):
        v = boards.get(side)
        if not isinstance(v, str) or not v:
            raise RigConfigError(f"{path}: boards.{side}: expected the board's port or serial number (a string)")
        ports[side] = v
    baud = int(_num(path, "boards.baud", boards.get("baud", 115200), 1200, 4_000_000))

    cal = reference_calibration()
    for axis, entry in _table(path, doc, "calibration", set(AXES)).items():
        if not isinstance(entry, dict) or set(entry) - {"offset_turns", "dir", "link_offset_deg"}:
            raise RigConfigError(f"{path}: calibration.{axis}: expected {{offset_turns, dir, link_offset_deg}}")
        ref = cal[axis]
        d = entry.get("dir", ref.dir)
        if d not in (1, -1) or isinstance(d, bool):
            raise RigConfigError(f"{path}: calibration.{axis}.dir: expected 1 or -1, got {d!r}")
        cal[axis] = Calibration(_num(path, f"calibration.{axis}.offset_turns", entry.get("offset_turns",
                                                                                          ref.offset_turns), -1e3, 1e3),
                                int(d), _num(path, f"calibration.{axis}.link_offset_deg",
                                             entry.get("link_offset_deg", ref.link_offset_deg), -360.0, 360.0))

    lim_tab = _table(path, doc, "limits", set(Limits.__dataclass_fields__))
    d = Limits()
    theta = lim_tab.get("theta_deg", list(d.theta_deg))
    if (not isinstance(theta, list) or len(theta) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in theta)
            or not -360 <= theta[0] < theta[1] <= 360):
        raise RigConfigError(f"{path}: limits.theta_deg: expected [low, high] in -360 .. 360 deg")
    limits = Limits(
        _num(path, "limits.pos_gain_max", lim_tab.get("pos_gain_max", d.pos_gain_max), 0.0, 5000.0),
        _num(path, "limits.vel_gain_max", lim_tab.get("vel_gain_max", d.vel_gain_max), 0.0, 100.0),
        _num(path, "limits.bandwidth_max", lim_tab.get("bandwidth_max", d.bandwidth_max), 0.0, 8000.0),
        _num(path, "limits.a2_max_deg", lim_tab.get("a2_max_deg", d.a2_max_deg), 0.0, ddh.A2_SINGULAR_DEG),
        (float(theta[0]), float(theta[1])),
        _num(path, "limits.arm_speed_max_m_s", lim_tab.get("arm_speed_max_m_s", d.arm_speed_max_m_s), 0.0, 1.0),
        _num(path, "limits.arm_acc_max_m_s2", lim_tab.get("arm_acc_max_m_s2", d.arm_acc_max_m_s2), 0.0, 25.0))

    arm = _table(path, doc, "arm", {"host", "simulated"})
    host = arm.get("host", "")
    if not isinstance(host, str):
        raise RigConfigError(f"{path}: arm.host: expected the controller's address (a string)")
    if arm.get("simulated", not host) is True:
        host = ""
    timing = _table(path, doc, "timing", {"call_timeout_s", "arm_timeout_s", "watchdog_timeout_s"})
    return RigConfig(
        path, transport, ports, baud, cal, limits, host,
        _num(path, "timing.call_timeout_s", timing.get("call_timeout_s", 0.02), 1e-3, 5.0),
        _num(path, "timing.arm_timeout_s", timing.get("arm_timeout_s", 0.05), 1e-3, 5.0),
        _num(path, "timing.watchdog_timeout_s", timing.get("watchdog_timeout_s", 0.1), 1e-3, 10.0))


def load(path: str | Path) -> RigConfig:
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise RigConfigError(f"{path}: cannot read: {getattr(e, 'strerror', None) or e}") from None
    return loads(text, str(path))
