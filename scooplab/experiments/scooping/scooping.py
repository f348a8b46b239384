"""Paper A's high-speed scooping (top-down), commanding the rig's own set points: ODrive and UR speedl.

Followed, not copied: the authors' public script ``HKUST-RML/high_speed_scooping``,
``script/scooping_primitives.py``, class ``HighSpeedScooping``:

- ``initialize_pose``: the prescoop fingertip set points from the object geometry and the gripper tilt
  (:func:`prescoop_points`), the prescoop gains per finger (``ddh.arm(pos_gain=..., BW=digits_speed)``);
- ``simple_scoop``: record the thumb's a2, slam down with ``speedl([0, 0, -smack_vel], smack_acc)``, watch
  ``right_a2 - a2_init > 0.3``; on collision set the scoop gains, command both tips to
  ``digit_grasp_position`` (the right one with y negated), reverse the arm with
  ``speedl([0, 0, lift_vel], v_collide^2 / (2 slow_dist))``; once the TCP's z speed is no longer negative set
  the grasp gains; lift ``lift_dist`` from there and ``stopl(stop_acc)``.

and the driver ``HKUST-RML/ddh_driver``, ``ddh_driver/gripper.py`` (``Gripper.arm`` defaults
``vel_gain=1``; ``set_stiffness`` changes ``pos_gain`` only; ``right_a2``; ``ik_finger_tip`` /
``ik_finger_pos``, which clamp the distal-joint distance to ``r_max = l1 + l2 - r_max_offset``) and
``ddh_driver/actuator.py`` (``stiffness`` = ``controller.config.pos_gain``, ``bandwidth`` =
``controller.config.input_filter_bandwidth``, ``theta`` setter -> ``controller.input_pos`` in turns).

Roles (top-down scooping, as in the script): the left finger "L" is the *finger* (presses on the object),
the right finger "R" the *thumb* (slides on the surface and penetrates under it); collision is watched on
the thumb. The fingertip kinematics, frames and calibration are ``scooplab.robots.ddh``'s.

Two declared readings of paper A's fragile-object gains ("suitably lowering both the P-gains ... and D-gains",
Sec. IV-B), both off by default (the script as it runs: vel_gain 1 in every phase):

- ``finger_slam_disarmed``: the authors' commented-out fragile option. ``hss_test.ipynb`` follows
  ``initialize_pose`` with ``# gripper.disarm('L') # for fragile`` (``ddh.py`` ``disarm``: ``requested_state =
  AXIS_STATE_IDLE``, no torque: zero P and zero D), and ``simple_scoop`` re-arms the finger on the collision with
  ``# self.ddh.arm(pos_gain=self.fg_scp_stiff, BW=self.digits_spd, finger='L') #for fragile`` (``arm``'s
  default ``vel_gain=1``). The finger's two axes get ``armed`` 0 (idle; and ``pos_gain`` 0, ``vel_gain`` 0) from
  the slam's first tick to the collision detection, their ``input_pos`` following their own ``pos`` reading
  (a board re-arms from ``pos_estimate``: ODrive 0.5 ``axis.cpp``); from the collision on the
  SCOOP phase's commands apply (finger_scoop_stiffness, the phase's vel_gain, digits_speed).
- ``fragile_vel_gain``: a lowered ``vel_gain`` on all four axes in the phases of Table I's "initial" gains and
  the scoop (PRESCOOP, SLAM, SCOOP, and ABORTED, which keeps the prescoop commands); LIFT and HOLD (Table I's
  "final" gains, the same in its high- and low-gain rows) keep ``vel_gain``.

What this adds to the script: a PRESCOOP phase that waits for the digits to settle on their set points
before the slam (the script's blocking ``set_pose`` gave them that time), an approach deadline and a travel
budget (no collision by then: ABORTED, arm stopped), a collision rise that fits below the five-bar's singular
limit (``collision_threshold_deg``: the script's 0.3 deg wherever a2 can rise that far, which is every pose of the
authors' configs), and a lift closed on the measured TCP height instead of a sleep computed from the nominal profile.

Observation used, per control tick: ``t`` (s); ``{axis}.pos`` (ODrive ``encoder.pos_estimate``, turns) and
``{axis}.vel`` (turns/s) for the axes L0, L1, R0, R1; ``tcp.z`` (m, base frame, up) and ``tcp.vz`` (m/s).
Command: ``COMMAND_FIELDS``, all floats, in that order.
"""

