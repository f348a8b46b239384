"""Kinematics of paper A's direct-drive hand (DDH): two fingers, each a symmetric five-bar linkage.

Pure functions (math and numpy only, no simulator or hardware imports) shared by the simulator, the
controllers and the rig driver. Sources:

- paper A (Mak, Xu and Seo, "High-Speed Scooping", ICRA 2023; ``shared/seeds/000_0aafd7f1687f50ca.txt``),
  Sec. III: each two-DOF finger is a symmetric five-bar linkage driven by two T-Motor GB54-2 gimbal motors
  without gearing, AS5048A encoders, ODrive controllers, 25 g per digit;
- ``shared/reference/README.md``, paragraphs "Direct-drive hand geometry", "The driver's kinematic
  convention" and "Rig calibration": the authors' public driver defaults, formulas and calibration.

Frames (all planar, lengths in mm, angles in degrees, counter-clockwise positive about +z):

- Gripper frame: origin on the gripper centre line between the two motor axes; x along the approach axis,
  from the palm toward the fingertips (the fingertips work at x of about 100..165 mm); y across the hand,
  from the left finger's motor (y = -35 mm) to the right finger's (y = +35 mm); z = x cross y, along the
  motor shafts, normal to the plane of the linkages.
- Motor frame of finger ``side`` ("L" or "R"): origin on that finger's motor axis, at
  ``P_gripper_Motor{side} = (0, MOTOR_Y_MM[side], 0)``, axes parallel to the gripper frame's (a pure
  translation; the README gives only the origins, the axes follow the authors' scooping script, which maps
  gripper-frame targets to motor-frame targets by subtracting ``P_gripper_Motor{side}``). Link angles
  theta are measured from the motor frame's +x axis, counter-clockwise.

Per finger (the driver's convention): link angles theta0, theta1 of the two proximal links (both on the same
motor axis); ``a1 = (theta0 + theta1) / 2`` is the direction of the distal joint, ``a2 = |theta0 - theta1| / 2``
half the opening. The right finger has ``R0 = a1 - a2, R1 = a1 + a2``, the left ``L0 = a1 + a2,
L1 = a1 - a2``; :func:`link_angles` returns (theta0, theta1) in that order. The forward kinematics use only
``|theta0 - theta1|``, so swapping theta0 and theta1 gives the same pose.

The right finger is the mirror image of the left about the motor x-axis: the left pose at link angles
(t0, t1) mirrored (y -> -y, angles negated) is the right pose at (-t0, -t1).

All functions accept scalars or numpy arrays (broadcast together); scalar inputs give Python floats.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

# --- Geometry (README "Direct-drive hand geometry", the authors' driver defaults) -----------------------------
L1_MM = 50.0            # proximal link length (motor axis to the proximal/distal joint)
L2_MM = 35.0            # distal link length (proximal/distal joint to the distal joint)
L3_MM = 80.04           # fingertip distance from the distal joint
GAMMA_DEG = 160.66      # angle between the distal link l2 and the fingertip segment l3
BETA_DEG = 150.0        # angle between the distal link l2 and the finger surface
MOTOR_Y_MM = {"L": -35.0, "R": 35.0}  # motor axes in the gripper frame: P_gripper_MotorL/R = (0, -/+35, 0) mm

# --- Hardware (paper A Sec. III and README) ------------------------------------------------------------------
DIGIT_MASS_KG = 0.025   # paper A: "25 g for each digit"
ENCODER_CPR = 16384     # AS5048A, 14 bit, over SPI (README): counts per motor turn

# --- Rig calibration (README "Rig calibration"): theta = 360 dir (pos_estimate - offset) + link_offset -----
AXES = ("R0", "R1", "L0", "L1")
SIDE_AXES = {"R": ("R0", "R1"), "L": ("L0", "L1")}  # (theta0 axis, theta1 axis) per finger
MOTOR_OFFSET_TURNS = {      # encoder pos_estimate (turns) at the motor's zero position
    "R0": 0.30837726593,
    "R1": -0.153398513794,
    "L0": -0.343551635742,
    "L1": -0.0488748550415,
}
MOTOR_DIR = {"R0": -1, "R1": 1, "L0": -1, "L1": 1}             # sign from encoder turns to link angle
LINK_OFFSET_DEG = {"R0": -45.0, "R1": 45.0, "L0": 45.0, "L1": -45.0}  # link angle at the motor's zero

# --- Derived workspace limits ----------------------------------------------------------------------------
A2_SINGULAR_DEG = math.degrees(math.asin(L2_MM / L1_MM))  # ~44.43: l1 sin a2 = l2, distal links collinear
# Virtual link from the proximal/distal joint (end of the proximal link carrying the finger) to the fingertip:
# the distal link and the fingertip segment are one rigid body, so this length is constant.
_V_X = L2_MM - L3_MM * math.cos(math.radians(GAMMA_DEG))
_V_Y = L3_MM * math.sin(math.radians(GAMMA_DEG))
VIRTUAL_LINK_MM = math.hypot(_V_X, _V_Y)                   # ~113.66
_DELTA_RAD = math.atan2(_V_Y, _V_X)                        # ~13.49 deg: virtual link vs. distal link
_K = L1_MM / L2_MM                                         # law of sines: sin a3 = (l1 / l2) sin a2
_S_MAX_RAD = math.radians(A2_SINGULAR_DEG) + math.pi / 2   # a2 + a3 at the singular limit (a3 = 90 deg)
TIP_REACH_MAX_MM = L1_MM + VIRTUAL_LINK_MM                 # ~163.66: farthest fingertip from the motor axis
A2_TIP_FARTHEST_DEG = math.degrees(math.atan2(math.sin(_DELTA_RAD), _K + math.cos(_DELTA_RAD)))  # ~5.55


def _tip_distance(a2_rad: float) -> float:
    s = a2_rad + math.asin(min(1.0, _K * math.sin(a2_rad)))  # a2 + a3
    return math.sqrt(L1_MM**2 + VIRTUAL_LINK_MM**2 + 2 * L1_MM * VIRTUAL_LINK_MM * math.cos(s - _DELTA_RAD))


TIP_REACH_STRAIGHT_MM = _tip_distance(0.0)                                  # ~162.70: a2 = 0 (links aligned)
TIP_REACH_MIN_MM = _tip_distance(math.radians(A2_SINGULAR_DEG))             # ~97.85: singular limit (excluded)

_SIDES = ("L", "R")


@dataclass(frozen=True)
class FingerState:
    """Pose of one finger in its motor frame (mm, deg); fields are floats or numpy arrays alike.

    Attributes:
        distal_x_mm: x of the distal joint.
        distal_y_mm: y of the distal joint.
        tip_x_mm: x of the fingertip.
        tip_y_mm: y of the fingertip.
        phi_deg: finger-surface angle from the motor frame's +x axis, counter-clockwise.
        a1_deg: direction of the distal joint, (theta0 + theta1) / 2.
        a2_deg: half the opening, |theta0 - theta1| / 2.
        a3_deg: angle at the distal joint between the line to the motor axis and the distal link.
    """

    distal_x_mm: float | np.ndarray
    distal_y_mm: float | np.ndarray
    tip_x_mm: float | np.ndarray
    tip_y_mm: float | np.ndarray
    phi_deg: float | np.ndarray
    a1_deg: float | np.ndarray
    a2_deg: float | np.ndarray
    a3_deg: float | np.ndarray

    @property
    def distal(self) -> tuple:
        """(x, y) of the distal joint, mm, motor frame."""
        return self.distal_x_mm, self.distal_y_mm

    @property
    def tip(self) -> tuple:
        """(x, y) of the fingertip, mm, motor frame."""
        return self.tip_x_mm, self.tip_y_mm


def _out(v):
    """Python float for 0-d results, the array otherwise."""
    v = np.asarray(v, dtype=float)
    return float(v) if v.ndim == 0 else v


def _side_sign(side: str) -> float:
    if side not in _SIDES:
        raise ValueError(f"side must be 'L' or 'R', got {side!r}")
    return 1.0 if side == "L" else -1.0


def _calibration(axis: str) -> tuple[float, int, float]:
    if axis not in MOTOR_OFFSET_TURNS:
        raise ValueError(f"axis must be one of {AXES}, got {axis!r}")
    return MOTOR_OFFSET_TURNS[axis], MOTOR_DIR[axis], LINK_OFFSET_DEG[axis]


def a1_a2(theta0, theta1):
    """Change of variables from link angles to the five-bar's direction and half-opening.

    Args:
        theta0: link angle of proximal link 0 (R0 or L0), deg, motor frame.
        theta1: link angle of proximal link 1 (R1 or L1), deg, motor frame.

    Returns:
        (a1, a2) in deg: a1 = (theta0 + theta1) / 2 is the direction of the distal joint from the motor
        axis, a2 = |theta0 - theta1| / 2 >= 0 half the angle between the proximal links.
    """
    t0 = np.asarray(theta0, dtype=float)
    t1 = np.asarray(theta1, dtype=float)
    return _out((t0 + t1) / 2), _out(np.abs(t0 - t1) / 2)


def link_angles_from_a1_a2(a1, a2, side: str):
    """Inverse of :func:`a1_a2` in the driver's per-side order.

    Args:
        a1: direction of the distal joint, deg, motor frame.
        a2: half the opening, deg (>= 0 for the conventional order).
        side: "R" gives (R0, R1) = (a1 - a2, a1 + a2); "L" gives (L0, L1) = (a1 + a2, a1 - a2).

    Returns:
        (theta0, theta1) in deg.
    """
    s = _side_sign(side)
    a1 = np.asarray(a1, dtype=float)
    a2 = np.asarray(a2, dtype=float)
    return _out(a1 + s * a2), _out(a1 - s * a2)


def _check_a2(a2_rad) -> None:
    a2 = np.atleast_1d(np.asarray(a2_rad, dtype=float))
    # l1 sin a2 >= l2: the distal links cannot close. a2 >= 90 deg is excluded too: past 180 - 44.43 deg the
    # sine test passes again, but that is the five-bar's other assembly mode, not reachable without
    # passing through the singular pose.
    bad = ~((L1_MM * np.sin(a2) < L2_MM) & (a2 < math.pi / 2))
    if np.any(bad):
        a2_deg = math.degrees(float(a2[bad][0]))
        raise ValueError(
            f"a2 = {a2_deg:.6g} deg beyond the linkage's reach: l1 sin a2 must stay below l2 "
            f"(a2 < {A2_SINGULAR_DEG:.4f} deg)"
        )


def _a3_rad(a2_rad: np.ndarray) -> np.ndarray:
    """a3 of the valid branch (0..90 deg), same triangle as l1^2 = l2^2 + r^2 - 2 l2 r cos a3.

    In the triangle motor axis / proximal joint / distal joint, l1 sin a2 = l2 sin a3 and
    r = l1 cos a2 + l2 cos a3; atan2 keeps full precision near a2 = 0, where arccos of the law of
    cosines would lose half the digits.
    """
    h = L1_MM * np.sin(a2_rad)
    return np.arctan2(h, np.sqrt(L2_MM**2 - h**2))


def distal_joint(theta0, theta1):
    """Position of the distal joint (the five-bar's closing joint) in the motor frame.

    Args:
        theta0: link angle of proximal link 0, deg, motor frame.
        theta1: link angle of proximal link 1, deg, motor frame.

    Returns:
        (x, y) in mm, motor frame: r (cos a1, sin a1) with r = l1 cos a2 + sqrt(l2^2 - l1^2 sin^2 a2).

    Raises:
        ValueError: if l1 sin a2 >= l2 (a2 at or beyond about 44.43 deg), where the distal links cannot close;
            also for a2 >= 90 deg (the five-bar's other assembly mode).
    """
    a1, a2 = a1_a2(theta0, theta1)
    a1r, a2r = np.radians(a1), np.radians(a2)
    _check_a2(a2r)
    r = L1_MM * np.cos(a2r) + np.sqrt(L2_MM**2 - (L1_MM * np.sin(a2r)) ** 2)
    return _out(r * np.cos(a1r)), _out(r * np.sin(a1r))


def finger_state(theta0, theta1, side: str) -> FingerState:
    """Forward kinematics of one finger: distal joint, fingertip, finger-surface angle, a1, a2, a3.

    Args:
        theta0: link angle R0 or L0, deg, motor frame of ``side``.
        theta1: link angle R1 or L1, deg, motor frame of ``side``.
        side: "L" (left finger, the scooping "finger") or "R" (right finger, the "thumb").

    Returns:
        FingerState in the motor frame (mm, deg). The fingertip direction from the distal joint is
        q = a1 + s (a3 + gamma - 180) and the finger surface phi = a1 + s (a3 + beta - 180), s = +1 for
        "L" and -1 for "R"; tip = distal + l3 (cos q, sin q).

    Raises:
        ValueError: for an unknown side or a2 beyond the linkage's reach (see :func:`distal_joint`).
    """
    s = _side_sign(side)
    dx, dy = distal_joint(theta0, theta1)
    a1, a2 = a1_a2(theta0, theta1)
    a3 = np.degrees(_a3_rad(np.radians(a2)))
    q = np.radians(a1 + s * (a3 + GAMMA_DEG - 180.0))
    phi = a1 + s * (a3 + BETA_DEG - 180.0)
    return FingerState(
        distal_x_mm=dx,
        distal_y_mm=dy,
        tip_x_mm=_out(dx + L3_MM * np.cos(q)),
        tip_y_mm=_out(dy + L3_MM * np.sin(q)),
        phi_deg=_out(phi),
        a1_deg=a1,
        a2_deg=a2,
        a3_deg=_out(a3),
    )


def fingertip(theta0, theta1, side: str):
    """Fingertip position of finger ``side`` in its motor frame.

    Args:
        theta0: link angle R0 or L0, deg, motor frame.
        theta1: link angle R1 or L1, deg, motor frame.
        side: "L" or "R".

    Returns:
        (x, y) in mm, motor frame of ``side``.

    Raises:
        ValueError: for an unknown side or a2 beyond the linkage's reach.
    """
    st = finger_state(theta0, theta1, side)
    return st.tip_x_mm, st.tip_y_mm


def _tip_polar_offset_rad(a2_rad: np.ndarray, s: float) -> np.ndarray:
    """Angle of the fingertip from the motor axis, measured from the a1 direction."""
    a3 = _a3_rad(a2_rad)
    r = L1_MM * np.cos(a2_rad) + L2_MM * np.cos(a3)
    q = s * (a3 + math.radians(GAMMA_DEG - 180.0))
    return np.arctan2(L3_MM * np.sin(q), r + L3_MM * np.cos(q))


def link_angles(x, y, side: str, branch: Literal["main", "extended"] = "main"):
    """Inverse of :func:`fingertip`: link angles that put the fingertip of ``side`` at (x, y).

    Closed form. The distal link and the fingertip are one rigid body hinged on the end of a proximal link,
    so the fingertip distance rho from the motor axis depends on a2 alone:
    rho^2 = l1^2 + v^2 + 2 l1 v cos(a2 + a3 - delta), with v the constant virtual link from that joint to
    the fingertip and delta its angle to the distal link. rho rises from 162.70 mm at a2 = 0 to its maximum
    ``TIP_REACH_MAX_MM`` (163.66 mm) at a2 = ``A2_TIP_FARTHEST_DEG`` (5.55 deg), then falls monotonically
    to ``TIP_REACH_MIN_MM`` (97.85 mm) at the singular limit. Given rho this yields a2 + a3, then a2 from
    l1 sin a2 = l2 sin a3, and a1 from the target's bearing. The "main" branch is the solution the authors'
    driver's fingertip IK (two-link arm of l1 and the virtual link) returns.

    Near the fold a2 = A2_TIP_FARTHEST_DEG (rho = TIP_REACH_MAX_MM) the Jacobian is singular: the fingertip
    there moves only tangentially to first order, so a target rounded to double precision fixes a2 only
    to about 1e-12 deg / |a2 - A2_TIP_FARTHEST_DEG| (deg); fingertip(link_angles(x, y)) stays exact there.
    Near the inner boundary the forward map itself is singular (a3 -> 90 deg): fingertip(link_angles(x, y))
    matches (x, y) to about 1e-12 mm^2 / (rho - TIP_REACH_MIN_MM), and targets within ~1e-6 mm of it round
    onto the singular pose and are rejected.

    Args:
        x: fingertip x, mm, motor frame of ``side``.
        y: fingertip y, mm, motor frame of ``side``.
        side: "L" or "R".
        branch: "main" (default) picks a2 >= A2_TIP_FARTHEST_DEG, unique and defined over the whole
            reachable annulus TIP_REACH_MIN_MM < rho <= TIP_REACH_MAX_MM. "extended" picks the other
            solution, 0 <= a2 < A2_TIP_FARTHEST_DEG (linkage nearly stretched), which exists only for
            TIP_REACH_STRAIGHT_MM <= rho <= TIP_REACH_MAX_MM.

    Returns:
        (theta0, theta1) in deg, the driver's order: (R0, R1) = (a1 - a2, a1 + a2) for "R",
        (L0, L1) = (a1 + a2, a1 - a2) for "L", with a2 >= 0 and a1 in [-180, 180).

    Raises:
        ValueError: for an unknown side or branch, or a target outside the finger's workspace.
    """
    s = _side_sign(side)
    if branch not in ("main", "extended"):
        raise ValueError(f"branch must be 'main' or 'extended', got {branch!r}")
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    x, y = np.broadcast_arrays(x, y)
    rho = np.hypot(x, y)
    tol = 1e-9  # mm: a target on the outer boundary computed by fingertip() may overshoot by rounding
    rho_max, v, l1 = TIP_REACH_MAX_MM, VIRTUAL_LINK_MM, L1_MM
    with np.errstate(invalid="ignore"):
        # cos(a2 + a3 - delta) = c; 1 - c and 1 + c factored to keep precision near the boundaries
        one_minus_c = np.clip((rho_max - rho) * (rho_max + rho), 0.0, None) / (2 * l1 * v)
        one_plus_c = (rho - (v - l1)) * (rho + (v - l1)) / (2 * l1 * v)
        u = np.arctan2(np.sqrt(np.clip(one_minus_c * one_plus_c, 0.0, None)), 1.0 - one_minus_c)
        ssum = _DELTA_RAD + u if branch == "main" else _DELTA_RAD - u  # a2 + a3, rad
        # a2 = 0 on the 'extended' branch may come back as -1e-16 rad from rounding
        ssum_c = np.clip(ssum, 0.0, None)
        a2r = np.arctan2(np.sin(ssum_c), _K + np.cos(ssum_c))  # from a3 = ssum - a2 and l1 sin a2 = l2 sin a3
        a1r = np.arctan2(y, x) - _tip_polar_offset_rad(a2r, s)
    a1 = (np.degrees(a1r) + 180.0) % 360.0 - 180.0
    theta0, theta1 = link_angles_from_a1_a2(a1, np.degrees(a2r), side)
    # a2(ssum) is flat at the singular limit: a target within ~1e-6 mm of the inner boundary rounds onto it,
    # so the check is on a2 as fingertip() will recompute it from the returned angles
    a2_back = np.radians(np.abs(np.asarray(theta0) - np.asarray(theta1)) / 2)
    reachable = (
        (rho <= rho_max + tol) & (ssum >= -1e-12) & (ssum < _S_MAX_RAD) & (L1_MM * np.sin(a2_back) < L2_MM)
    )
    if not np.all(reachable):
        i = np.flatnonzero(~reachable.ravel())[0]
        xi, yi, ri = float(x.ravel()[i]), float(y.ravel()[i]), float(rho.ravel()[i])
        if branch == "main":
            span = f"{TIP_REACH_MIN_MM:.3f} < rho <= {TIP_REACH_MAX_MM:.3f} mm"
        else:
            span = f"{TIP_REACH_STRAIGHT_MM:.3f} <= rho <= {TIP_REACH_MAX_MM:.3f} mm on the 'extended' branch"
        raise ValueError(
            f"fingertip target ({xi:.6g}, {yi:.6g}) mm of finger {side} is out of the workspace: its distance "
            f"from the motor axis rho = {ri:.6g} mm, reachable {span}"
        )
    return theta0, theta1


def theta_from_turns(pos_estimate_turns, axis: str):
    """Link angle from an ODrive encoder reading, with the rig calibration.

    theta = 360 dir (pos_estimate - offset) + link_offset (README "Rig calibration").

    Args:
        pos_estimate_turns: ODrive ``encoder.pos_estimate``, motor turns.
        axis: "R0", "R1", "L0" or "L1".

    Returns:
        Link angle theta in deg, in the motor frame of the axis's finger.

    Raises:
        ValueError: for an unknown axis.
    """
    offset, direction, link_offset = _calibration(axis)
    return _out(360.0 * direction * (np.asarray(pos_estimate_turns, dtype=float) - offset) + link_offset)


def turns_from_theta(theta_deg, axis: str):
    """ODrive position set point (turns) for a link angle; the inverse of :func:`theta_from_turns`.

    Args:
        theta_deg: link angle, deg, in the motor frame of the axis's finger.
        axis: "R0", "R1", "L0" or "L1".

    Returns:
        Motor position in turns, as ODrive ``controller.input_pos`` / ``encoder.pos_estimate``.

    Raises:
        ValueError: for an unknown axis.
    """
    offset, direction, link_offset = _calibration(axis)
    return _out((np.asarray(theta_deg, dtype=float) - link_offset) / 360.0 * direction + offset)


def gripper_from_motor(x, y, side: str):
    """Point in finger ``side``'s motor frame to the gripper frame (a translation by P_gripper_Motor{side}).

    Args:
        x: x in the motor frame, mm (along the approach axis).
        y: y in the motor frame, mm (across the hand, toward the right finger).
        side: "L" (motor at y = -35 mm) or "R" (motor at y = +35 mm).

    Returns:
        (x, y) in mm, gripper frame (axes parallel to the motor frame's, see the module docstring).
    """
    _side_sign(side)
    return _out(np.asarray(x, dtype=float)), _out(np.asarray(y, dtype=float) + MOTOR_Y_MM[side])


def motor_from_gripper(x, y, side: str):
    """Point in the gripper frame to finger ``side``'s motor frame; the inverse of :func:`gripper_from_motor`.

    Args:
        x: x in the gripper frame, mm.
        y: y in the gripper frame, mm.
        side: "L" or "R".

    Returns:
        (x, y) in mm, motor frame of ``side``.
    """
    _side_sign(side)
    return _out(np.asarray(x, dtype=float)), _out(np.asarray(y, dtype=float) - MOTOR_Y_MM[side])
