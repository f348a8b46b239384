"""The digits' geometry behind paper A's slam sequence: the prescoop set points from the object and the tilt, the
fingertip set points in motor turns (the authors' ddh_driver inverse kinematics), and the watched angles (a2, the
thumb's attack angle). Millimetres and degrees in the gripper frame, as the authors' scripts have them."""

from __future__ import annotations

import math
from dataclasses import dataclass

from scooplab.robots import ddh

FINGER_SIDE = "L"   # top-down scooping: the left finger is the finger (scooping_primitives.initialize_pose)
THUMB_SIDE = "R"    # ... and the right one the thumb, watched for the collision (simple_scoop: right_a2)

# The driver's range for the distal-joint distance r (JS-RML/high_speed_scooping@6e630cc:config/ddh_scooping.yaml,
# the config the scooping notebooks load; the same values in HKUST-RML/ddh_driver@def56ef:config/default.yaml):
# r_max = l1 + l2 - r_max_offset, r_min = sqrt(l1^2 - l2^2) + r_min_offset. Its ik_finger_pos clamps r into
# [r_min, r_max] instead of failing (script/ddh.py line 476; ddh_driver/gripper.py line 256), so a target beyond
# either bound silently reaches another point: such targets are rejected here. With r_min_offset 0, r_min is the
# distal-joint distance of the singular pose itself (l1 cos a2 = sqrt(l1^2 - l2^2) at l1 sin a2 = l2): the clamp
# puts the digit at a2 = ddh.A2_SINGULAR_DEG, where its a2 can rise no further.
DRIVER_R_MAX_OFFSET_MM = 1.0
DRIVER_R_MAX_MM = ddh.L1_MM + ddh.L2_MM - DRIVER_R_MAX_OFFSET_MM
DRIVER_R_MIN_OFFSET_MM = 0.0
DRIVER_R_MIN_MM = math.sqrt(ddh.L1_MM**2 - ddh.L2_MM**2) + DRIVER_R_MIN_OFFSET_MM  # 35.71 mm


@dataclass(frozen=True)
class PrescoopPoints:
    """Prescoop fingertip set points (mm). Gripper frame and motor frames as in ``scooplab.robots.ddh``.

    Attributes:
        finger_gripper: (x, y) of the finger's tip F, gripper frame.
        thumb_gripper: (x, y) of the thumb's tip T, gripper frame.
        finger_motor: F in the left motor frame (the set point given to ``set_left_tip``).
        thumb_motor: T in the right motor frame (the set point given to ``set_right_tip``).
        finger_offset_mm: signed offset of F from the object's centre along the thumb's penetration axis
            (which points from the scooping edge across the object), ``F_dist - object_length / 2``, mm; the
            script sets the TCP to F and places it there (``initialize_pose``), so a scene does the same.
    """

    finger_gripper: tuple[float, float]
    thumb_gripper: tuple[float, float]
    finger_motor: tuple[float, float]
    thumb_motor: tuple[float, float]
    finger_offset_mm: float