from __future__ import annotations

from collections import deque
from enum import IntEnum
from typing import Any

from scooplab.controllers.base import Controller
from scooplab.experiments.scooping.scoop_geometry import (  # noqa: F401 (re-exported: the sequence's geometry)
    DRIVER_R_MAX_MM,
    DRIVER_R_MAX_OFFSET_MM,
    FINGER_SIDE,
    THUMB_SIDE,
    PrescoopPoints,
    attack_angle_deg,
    collision_rise_deg,
    finger_a2_deg,
    prescoop_points,
    tip_setpoint_turns,
)
from scooplab.log.units import Field, Fields, states_of
from scooplab.params import Param
from scooplab.robots import ddh

AXES = ("L0", "L1", "R0", "R1")
# Per axis, the ODrive's own names and units; then the UR speedL arguments (TCP velocity, base frame)
AXIS_COMMANDS = (
    Field("input_pos", "turns", "set point (controller.input_pos)"),
    Field("pos_gain", "(turn/s)/turn", "stiffness (controller.config.pos_gain)"),
    Field("vel_gain", "Nm/(turn/s)", "velocity gain (controller.config.vel_gain)"),
    Field("bandwidth", "1/s", "input filter bandwidth (controller.config.input_filter_bandwidth)"),
    Field("armed", "1", "axis state (requested_state): 1 closed loop control, 0 idle (disarmed)"),
)
ARM_COMMANDS = (
    *(Field(f"arm.v{a}", "m/s", f"arm TCP velocity {a}, base frame (speedL)") for a in "xyz"),
    Field("arm.acc", "m/s^2", "arm acceleration (speedL)"),
)
AXIS_FIELDS = tuple(f.name for f in AXIS_COMMANDS)
ARM_FIELDS = tuple(f.name for f in ARM_COMMANDS)


def command_fields(phases: type[IntEnum]) -> Fields:
    """The slam controllers' command: per axis `AXIS_COMMANDS`, then `ARM_COMMANDS`, then the phase code
    (named by `phases`)."""
    per_axis = [Field(f"{a}.{f.name}", f.unit, f"axis {a} {f.label}") for a in AXES for f in AXIS_COMMANDS]
    return Fields([*per_axis, *ARM_COMMANDS, Field("phase", "1", "controller phase", states_of(phases))])

class ScoopPhase(IntEnum):
    """Phases of a slam-and-grasp trial, logged as the command field ``phase`` (its integer code)."""

    PRESCOOP = 0  # digits to their prescoop set points at the prescoop gains, arm still, waiting to settle
    SLAM = 1      # arm down at smack_vel, watching a2 for the collision
    SCOOP = 2     # collision: scoop gains, tips to the grasp position, arm reversing (a = v^2 / (2 slow_dist))
    LIFT = 3      # TCP z speed no longer negative: grasp gains, lifting lift_dist
    HOLD = 4      # lifted: arm stopped at stop_acc, grasp held
    ABORTED = 5   # no collision within the deadline / travel budget, or digits never settled: arm stopped


COMMAND_FIELDS = command_fields(ScoopPhase)


# --- parameters ------------------------------------------------------------------------------------------------

_CFG = ("the authors' hss_domino_fast.yaml (high_speed_scooping/config; shared/reference/scooping_configs.csv)")


