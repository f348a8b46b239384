"""Reader of the paper A authors' own rig logs: `scooplab import ddh-logger data.json ...`.

The authors' logger (JS-RML/high_speed_scooping: ``script/ddh.py`` ``logging_job`` / ``display_log`` before
930ed59, ``script/data_logger.py`` from 930ed59) saved each scoop as JSON, in three layouts, told apart here by
content:

* ``samples`` (673301a): a list of samples ``{"t": Unix ms, "L0".."R1": link angles (deg), "L0_cmd".."R1_cmd":
  commanded link angles (deg), "phi": the thumb's surface angle right_phi (deg)}`` at ~40 Hz (``log_rate`` 100
  less the reads);
* ``columns`` (21c0f80): a dict of columns with ``t`` (ms from the first sample), the angles and commands,
  ``L_stiff`` / ``R_stiff`` (the commanded pos_gain of each finger, (turn/s)/turn), ``psi`` (right_phi + the
  gripper tilt, deg) and ``t_cmd`` (ms: the sample that saw the first tip command, ``set_left_tip`` /
  ``set_right_tip``);
* ``columns+arm`` (8d4838b, bb5c4e2, 930ed59): three logging threads, each column on its thread's clock (ms
  from that thread's first sample; the threads start within a few ms of each other): ``t`` with the angles,
  commands, stiffness and (bb5c4e2, 930ed59) ``UR_Z_SPD`` (the TCP's z speed, m/s); ``t2`` with ``UR_Z`` (the
  TCP's height, m; 8d4838b: also ``UR_Z_SPD``); ``t3`` with ``psi``; ``t_col`` (ms on ``t``'s clock: the sample
  whose end-of-sample check saw the script's ``collided`` flag) and, from bb5c4e2, ``cmd_t`` / ``cmd_spd``: the
  speedl profile the logger *drew* from the configuration (``get_cmd_spd``: waypoints, not commands sent).

Mapping, in the ``ddh_rig`` scene's names and units (`ddh_scoop.OBS_FIELDS`, `scooping.COMMAND_FIELDS`):
link angles -> ``{axis}.pos`` in encoder turns through the rig calibration (`scooplab.robots.ddh.turns_from_theta`,
the authors' own offsets and directions), commanded angles -> ``{axis}.input_pos``, ``L_stiff`` -> ``L0.pos_gain``
and ``L1.pos_gain`` (``R_stiff`` likewise), ``UR_Z_SPD`` -> ``tcp.vz``, ``UR_Z`` -> ``tcp.z``. Channels: ``obs``
and ``cmd`` on ``t``'s clock, ``obs_arm`` on ``t2``'s, ``logger`` (the logger's own psi, ``psi_deg``) on the clock
it was logged on, ``arm_cmd_drawn`` (``arm.vz``) on ``cmd_t``. Ticks are the log's milliseconds (tick_s = 1 ms),
every sample kept where it was taken. What a layout lacks (velocities, currents, the arm's commands, the phase)
is absent.

The ``collision_detected`` event: at ``t_col`` where logged, else at ``t_cmd``, else at the first sample whose
commands (stiffness, or commanded angles) differ from the first sample's; its ``source`` says which. Its detail
gives what the simulation's controller gives (`scooping.Scooping`): the thumb's a2 and attack angle psi at that
sample (from the link angles, with the declared ``gripper_tilt_deg``, default the authors' 60), and the TCP's
z speed where logged.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from scooplab.experiments.scooping.ddh_scoop import OBS_FIELDS
from scooplab.experiments.scooping.scoop_geometry import THUMB_SIDE, attack_angle_deg, finger_a2_deg
from scooplab.experiments.scooping.scooping import COMMAND_FIELDS
from scooplab.importing.trials import Imported, ImportProblem, channel, check_clock
from scooplab.log.trial_log import Event
from scooplab.log.units import Field, Fields
from scooplab.robots import ddh

AXES = ("L0", "L1", "R0", "R1")
TICK_S = 0.001  # the logger's stamps are whole milliseconds (round(time.time() * 1000))
DEFAULT_TILT_DEG = 60.0  # hss.yaml gripper_tilt: what display_log added to phi for these logs
EXPECTED = ("the authors' data_logger JSON: a list of samples, or a dict of columns, with t (ms) and the link "
            "angles L0, L1, R0, R1 (deg)")
LOGGER_FIELDS = Fields([Field("psi_deg", "deg", "thumb attack angle as the authors' logger computed it "
                                                "(right_phi + the gripper tilt)")])
DRAWN_FIELDS = Fields([Field("arm.vz", "m/s", "the logger's drawn speedl profile (get_cmd_spd: configured "
                                              "waypoints, not the commands sent)")])
THREAD1 = (*AXES, *(f"{a}_cmd" for a in AXES), "L_stiff", "R_stiff", "phi")
KNOWN = {*THREAD1, "t", "t2", "t3", "UR_Z", "UR_Z_SPD", "psi", "t_col", "t_cmd", "cmd_t", "cmd_spd"}


def _columns(doc: Any) -> tuple[str, dict[str, list]]:
    if isinstance(doc, list):
        if not doc or not all(isinstance(s, dict) for s in doc):
            raise ImportProblem(f"a list that is not of samples: expected {EXPECTED}")
        keys = list(doc[0])
        if any(list(s) != keys and set(s) != set(keys) for s in doc):
            raise ImportProblem("samples with different keys: every sample of a 'samples' log has the same fields")
        return "samples", {k: [s[k] for s in doc] for k in keys}
    if isinstance(doc, dict):
        if not all(isinstance(v, list) for v in doc.values()):
            bad = next(k for k, v in doc.items() if not isinstance(v, list))
            raise ImportProblem(f"column {bad!r} is not a list: expected {EXPECTED}")
        layout = "columns+arm" if ("t2" in doc or "t3" in doc) else "columns"
        return layout, dict(doc)
    raise ImportProblem(f"a JSON {type(doc).__name__}: expected {EXPECTED}")


def _numbers(name: str, values: list) -> np.ndarray:
    if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in values):
        raise ImportProblem(f"column {name!r} holds a value that is not a number")
    arr = np.asarray(values, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ImportProblem(f"column {name!r} holds a non-finite value")
    return arr


def _clock(name: str, values: list) -> np.ndarray:
    arr = _numbers(name, values)
    if not np.all(arr == np.round(arr)):
        raise ImportProblem(f"clock {name!r} is not in whole milliseconds")
    ticks = arr.astype(np.int64)
    check_clock(name, ticks)
    return ticks


def _scalar(cols: dict[str, list], name: str) -> int | None:
    if name not in cols:
        return None
    v = _numbers(name, cols[name])
    if v.shape != (1,) or v[0] != round(v[0]):
        raise ImportProblem(f"{name!r} must be one whole number of milliseconds, e.g. [1166]")
    return int(v[0])


def _on(cols: dict[str, np.ndarray], clocks: dict[str, np.ndarray], name: str, allowed: tuple[str, ...]) -> str:
    """The clock a column was logged on: the one (of `allowed`) whose length it has."""
    for c in allowed:
        if c in clocks and len(cols[name]) == len(clocks[c]):
            return c
    lengths = ", ".join(f"{c} has {len(clocks[c])}" for c in allowed if c in clocks)
    raise ImportProblem(f"column {name!r} has {len(cols[name])} samples, no clock has as many ({lengths})")


def _first_change(ticks: np.ndarray, cols: dict[str, np.ndarray], names: list[str]) -> int | None:
    if not names:
        return None
    block = np.column_stack([cols[n] for n in names])
    moved = np.flatnonzero(np.any(block != block[0], axis=1))
    return int(ticks[moved[0]]) if moved.size else None


def _settings(cols: dict[str, np.ndarray], raw: dict[str, list]) -> dict[str, Any]:
    """The script's parameters the log itself shows (stiffness per phase; the drawn speedl profile's speeds)."""
    out: dict[str, Any] = {}
    for side, role in (("L", "finger"), ("R", "thumb")):
        k = cols.get(f"{side}_stiff")
        if k is None:
            continue
        steps = [float(k[0])] + [float(v) for i, v in enumerate(k[1:], 1) if v != k[i - 1]]
        out[f"{role}_prescoop_stiffness"] = steps[0]
        if len(steps) >= 3:
            out[f"{role}_scoop_stiffness"] = steps[1]
        out[f"{role}_grasp_stiffness"] = steps[-1]
    if "cmd_t" in raw and "cmd_spd" in raw:  # get_cmd_spd: 0, 0, -smack, -smack, +lift, +lift, 0, 0
        t = _numbers("cmd_t", raw["cmd_t"]) / 1000.0
        v = _numbers("cmd_spd", raw["cmd_spd"])
        if len(t) == len(v) == 8 and v[2] < 0 < v[4]:
            smack, lift, t_ramp = -v[2], v[4], t[4] - t[3]
            out["smack_vel_m_s"], out["lift_vel_m_s"] = float(smack), float(lift)
            if t_ramp > 0:
                acc_slow = lift / t_ramp
                out["slow_dist_m"] = float(smack**2 / (2 * acc_slow))
                out["lift_dist_m"] = float(lift * (t[5] - t[4]) + lift**2 / (2 * acc_slow))
    return out


def read(data: bytes, name: str, declared: dict[str, Any]) -> Imported:
    """One logger file -> Imported (see the module docstring); ImportProblem names what was expected."""
    try:
        doc = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as e:
        raise ImportProblem(f"not JSON ({str(e).splitlines()[0][:80]}): expected {EXPECTED}") from None
    layout, raw = _columns(doc)
    missing = [k for k in ("t", *AXES) if k not in raw]
    if missing:
        raise ImportProblem(f"no {', '.join(missing)}: expected {EXPECTED}")
    notes = []
    unknown = sorted(set(raw) - KNOWN)
    if unknown:
        notes.append(f"columns not imported (not the logger's): {', '.join(unknown)}")
    clocks = {"t": _clock("t", raw["t"])}
    if len(clocks["t"]) < 2:
        raise ImportProblem(f"{len(clocks['t'])} sample(s) on the clock t: a logged trial has at least 2")
    start_unix_s = None
    if layout == "samples" and clocks["t"][0] > 10**12:  # Unix ms: relative to the first sample, as display_log
        start_unix_s = float(clocks["t"][0]) / 1000.0
        clocks["t"] = clocks["t"] - clocks["t"][0]
    for c in ("t2", "t3"):
        if c in raw:
            clocks[c] = _clock(c, raw[c])
    drawn = None
    if "cmd_t" in raw:
        drawn = _numbers("cmd_t", raw["cmd_t"]).astype(np.int64)
    cols = {k: _numbers(k, v) for k, v in raw.items()
            if k in KNOWN and k not in clocks and k not in ("t_col", "t_cmd", "cmd_t")}
    t = clocks["t"]
    for k in (n for n in THREAD1 if n in cols):
        _on(cols, clocks, k, ("t",))
    tilt = float(declared.get("gripper_tilt_deg", DEFAULT_TILT_DEG))

    # obs / cmd on thread 1's clock
    pos = {a: ddh.turns_from_theta(cols[a], a) for a in AXES}
    obs_names, obs_vals = ["t", *(f"{a}.pos" for a in AXES)], [t * TICK_S, *(pos[a] for a in AXES)]
    chans = {}
    vz_clock = _on(cols, clocks, "UR_Z_SPD", ("t", "t2")) if "UR_Z_SPD" in cols else None
    if vz_clock == "t":
        obs_names.append("tcp.vz")
        obs_vals.append(cols["UR_Z_SPD"])
    chans["obs"] = channel(obs_names, t, np.column_stack(obs_vals), TICK_S, OBS_FIELDS)
    cmd_names, cmd_vals = [], []
    for a in AXES:
        if f"{a}_cmd" in cols:
            cmd_names.append(f"{a}.input_pos")
            cmd_vals.append(ddh.turns_from_theta(cols[f"{a}_cmd"], a))
        if f"{a[0]}_stiff" in cols:
            cmd_names.append(f"{a}.pos_gain")
            cmd_vals.append(cols[f"{a[0]}_stiff"])
    if cmd_names:
        chans["cmd"] = channel(cmd_names, t, np.column_stack(cmd_vals), TICK_S, COMMAND_FIELDS)
    if "UR_Z" in cols:
        if "t2" not in clocks:
            raise ImportProblem("UR_Z without its clock t2")
        _on(cols, clocks, "UR_Z", ("t2",))
        names, vals = ["t", "tcp.z"], [clocks["t2"] * TICK_S, cols["UR_Z"]]
        if vz_clock == "t2":
            names.append("tcp.vz")
            vals.append(cols["UR_Z_SPD"])
        chans["obs_arm"] = channel(names, clocks["t2"], np.column_stack(vals), TICK_S, OBS_FIELDS)
    if "psi" in cols:
        pc = _on(cols, clocks, "psi", ("t3", "t") if "t3" in clocks else ("t",))
        chans["logger"] = channel(["psi_deg"], clocks[pc], cols["psi"], TICK_S, LOGGER_FIELDS)
    elif "phi" in cols:
        chans["logger"] = channel(["psi_deg"], t, cols["phi"] + tilt, TICK_S, LOGGER_FIELDS)
        notes.append(f"psi_deg = the logged phi + gripper_tilt_deg {tilt:g} (as display_log drew it)")
    if drawn is not None and "cmd_spd" in cols:
        if len(cols["cmd_spd"]) != len(drawn):
            raise ImportProblem(f"cmd_spd has {len(cols['cmd_spd'])} values, cmd_t {len(drawn)}")
        if np.all(np.diff(drawn) > 0):
            chans["arm_cmd_drawn"] = channel(["arm.vz"], drawn, cols["cmd_spd"], TICK_S, DRAWN_FIELDS)
        else:  # get_cmd_spd rounds the slam ramp to whole seconds: its end can fall after t_col
            notes.append("the drawn speedl profile (cmd_t, cmd_spd) goes back in time; not imported as a channel")

    # the collision detection
    t_col, t_cmd = _scalar(raw, "t_col"), _scalar(raw, "t_cmd")
    stiff = [k for k in ("L_stiff", "R_stiff") if k in cols]
    if t_col is not None:
        tick, source = t_col, "t_col: the logger's sample that saw the script's collided flag"
    elif t_cmd is not None:
        tick, source = t_cmd, "t_cmd: the logger's sample that saw the first tip command (set_left/right_tip)"
    else:
        names = stiff or [f"{a}_cmd" for a in AXES if f"{a}_cmd" in cols]
        tick = _first_change(t, cols, names)
        source = f"command change: the first sample whose {' / '.join(names)} differ from the first sample's"
    events = []
    if tick is not None:
        if not t[0] <= tick <= t[-1]:
            raise ImportProblem(f"the collision time {tick} ms lies outside the log's clock t ({t[0]}..{t[-1]} ms)")
        i = int(np.clip(np.searchsorted(t, tick), 0, len(t) - 1))
        row = {f"{a}.pos": float(pos[a][i]) for a in AXES}
        detail: dict[str, Any] = {"source": source, "a2_deg": finger_a2_deg(row, THUMB_SIDE),
                                  "psi_deg": attack_angle_deg(row, THUMB_SIDE, tilt)}
        if vz_clock == "t":
            detail["tcp_vz"] = float(cols["UR_Z_SPD"][i])
        events.append(Event(tick=tick, time_s=tick * TICK_S, kind="collision_detected", detail=detail))
        notes.append(f"collision_detected from {source.split(':')[0]}")
    else:
        notes.append("no collision_detected: no t_col, no t_cmd and the commands never change")
    settings = {k: v for k, v in _settings(cols, raw).items() if math.isfinite(v)}
    return Imported(layout=layout, tick_s=TICK_S, channels=chans, events=events, scene="ddh_rig",
                    controller="scooping", paper="A", settings=settings, notes=notes, start_unix_s=start_unix_s,
                    criterion="operator_label")