def prescoop_points(object_length_mm: float, gripper_tilt_deg: float, contact_distance_mm: float,
                    finger_prescoop_position: float, thumb_prescoop_position: float,
                    gripper_center: float, thumb_offset_mm: float = 0.0) -> PrescoopPoints:
    """Prescoop fingertip set points from the object geometry and the gripper tilt.

    Follows ``scooping_primitives.HighSpeedScooping.initialize_pose`` (top-down case). With
    ``F_dist = finger_prescoop_position L``, ``T_dist = thumb_prescoop_position L``,
    ``center_dist = gripper_center L`` (L the object length; all measured from the scooping edge, paper A
    Fig. 2 and the repository's ``media/HSS_gripper_parameters.png``), d the contact distance and theta the
    tilt, the script places, in the gripper frame,

        F = (d + (F_dist - center_dist) cos theta,  -(F_dist - center_dist) sin theta)
        T = (d - (center_dist + T_dist) cos theta,   (center_dist + T_dist) sin theta)

    i.e. both points on the support-surface line (at d from the gripper origin along the approach axis where
    it crosses the centre line, tilted by theta), F at the finger's prescoop position and T at
    ``T_dist`` beyond the scooping edge. Each then goes to its motor frame by subtracting
    ``P_gripper_Motor{L,R}`` (= ``ddh.motor_from_gripper``). The object thickness plays no part: the script
    reads ``object_thickness`` but never uses it.

    ``thumb_offset_mm`` (default 0: ``initialize_pose``) moves T by that much along the surface's normal, away from
    the gripper, past the surface line: ``T + thumb_offset (sin theta, cos theta)``. This is
    ``HighSpeedScooping.wall_init``'s ``thumb_offset`` ("thumb offset: increase contact range",
    JS-RML/high_speed_scooping@6e630cc:script/scooping_primitives.py line 252, there with the roles mirrored: finger
    R, thumb L, so (sin theta, -cos theta)); the book on a wall ran with 20 mm (``scoop.wall_init(-0.2, 20)``,
    script/hss_test.ipynb, "picking book from wall"). The thumb then touches first and is pushed back by the
    surface before the finger reaches it.

    Returns:
        PrescoopPoints (mm).
    """
    length = object_length_mm
    fg, tb, center = finger_prescoop_position * length, thumb_prescoop_position * length, gripper_center * length
    s, c = math.sin(math.radians(gripper_tilt_deg)), math.cos(math.radians(gripper_tilt_deg))
    f_g = (contact_distance_mm + (fg - center) * c, -(fg - center) * s)
    t_g = (contact_distance_mm - (center + tb) * c + thumb_offset_mm * s, (center + tb) * s + thumb_offset_mm * c)
    f_m = ddh.motor_from_gripper(*f_g, FINGER_SIDE)
    t_m = ddh.motor_from_gripper(*t_g, THUMB_SIDE)
    return PrescoopPoints(f_g, t_g, (f_m[0], f_m[1]), (t_m[0], t_m[1]), fg - length / 2)


def tip_setpoint_turns(x_mm: float, y_mm: float, side: str) -> dict[str, float]:
    """ODrive ``input_pos`` (turns) of both axes of finger ``side`` that put its fingertip at (x, y).

    ``ddh.link_angles`` (main branch, the one the driver's ``Gripper.ik_finger_tip`` returns) then
    ``ddh.turns_from_theta`` (the rig calibration, as ``Actuator.theta``'s setter).

    Args:
        x_mm, y_mm: fingertip target in the motor frame of ``side``, mm.
        side: "L" or "R".

    Returns:
        {axis: turns} for the side's two axes, e.g. {"L0": ..., "L1": ...}.

    Raises:
        ValueError: the target is outside the finger's workspace, or needs the distal joint farther than the
            driver's r_max (84 mm) or nearer than its r_min (35.71 mm): ``ik_finger_pos`` would clamp it and so
            reach another point, for a target inside the inner reach the singular pose (``DRIVER_R_MIN_MM``).
    """
    rho = math.hypot(x_mm, y_mm)
    if rho <= ddh.TIP_REACH_MIN_MM:
        # the driver's tip IK is a two-link arm of l1 and the virtual link: defined down to v - l1, clamped below
        # the five-bar's own reach, refused (FloatingPointError, caught: "Target position out of finger
        # workspace!", no command sent) under v - l1
        driver = (f"the driver's ik_finger_pos would clamp its distal joint to r_min = {DRIVER_R_MIN_MM:.4g} mm, "
                  f"the singular pose a2 = {ddh.A2_SINGULAR_DEG:.4f} deg, where a2 can rise no further and the "
                  "collision check cannot fire" if rho > ddh.VIRTUAL_LINK_MM - ddh.L1_MM else
                  "the driver would refuse it and leave the digit where it was")
        raise ValueError(
            f"fingertip target ({x_mm:.6g}, {y_mm:.6g}) mm of finger {side} is out of the workspace: "
            f"{rho:.4g} mm from its motor axis, inside the linkage's reach {ddh.TIP_REACH_MIN_MM:.4g} mm; {driver}"
        )
    theta0, theta1 = ddh.link_angles(x_mm, y_mm, side)
    r = math.hypot(*ddh.distal_joint(theta0, theta1))
    if r > DRIVER_R_MAX_MM + 1e-9:
        raise ValueError(
            f"fingertip target ({x_mm:.6g}, {y_mm:.6g}) mm of finger {side} needs the distal joint at {r:.4g} mm "
            f"from the motor axis, beyond the driver's r_max = {DRIVER_R_MAX_MM:g} mm (linkage nearly stretched)"
        )
    a0, a1 = ddh.SIDE_AXES[side]
    return {a0: ddh.turns_from_theta(theta0, a0), a1: ddh.turns_from_theta(theta1, a1)}