def safety_params(approach_travel_m: float = 0.25) -> dict[str, Param]:
    """What the authors' script lacked: settle wait, approach deadline, travel budget (shared by both)."""
    return {
        "collision_threshold_deg": Param(
            0.3, "collision when the watched a2 exceeds its value at slam start by more than this, deg; "
            "simple_scoop's `a2_cur - a2_init > 0.3`. Where a2 at slam start lies nearer the five-bar's singular "
            "limit (ddh.A2_SINGULAR_DEG, 44.43 deg) than this, a2 cannot rise this far (pushed on at the limit "
            "the linkage folds through and a2 falls): the rise waited for is then half the room left, "
            "(A2_SINGULAR_DEG - a2_init) / 2, and a pose whose rise would be under settle_a2_deg (not to be told "
            "from rest) aborts before the slam, reason 'collision_undetectable' (scoop_geometry.collision_rise_deg; "
            "ours: every pose of the authors' configs leaves room for 0.3 deg)", lo=0.01, hi=10.0),
        "approach_timeout_s": Param(
            5.0, "no collision this long after the slam started: abort, arm stopped, s; the script's "
            "speedl(..., t=5) lets the arm stop after 5 s anyway", lo=0.05, hi=30.0),
        "approach_travel_m": Param(
            approach_travel_m, "no collision after the TCP went down this far from its height at slam start: "
            "abort, m; default the authors' gripper_height (0.25 m, the gripper's start height above the table), "
            "the arm still travels v^2 / (2 stop_acc) while stopping", lo=0.005, hi=1.0),
        "settle_min_s": Param(
            0.2, "the slam starts no sooner than this after the first tick (digits moving to their prescoop set "
            "points), s; ours", lo=0.0, hi=10.0),
        "settle_window_s": Param(
            0.05, "and only once the watched a2 stayed within settle_a2_deg over this long, s; ours (one still "
            "tick may be an overshoot's turning point)", lo=0.0, hi=5.0),
        "settle_a2_deg": Param(
            0.05, "spread of the watched a2 over settle_window_s that still counts as settled, deg; ours (the "
            "baseline a2 must not be read while the watched digit moves: a sixth of the 0.3 deg collision "
            "threshold, 2 counts of the 14-bit encoders; judged on positions, since the board's velocity "
            "estimate dithers by ~0.03 turn/s at rest)", lo=0.0, hi=5.0),
        "settle_timeout_s": Param(
            3.0, "digits not settled this long after the first tick: abort, s; ours (digits_speed 5 settles "
            "in about 1.2 s)", lo=0.0, hi=30.0),
        "stop_acc_m_s2": Param(
            5.0, "deceleration of the arm's stop (after the lift, at abort, while settling), m/s^2; the configs' "
            "stop_acc, and stopl(5) on the script's error path", lo=0.1, hi=20.0),
    }


