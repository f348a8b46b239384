"""Paper A's traces: what `scooplab traces` compares between simulated and logged domino scoops.

From the encoders alone, so the rig's logs and the simulation's are computed the same way (the rig has no ground
truth): the four link angles (deg, the rig calibration `scooplab.robots.ddh.theta_from_turns`), the thumb's
attack angle psi (deg, `scoop_geometry.attack_angle_deg` with the trial's gripper_tilt_deg), each fingertip's
height relative to the hand (mm, along the world vertical: the tip in the gripper frame, ``ddh.fingertip`` +
``gripper_from_motor``, projected on the up direction of a hand tilted by gripper_tilt_deg, ``-(x sin tilt +
y cos tilt)``; negative below the gripper origin), and the arm's TCP height (m, from its value at the alignment
event: a rig's base frame and the scene's table have different zeros) and z speed (m/s) where logged.

Named figures (times after the alignment event, normally the collision detection):
* ``tip_rise_{L,R}_mm`` / ``_t_s``: the largest rise of the tip's height relative to the hand over its value at
  the event, inside the window, and when;
* ``psi_drop_deg`` / ``_t_s``: psi at the event minus its smallest value after it, and when;
* ``arm_zero_crossing_s``: the first time the TCP's z speed is >= 0 after the event (linear between samples);
* ``time_to_lift_speed_s``: the first sample at >= 97.5 % of lift_vel_m_s (0.39 m/s at 0.40) after the event.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from scooplab.log.trial_log import TrialLog
from scooplab.robots import ddh
from scooplab.traces.series import Series, field_series

DEFAULT_TILT_DEG = 60.0
LIFT_FRACTION = 0.975


def _tip_height_mm(t0, t1, side: str, tilt_deg: float) -> np.ndarray:
    x, y = ddh.fingertip(t0, t1, side)
    gx, gy = ddh.gripper_from_motor(x, y, side)
    s, c = math.sin(math.radians(tilt_deg)), math.cos(math.radians(tilt_deg))
    return -(np.asarray(gx) * s + np.asarray(gy) * c)


def _psi_deg(t0, t1, tilt_deg: float) -> np.ndarray:
    state = ddh.finger_state(t0, t1, "R")
    d = (np.asarray(state.phi_deg) + tilt_deg) % 180.0
    return np.minimum(d, 180.0 - d)


class ScoopTraces:
    GROUPS = {"link angles": "Link angles (deg)", "psi": "Thumb attack angle psi (deg)",
              "tip heights": "Fingertip heights relative to the hand (mm)", "arm": "Arm: TCP height and z speed"}

    def series(self, log: TrialLog) -> dict[str, Series]:
        out: dict[str, Series] = {}
        obs = log.channels.get("obs")
        params = log.meta.get("params") if isinstance(log.meta.get("params"), dict) else {}
        tilt = float(params.get("gripper_tilt_deg", DEFAULT_TILT_DEG))
        axes = ("L0", "L1", "R0", "R1")
        if obs is not None and len(obs) and all(f"{a}.pos" in obs.fields for a in axes):
            th = {a: np.asarray(ddh.theta_from_turns(obs.column(f"{a}.pos"), a), dtype=float) for a in axes}
            for a in axes:
                out[f"{a} angle"] = Series(obs.time_s, th[a], "deg", "link angles")
            with np.errstate(invalid="ignore"):
                try:
                    out["psi"] = Series(obs.time_s, _psi_deg(th["R0"], th["R1"], tilt), "deg", "psi")
                    for side, (a0, a1) in (("L", ("L0", "L1")), ("R", ("R0", "R1"))):
                        out[f"tip {side} height"] = Series(obs.time_s, _tip_height_mm(th[a0], th[a1], side, tilt),
                                                           "mm", "tip heights")
                except ValueError:  # a pose past the five-bar's singular limit: no kinematics there
                    pass
        for name, unit, relative in (("tcp.z", "m", True), ("tcp.vz", "m/s", False)):
            found = field_series(log, name, ("obs", "obs_arm"))
            if found is not None:  # the height from its value at the event: the rig's base frame has its own zero
                out[name] = Series(found[0], found[1], unit, "arm", relative)
        return out

    def figures(self, series: dict[str, Series], t0: float, window: tuple[float, float],
                params: dict[str, Any]) -> dict[str, tuple[float, str]]:
        out: dict[str, tuple[float, str]] = {}

        def after(s: Series):
            m = (s.t >= t0) & (s.t <= window[1]) & np.isfinite(s.v)
            return s.t[m], s.v[m]

        def at0(s: Series) -> float:
            ok = np.isfinite(s.v)
            return float(np.interp(t0, s.t[ok], s.v[ok])) if ok.any() else math.nan

        for side in "LR":
            s = series.get(f"tip {side} height")
            if s is not None:
                t, v = after(s)
                if t.size:
                    i = int(np.argmax(v))
                    out[f"tip_rise_{side}_mm"] = (float(v[i] - at0(s)), "mm")
                    out[f"tip_rise_{side}_t_s"] = (float(t[i] - t0), "s")
        s = series.get("psi")
        if s is not None:
            t, v = after(s)
            if t.size:
                i = int(np.argmin(v))
                out["psi_drop_deg"] = (float(at0(s) - v[i]), "deg")
                out["psi_drop_t_s"] = (float(t[i] - t0), "s")
        s = series.get("tcp.vz")
        if s is not None:
            t, v = after(s)
            up = np.flatnonzero(v >= 0.0)
            if up.size and up[0] > 0:
                j = up[0]
                frac = -v[j - 1] / (v[j] - v[j - 1]) if v[j] != v[j - 1] else 0.0
                out["arm_zero_crossing_s"] = (float(t[j - 1] + frac * (t[j] - t[j - 1]) - t0), "s")
            lift = params.get("lift_vel_m_s")
            if isinstance(lift, (int, float)) and lift > 0:
                fast = np.flatnonzero(v >= LIFT_FRACTION * float(lift))
                if fast.size:
                    out["time_to_lift_speed_s"] = (float(t[fast[0]] - t0), "s")
        return out


SPEC = ScoopTraces()