def finger_a2_deg(obs: dict[str, float], side: str) -> float:
    """Half-opening a2 = |theta0 - theta1| / 2 (deg) of finger ``side`` from the encoder readings.

    As the driver's ``Gripper.right_a2`` / ``left_a2`` (``link_to_a2`` of the calibrated link angles).
    """
    a0, a1 = ddh.SIDE_AXES[side]
    theta0 = ddh.theta_from_turns(obs[f"{a0}.pos"], a0)
    theta1 = ddh.theta_from_turns(obs[f"{a1}.pos"], a1)
    return abs(theta0 - theta1) / 2.0


def attack_angle_deg(obs: dict[str, float], side: str, tilt_deg: float) -> float:
    """Angle psi (deg, 0..90) between finger ``side``'s surface and the support surface, from the encoders.

    The surface line runs at -tilt in the gripper (= motor) frame (``prescoop_points``); the finger surface at
    ``ddh.finger_state``'s phi. Paper A's "thumb attack angle" is this for the thumb.
    """
    a0, a1 = ddh.SIDE_AXES[side]
    state = ddh.finger_state(ddh.theta_from_turns(obs[f"{a0}.pos"], a0), ddh.theta_from_turns(obs[f"{a1}.pos"], a1),
                             side)
    d = (float(state.phi_deg) + tilt_deg) % 180.0
    return min(d, 180.0 - d)


SINGULAR_RISE_FRACTION = 0.5  # near the singular limit the collision is a2 rising half the room left (ours)


def collision_rise_deg(a2_init_deg: float, threshold_deg: float,
                       singular_fraction: float = SINGULAR_RISE_FRACTION) -> float:
    """The rise of the watched a2 (deg) that counts as the collision, for a digit resting at ``a2_init_deg``.

    The authors' rule, ``a2_cur - a2_init > threshold`` (``simple_scoop``, 0.3 deg), wherever the digit can rise
    that far: ``threshold_deg`` itself while ``a2_init + threshold < ddh.A2_SINGULAR_DEG``. A five-bar cannot
    open past its singular limit (l1 sin a2 = l2): pushed on there it folds through into its other assembly mode
    and a2 falls again, so from a pose nearer the limit than the threshold no rise of that size exists and the
    check could never fire. There the rise waited for is ``singular_fraction`` of what is left,
    ``singular_fraction (A2_SINGULAR_DEG - a2_init)``: a push-back of the tip that the pose allows (a2's rise
    toward the limit is the tip's distance from the motor axis falling, monotonically on the driver's branch).
    0 when the digit rests at or beyond the limit.

    Args:
        a2_init_deg: the watched a2 at slam start, deg.
        threshold_deg: the authors' rise, deg (``collision_threshold_deg``, 0.3).
        singular_fraction: share of the room left below the limit, dimensionless, 0..1.

    Returns:
        The rise, deg (>= 0).
    """
    room = ddh.A2_SINGULAR_DEG - a2_init_deg
    if threshold_deg < room:
        return threshold_deg
    return max(0.0, singular_fraction * room)