PARAMS: dict[str, Param] = {
    "object_length_mm": Param(43.0, f"object length along the scooping direction, mm; object_length of {_CFG}",
                              lo=1.0, hi=300.0),
    "object_thickness_mm": Param(3.0, "object thickness, mm; object_thickness of the configs (read but unused by "
                                 "the set points in the authors' initialize_pose; for scenes and reports)",
                                 lo=0.05, hi=50.0),
    "gripper_tilt_deg": Param(60.0, f"gripper tilt, deg: angle between the gripper's approach axis and the "
                              f"surface (90 = normal to it; initialize_pose tilts the tool by rotate_xt(90 - tilt)); "
                              f"gripper_tilt of {_CFG}", lo=0.0, hi=90.0),
    "contact_distance_mm": Param(150.0, f"distance from the gripper frame to the surface when the fingertips "
                                 f"touch it, mm; contact_distance of {_CFG}", lo=90.0, hi=170.0),
    "finger_prescoop_position": Param(0.9, f"finger's prescoop point F_dist / object_length from the scooping "
                                      f"edge, dimensionless; {_CFG}", lo=0.0, hi=2.0),
    "thumb_prescoop_position": Param(0.2, f"thumb's prescoop point T_dist / object_length beyond the scooping "
                                     f"edge, dimensionless; {_CFG}", lo=0.0, hi=2.0),
    "thumb_offset_mm": Param(0.0, "thumb's prescoop point moved this far past the support surface (along its normal, "
                             "away from the gripper), mm: wall_init's thumb_offset ('thumb offset: increase contact "
                             "range', script/scooping_primitives.py), 20 for the book on a wall (hss_test.ipynb: "
                             "scoop.wall_init(-0.2, 20)); 0: initialize_pose, the top-down rows (prescoop_points)",
                             lo=-50.0, hi=50.0),
    "gripper_center": Param(0.8, f"gripper centre line center_dist / object_length from the scooping edge, "
                            f"dimensionless; {_CFG}", lo=0.0, hi=3.0),
    "digits_speed": Param(100.0, f"ODrive input_filter_bandwidth of every axis, all phases, 1/s (higher = faster "
                          f"digits; ddh.arm(BW=digits_speed)); {_CFG}", lo=0.1, hi=1000.0),
    "finger_prescoop_stiffness": Param(30.0, f"finger (L) pos_gain before the slam, (turn/s)/turn; {_CFG}",
                                       lo=0.0, hi=500.0),
    "thumb_prescoop_stiffness": Param(60.0, f"thumb (R) pos_gain before the slam, (turn/s)/turn; {_CFG}",
                                      lo=0.0, hi=500.0),
    "finger_scoop_stiffness": Param(50.0, f"finger pos_gain from the collision, (turn/s)/turn; {_CFG}",
                                    lo=0.0, hi=500.0),
    "thumb_scoop_stiffness": Param(80.0, f"thumb pos_gain from the collision, (turn/s)/turn; {_CFG}",
                                   lo=0.0, hi=500.0),
    "finger_grasp_stiffness": Param(100.0, f"finger pos_gain once the arm moves up, (turn/s)/turn; {_CFG}",
                                    lo=0.0, hi=500.0),
    "thumb_grasp_stiffness": Param(100.0, f"thumb pos_gain once the arm moves up, (turn/s)/turn; {_CFG}",
                                   lo=0.0, hi=500.0),
    "digit_grasp_x_mm": Param(155.0, f"x of digit_grasp_position, the tips' set point from the collision, mm, "
                              f"motor frame (both tips); {_CFG}", lo=0.0, hi=170.0),
    "digit_grasp_y_mm": Param(45.0, f"y of digit_grasp_position, mm, left motor frame; the right tip gets -y "
                              f"(simple_scoop: grasp_pos * [1, -1]); {_CFG}", lo=-170.0, hi=170.0),
    "smack_vel_m_s": Param(0.47, f"slam speed, m/s, straight down; the slam's speedl acceleration is the same "
                           f"number in m/s^2 (smack_acc = smack_vel in every config); smack_vel of {_CFG}",
                           lo=0.01, hi=1.0),
    "slow_dist_m": Param(0.02, f"braking distance after the collision, m: the arm reverses with a = v^2 / "
                         f"(2 slow_dist), v the TCP z speed at detection; slow_dist of {_CFG}", lo=0.001, hi=0.2),
    "lift_vel_m_s": Param(0.47, f"lift speed, m/s; lift_vel of {_CFG}", lo=0.01, hi=1.0),
    "lift_dist_m": Param(0.22, f"lift, m, from where the TCP z speed turned non-negative to the start of the stop; "
                         f"lift_dist of {_CFG}. At least 0.001: at 0 the hold starts with the object still on the "
                         "table, and every trial fails", lo=0.001, hi=1.0),
    "vel_gain": Param(1.0, "ODrive vel_gain of every axis, all phases, Nm/(turn/s); the driver's Gripper.arm "
                      "default (the script never changes it)", lo=0.0, hi=10.0),
    "finger_slam_disarmed": Param(
        False, "true: the finger (L) is disarmed for the slam and re-armed at the collision, the authors' "
        "commented-out fragile option (`# gripper.disarm('L') # for fragile` after initialize_pose in "
        "script/hss_test.ipynb; `# self.ddh.arm(pos_gain=self.fg_scp_stiff, BW=self.digits_spd, finger='L') "
        "#for fragile` in simple_scoop, script/scooping_primitives.py; both committed commented out with "
        "hss_cracker.yaml and hss_doritos.yaml, JS-RML/high_speed_scooping 0fa3a94; whether they ran for Table I "
        "is not recorded). From the slam's first tick to the collision detection its axes get pos_gain 0 and "
        "vel_gain 0 and armed 0 (ddh.py disarm: AXIS_STATE_IDLE, zero P and zero D), input_pos "
        "following their own pos reading (a board re-arms from pos_estimate); from the collision the scoop phase's "
        "commands (finger_scoop_stiffness, that phase's vel_gain: arm()'s default 1 unless fragile_vel_gain is set, "
        "digits_speed). Default false: the script as it runs"),
    "fragile_vel_gain": Param(
        -1.0, "ODrive vel_gain of all four axes in the prescoop, slam and scoop phases (Table I's 'initial' gains "
        "and the scoop; an aborted trial keeps the prescoop commands), Nm/(turn/s); the lift and hold (Table I's "
        "'final' gains, equal in its high- and low-gain rows) keep vel_gain. Negative (default -1): off, vel_gain "
        "in every phase. Paper A gives no D value ('lowering both the P-gains ... and D-gains', Sec. IV-B) and the "
        "ICRA script keeps vel_gain 1; the group's 2024 follow-up on other boards and arm "
        "(JS-RML/Advanced-high-speed-scooping, GRIPPER/OBJECTS/Cracker.py 0.15, Chip.py 0.1) sets one value on all "
        "four axes before and after the collision: the practice, not a value for this rig", lo=-1.0, hi=10.0),
    "fragile_reading_role": Param(
        "", "which reading of a Table I row this condition is, as its protocol declares before the run: "
        "'primary' (the reading the report's findings use), 'alternative' (shown beside the paper's row, never "
        "used for a finding), '' (the row's only reading); changes no command, only labels the trials",
        choices=("", "primary", "alternative")),
    **safety_params(),
}


# --- the sequence ------------------------------------------------------------------------------------------------

class SlamSequence(Controller):
    """Settle -> slam -> (collision on a2) -> close while reversing -> grasp gains when rising -> lift -> hold.

    The sequence shared by scooping and direct pinch grasping. Subclasses say which digits are watched
    (``_watched_a2``), the digit commands of each phase (``_digit_plan``), the slam speed (``_smack_vel``) and
    the reversal's acceleration (``_reverse_acc``).
    """

    HOLD_PHASE = "hold"  # the run index's t_hold_s

    COMMAND_FIELDS = COMMAND_FIELDS
    PHASES: type[IntEnum] = ScoopPhase

    def reset(self) -> None:
        super().reset()
        self.phase = self.PHASES(ScoopPhase.PRESCOOP)
        P = self.params
        self._plan = self._digit_plan()  # {phase code: {axis field: value}} for the 16 digit fields
        self._t0: float | None = None
        self._a2_hist: deque[tuple[float, float]] = deque()  # (t, watched a2) over the settle window
        self._t_slam = 0.0
        self._z_slam = 0.0
        self._a2_init = 0.0
        self._rise = float(P["collision_threshold_deg"])  # the a2 rise that counts as the collision, deg
        self._z_stop = 0.0
        self._acc_rev = 0.0
        self._vel_up = float(P["lift_vel_m_s"])
        self.collision: dict[str, float] | None = None

    # hooks
    def _digit_plan(self) -> dict[int, dict[str, float]]:
        raise NotImplementedError

    def _watched_a2(self, obs: dict[str, float]) -> float:
        raise NotImplementedError

    def _smack_vel(self) -> float:
        return float(self.params["smack_vel_m_s"])

    def _reverse_acc(self, vz_collide: float) -> float:
        """simple_scoop: acc_slow = spd_collide^2 / (2 slow_dist)."""
        return vz_collide**2 / (2.0 * self.params["slow_dist_m"])

    # helpers
    @staticmethod
    def _digits(targets: dict[str, float], gains: dict[str, float], vel_gain: float,
                bandwidth: float) -> dict[str, float]:
        out: dict[str, float] = {}
        for a in AXES:
            out[f"{a}.input_pos"] = float(targets[a])
            out[f"{a}.pos_gain"] = float(gains[a])
            out[f"{a}.vel_gain"] = float(vel_gain)
            out[f"{a}.bandwidth"] = float(bandwidth)
            out[f"{a}.armed"] = 1.0
        return out

    def _enter(self, code: ScoopPhase, t: float, **detail: Any) -> None:
        self.set_phase(self.PHASES(int(code)), t, **detail)

    def _abort(self, t: float, reason: str, **detail: Any) -> None:
        self.events.append(("aborted", {"reason": reason, "t": t, **detail}))
        self._enter(ScoopPhase.ABORTED, t, reason=reason)

    def _settled(self, obs: dict[str, float], t: float) -> bool:
        """The watched a2's spread over the last settle_window_s is within settle_a2_deg (window covered)."""
        P = self.params
        hist = self._a2_hist
        hist.append((t, self._watched_a2(obs)))
        start = t - P["settle_window_s"] + 1e-9
        # keep the newest sample at or before the window's start: with a rig's uneven ticks no sample may
        # fall exactly on it, and the window must still count as covered
        while len(hist) > 1 and hist[1][0] <= start:
            hist.popleft()
        if hist[0][0] > start:
            return False
        values = [a2 for _, a2 in hist]
        return max(values) - min(values) <= P["settle_a2_deg"]

    def step(self, obs: dict[str, float]) -> dict[str, float]:
        t = float(obs["t"])
        P = self.params
        code = int(self.phase)
        if code == ScoopPhase.PRESCOOP:
            if self._t0 is None:
                self._t0 = t
            settled = self._settled(obs, t)
            if settled and t - self._t0 >= P["settle_min_s"] - 1e-12:
                # simple_scoop: a2_init read just before the slam's speedl
                self._a2_init = self._watched_a2(obs)
                self._t_slam, self._z_slam = t, float(obs["tcp.z"])
                threshold = float(P["collision_threshold_deg"])
                self._rise = collision_rise_deg(self._a2_init, threshold)
                capped = {} if self._rise == threshold else {"collision_rise_deg": self._rise}
                if self._rise < P["settle_a2_deg"]:
                    self._abort(t, "collision_undetectable", a2_init_deg=self._a2_init, **capped)
                else:
                    self._enter(ScoopPhase.SLAM, t, a2_init_deg=self._a2_init, tcp_z=self._z_slam, **capped)
            elif t - self._t0 >= P["settle_timeout_s"]:
                self._abort(t, "digits_not_settled")
        elif code == ScoopPhase.SLAM:
            a2 = self._watched_a2(obs)
            z = float(obs["tcp.z"])
            if a2 - self._a2_init > self._rise:
                vz = float(obs["tcp.vz"])
                # the script falls back to -smack_vel when get_tcp_speed() reads 0.0; a non-negative reading
                # mid-slam is as implausible, so it gets the same fallback
                v_used = vz if vz < 0.0 else -self._smack_vel()
                self._acc_rev = self._reverse_acc(v_used)
                self.collision = {"a2_deg": a2, "a2_init_deg": self._a2_init, "t": t, "tcp_vz": vz,
                                  "tcp_z": z, "reverse_acc_m_s2": self._acc_rev}
                if "gripper_tilt_deg" in P:  # the thumb's attack angle (a direct pinch has none)
                    self.collision["psi_deg"] = attack_angle_deg(obs, THUMB_SIDE, float(P["gripper_tilt_deg"]))
                self.events.append(("collision_detected", dict(self.collision)))
                self._enter(ScoopPhase.SCOOP, t)
            elif t - self._t_slam >= P["approach_timeout_s"]:
                self._abort(t, "approach_timeout", t_slam=self._t_slam)
            elif self._z_slam - z > P["approach_travel_m"]:
                self._abort(t, "approach_travel", travel_m=self._z_slam - z)
        elif code == ScoopPhase.SCOOP:
            # simple_scoop: `while get_tcp_speed()[2] < 0: continue`, then the grasp stiffness
            if float(obs["tcp.vz"]) >= 0.0:
                self._z_stop = float(obs["tcp.z"])
                self._enter(ScoopPhase.LIFT, t, tcp_z=self._z_stop)
        elif code == ScoopPhase.LIFT:
            lifted = float(obs["tcp.z"]) - self._z_stop
            if lifted >= P["lift_dist_m"]:
                self._enter(ScoopPhase.HOLD, t, lifted_m=lifted)
        return self._command()

    def _command(self) -> dict[str, float]:
        code = int(self.phase)
        cmd = dict(self._plan[code])
        if code == ScoopPhase.SLAM:
            v = self._smack_vel()
            vz, acc = -v, v  # speedl([0, 0, -smack_vel], smack_acc) with smack_acc = smack_vel
        elif code in (ScoopPhase.SCOOP, ScoopPhase.LIFT):
            vz, acc = self._vel_up, self._acc_rev  # speedl([0, 0, lift_vel], acc_slow)
        else:
            vz, acc = 0.0, float(self.params["stop_acc_m_s2"])  # stopl(stop_acc)
        cmd["arm.vx"] = 0.0
        cmd["arm.vy"] = 0.0
        cmd["arm.vz"] = float(vz)
        cmd["arm.acc"] = float(acc)
        cmd["phase"] = float(code)
        return cmd


class Scooping(SlamSequence):
    """Top-down high-speed scooping (paper A; ``scooping_primitives.HighSpeedScooping.simple_scoop``).

    After ``reset`` (run by the constructor), ``prescoop`` holds the :class:`PrescoopPoints` of the current
    parameters; ``setpoints()`` the digits' set points in turns. Both raise ValueError at construction for a
    parameter set whose tips are out of reach, before any tick.
    """

    name = "scooping"
    SCENES = ("ddh_scoop", "ddh_rig")
    PARAMS = PARAMS
    PHASES = ScoopPhase

    def setpoints(self) -> dict[str, dict[str, float]]:
        """{"prescoop": {axis: turns}, "grasp": {axis: turns}}; raises ValueError for unreachable targets."""
        P = self.params
        pts = prescoop_points(P["object_length_mm"], P["gripper_tilt_deg"], P["contact_distance_mm"],
                              P["finger_prescoop_position"], P["thumb_prescoop_position"], P["gripper_center"],
                              float(P.get("thumb_offset_mm", 0.0)))  # .get: logs from before it replay as recorded
        self.prescoop = pts
        gx, gy = P["digit_grasp_x_mm"], P["digit_grasp_y_mm"]
        pre = {**tip_setpoint_turns(*pts.finger_motor, FINGER_SIDE), **tip_setpoint_turns(*pts.thumb_motor,
                                                                                          THUMB_SIDE)}
        grasp = {**tip_setpoint_turns(gx, gy, FINGER_SIDE), **tip_setpoint_turns(gx, -gy, THUMB_SIDE)}
        return {"prescoop": pre, "grasp": grasp}

    def _gains(self, stage: str) -> dict[str, float]:
        f, th = self.params[f"finger_{stage}_stiffness"], self.params[f"thumb_{stage}_stiffness"]
        fa, ta = ddh.SIDE_AXES[FINGER_SIDE], ddh.SIDE_AXES[THUMB_SIDE]
        return {fa[0]: f, fa[1]: f, ta[0]: th, ta[1]: th}

    def reset(self) -> None:
        super().reset()
        P = self.params
        # .get: a log recorded before these parameters existed replays with the behaviour it was recorded with
        self._disarm_finger = bool(P.get("finger_slam_disarmed", False))
        self._slam_begun = False

    def fragile_vel_gain(self) -> float | None:
        """The vel_gain of the prescoop, slam and scoop phases when ``fragile_vel_gain`` is set, else None."""
        v = float(self.params.get("fragile_vel_gain", -1.0))
        return v if v >= 0.0 else None

    def _digit_plan(self) -> dict[int, dict[str, float]]:
        P = self.params
        sp = self.setpoints()
        vg, bw = P["vel_gain"], P["digits_speed"]
        low = self.fragile_vel_gain()
        vg_early = vg if low is None else low  # Table I's "initial" gains and the scoop
        pre = self._digits(sp["prescoop"], self._gains("prescoop"), vg_early, bw)
        scoop = self._digits(sp["grasp"], self._gains("scoop"), vg_early, bw)
        grasp = self._digits(sp["grasp"], self._gains("grasp"), vg, bw)
        S = ScoopPhase
        return {S.PRESCOOP: pre, S.SLAM: pre, S.ABORTED: pre, S.SCOOP: scoop, S.LIFT: grasp, S.HOLD: grasp}

    def finger_disarmed(self) -> bool:
        """The finger's axes carry no commanded torque now: ``finger_slam_disarmed``, the slam begun and no
        collision detected yet (an abort during the slam leaves the finger disarmed)."""
        return self._disarm_finger and self._slam_begun and self.collision is None

    def step(self, obs: dict[str, float]) -> dict[str, float]:
        cmd = super().step(obs)
        if not self._disarm_finger:
            return cmd
        if int(self.phase) == ScoopPhase.SLAM:
            self._slam_begun = True
        if self.finger_disarmed():
            for a in ddh.SIDE_AXES[FINGER_SIDE]:
                cmd[f"{a}.input_pos"] = float(obs[f"{a}.pos"])
                cmd[f"{a}.pos_gain"] = 0.0
                cmd[f"{a}.vel_gain"] = 0.0
                cmd[f"{a}.armed"] = 0.0
        return cmd

    def _watched_a2(self, obs: dict[str, float]) -> float:
        return finger_a2_deg(obs, THUMB_SIDE)


__all__ = ["AXES", "COMMAND_FIELDS", "PARAMS", "PrescoopPoints", "Scooping", "ScoopPhase", "SlamSequence",
           "attack_angle_deg", "finger_a2_deg", "prescoop_points", "safety_params", "tip_setpoint_turns"]
