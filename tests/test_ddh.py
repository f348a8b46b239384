"""Direct-drive hand (paper A) five-bar kinematics: hand-computed poses, symmetry, inverses, calibration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scooplab.robots import ddh

L1, L2, L3 = 50.0, 35.0, 80.04
GAMMA, BETA = 160.66, 150.0
# Angle grid kept 0.05 deg clear of the fold (a2 = 5.548 deg, where the IK's two branches meet and the
# Jacobian is singular) and of the singular limit (a2 = 44.427 deg, excluded).
A1_GRID = np.linspace(-175.0, 175.0, 36)
A2_MAIN = np.linspace(ddh.A2_TIP_FARTHEST_DEG + 0.05, ddh.A2_SINGULAR_DEG - 0.01, 40)
A2_EXTENDED = np.linspace(0.0, ddh.A2_TIP_FARTHEST_DEG - 0.05, 12)


def hand_tip(a1: float, a2: float, side: str) -> tuple[float, float, float, float]:
    """Fingertip step by step with math only: (x, y, phi, a3) in the motor frame."""
    r = L1 * math.cos(math.radians(a2)) + math.sqrt(L2**2 - (L1 * math.sin(math.radians(a2))) ** 2)
    a3 = math.degrees(math.acos((L2**2 + r**2 - L1**2) / (2 * L2 * r)))  # l1^2 = l2^2 + r^2 - 2 l2 r cos a3
    s = 1.0 if side == "L" else -1.0
    q = a1 + s * (a3 + GAMMA - 180.0)
    phi = a1 + s * (a3 + BETA - 180.0)
    dx, dy = r * math.cos(math.radians(a1)), r * math.sin(math.radians(a1))
    return dx + L3 * math.cos(math.radians(q)), dy + L3 * math.sin(math.radians(q)), phi, a3


def test_constants():
    assert (ddh.L1_MM, ddh.L2_MM, ddh.L3_MM) == (50, 35, 80.04)
    assert (ddh.GAMMA_DEG, ddh.BETA_DEG) == (160.66, 150)
    assert ddh.MOTOR_Y_MM == {"L": -35, "R": 35}
    assert ddh.DIGIT_MASS_KG == 0.025 and ddh.ENCODER_CPR == 2**14
    assert set(ddh.MOTOR_OFFSET_TURNS) == set(ddh.MOTOR_DIR) == set(ddh.LINK_OFFSET_DEG) == set(ddh.AXES)
    assert ddh.MOTOR_DIR == {"R0": -1, "R1": 1, "L0": -1, "L1": 1}
    assert ddh.LINK_OFFSET_DEG == {"R0": -45, "R1": 45, "L0": 45, "L1": -45}
    assert abs(ddh.A2_SINGULAR_DEG - 44.427) < 1e-3
    assert ddh.TIP_REACH_MIN_MM < ddh.TIP_REACH_STRAIGHT_MM < ddh.TIP_REACH_MAX_MM


def test_a1_a2_and_order():
    assert ddh.a1_a2(40.0, -20.0) == (10.0, 30.0)
    assert ddh.a1_a2(-20.0, 40.0) == (10.0, 30.0)  # a2 is half the absolute opening
    assert ddh.link_angles_from_a1_a2(10.0, 30.0, "R") == (-20.0, 40.0)  # R0 = a1 - a2, R1 = a1 + a2
    assert ddh.link_angles_from_a1_a2(10.0, 30.0, "L") == (40.0, -20.0)  # L0 = a1 + a2, L1 = a1 - a2


@pytest.mark.parametrize("a1", [-90.0, 0.0, 17.5, 135.0])
def test_closed_linkage_is_fully_stretched(a1):
    x, y = ddh.distal_joint(a1, a1)  # theta0 = theta1 -> a2 = 0 -> r = l1 + l2 along a1
    assert x == pytest.approx(85.0 * math.cos(math.radians(a1)), abs=1e-12)
    assert y == pytest.approx(85.0 * math.sin(math.radians(a1)), abs=1e-12)
    st = ddh.finger_state(a1, a1, "L")
    assert st.a2_deg == 0.0 and st.a3_deg == pytest.approx(0.0, abs=1e-12)


def test_symmetric_opening_30deg_by_hand():
    # a2 = 30 deg, a1 = 0: the proximal links' ends at (l1 cos 30, +-l1 sin 30) = (43.30, +-25);
    # the distal joint on the x-axis at l2 from both: r = 43.30 + sqrt(35^2 - 25^2) = 43.30 + 24.49.
    r = 25.0 * math.sqrt(3.0) + math.sqrt(600.0)
    a3 = math.degrees(math.acos((L2**2 + r**2 - L1**2) / (2 * L2 * r)))  # law of cosines
    assert r == pytest.approx(67.796, abs=1e-3) and a3 == pytest.approx(45.585, abs=1e-3)
    assert math.sin(math.radians(a3)) == pytest.approx(L1 * 0.5 / L2, abs=1e-12)  # law of sines, same triangle
    for side, (t0, t1) in {"R": (-30.0, 30.0), "L": (30.0, -30.0)}.items():
        x, y = ddh.distal_joint(t0, t1)
        assert x == pytest.approx(r, abs=1e-12) and y == pytest.approx(0.0, abs=1e-12)
        st = ddh.finger_state(t0, t1, side)
        assert (st.a1_deg, st.a2_deg) == (0.0, 30.0)
        assert st.a3_deg == pytest.approx(a3, abs=1e-10)


@pytest.mark.parametrize(("side", "t0", "t1"), [("L", 40.0, -20.0), ("R", -20.0, 40.0), ("L", -60.0, -95.0)])
def test_fingertip_known_pose_step_by_step(side, t0, t1):
    a1, a2 = (t0 + t1) / 2, abs(t0 - t1) / 2
    x, y, phi, a3 = hand_tip(a1, a2, side)
    tx, ty = ddh.fingertip(t0, t1, side)
    assert (tx, ty) == pytest.approx((x, y), abs=1e-9)
    st = ddh.finger_state(t0, t1, side)
    assert st.tip == (tx, ty)
    assert st.phi_deg == pytest.approx(phi, abs=1e-9) and st.a3_deg == pytest.approx(a3, abs=1e-9)
    assert st.distal == pytest.approx(ddh.distal_joint(t0, t1), abs=1e-12)


def test_fingertip_worked_numbers():
    # L0 = 40, L1 = -20: a1 = 10, a2 = 30; r = 25 sqrt 3 + sqrt 600 = 67.7962, a3 = asin(25 / 35) = 45.5847,
    # q = 10 + (45.5847 + 160.66 - 180) = 36.2447 deg;
    # tip = 67.7962 (cos 10, sin 10) + 80.04 (cos 36.2447, sin 36.2447) = (66.7662 + 64.5522, 11.7727 + 47.3224).
    x, y = ddh.fingertip(40.0, -20.0, "L")
    assert x == pytest.approx(66.7662 + 64.5522, abs=2e-4)
    assert y == pytest.approx(11.7727 + 47.3224, abs=2e-4)
    assert ddh.finger_state(40.0, -20.0, "L").phi_deg == pytest.approx(10 + 45.5847 + 150 - 180, abs=1e-4)


@pytest.mark.parametrize("a2", [44.43, 45.0, 60.0, 89.9, 90.0, 150.0, 179.0])
def test_beyond_reach_raises(a2):
    with pytest.raises(ValueError, match="beyond the linkage's reach"):
        ddh.distal_joint(a2, -a2)
    with pytest.raises(ValueError, match=r"a2 = .* deg beyond"):
        ddh.fingertip(*ddh.link_angles_from_a1_a2(0.0, a2, "R"), "R")
    with pytest.raises(ValueError):
        ddh.distal_joint(np.array([0.0, a2]), np.array([0.0, -a2]))  # any bad element in an array


def test_mirror_symmetry_left_right():
    a1, a2 = np.meshgrid(A1_GRID, np.concatenate([A2_EXTENDED, A2_MAIN]))
    t0, t1 = ddh.link_angles_from_a1_a2(a1, a2, "L")
    left = ddh.finger_state(t0, t1, "L")
    right = ddh.finger_state(-t0, -t1, "R")  # L pose mirrored about the motor x-axis
    np.testing.assert_allclose(right.tip_x_mm, left.tip_x_mm, atol=1e-12)
    np.testing.assert_allclose(right.tip_y_mm, -left.tip_y_mm, atol=1e-12)
    np.testing.assert_allclose(right.distal_y_mm, -left.distal_y_mm, atol=1e-12)
    np.testing.assert_allclose(right.phi_deg, -left.phi_deg, atol=1e-12)
    np.testing.assert_allclose(right.a3_deg, left.a3_deg, atol=0)
    r0, r1 = ddh.link_angles(left.tip_x_mm, -left.tip_y_mm, "R")
    l0, l1 = ddh.link_angles(left.tip_x_mm, left.tip_y_mm, "L")
    np.testing.assert_allclose(ddh.a1_a2(r0, r1)[1], ddh.a1_a2(l0, l1)[1], atol=1e-9)
    np.testing.assert_allclose(r0, -l0, atol=1e-9)
    np.testing.assert_allclose(r1, -l1, atol=1e-9)


def test_left_finger_reaches_toward_centre_line():
    # a1 = 0, a2 = 30: the left tip leans to +y (toward the right motor), the right one to -y.
    xl, yl = ddh.fingertip(30.0, -30.0, "L")
    xr, yr = ddh.fingertip(-30.0, 30.0, "R")
    assert yl > 30 and yr < -30 and xl == pytest.approx(xr, abs=1e-12)
    assert ddh.gripper_from_motor(xl, yl, "L")[1] == pytest.approx(-ddh.gripper_from_motor(xr, yr, "R")[1])


@pytest.mark.parametrize("side", ["L", "R"])
def test_angle_round_trip_main_branch(side):
    a1, a2 = np.meshgrid(A1_GRID, A2_MAIN)
    t0, t1 = ddh.link_angles_from_a1_a2(a1, a2, side)
    u0, u1 = ddh.link_angles(*ddh.fingertip(t0, t1, side), side)
    np.testing.assert_allclose(u0, t0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(u1, t1, rtol=0, atol=1e-9)


@pytest.mark.parametrize("side", ["L", "R"])
def test_angle_round_trip_extended_branch(side):
    a1, a2 = np.meshgrid(A1_GRID, A2_EXTENDED)
    t0, t1 = ddh.link_angles_from_a1_a2(a1, a2, side)
    x, y = ddh.fingertip(t0, t1, side)
    u0, u1 = ddh.link_angles(x, y, side, branch="extended")
    np.testing.assert_allclose(u0, t0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(u1, t1, rtol=0, atol=1e-9)
    m0, m1 = ddh.link_angles(x, y, side)  # same targets, other solution: same tip, a2 past the fold
    assert np.all(ddh.a1_a2(m0, m1)[1] > ddh.A2_TIP_FARTHEST_DEG)
    np.testing.assert_allclose(np.hypot(*np.subtract(ddh.fingertip(m0, m1, side), (x, y))), 0, atol=1e-9)


@pytest.mark.parametrize("side", ["L", "R"])
def test_tip_round_trip_whole_workspace(side):
    xs = np.linspace(-170.0, 170.0, 121)
    x, y = np.meshgrid(xs, xs)
    rho = np.hypot(x, y)
    inside = (rho > ddh.TIP_REACH_MIN_MM) & (rho <= ddh.TIP_REACH_MAX_MM)
    assert inside.sum() > 3000
    t0, t1 = ddh.link_angles(x[inside], y[inside], side)
    tx, ty = ddh.fingertip(t0, t1, side)
    assert np.max(np.hypot(tx - x[inside], ty - y[inside])) < 1e-9
    # the boundaries: the farthest tip, the stretched linkage, and 0.01 mm inside the singular limit (closer
    # still, the forward map's singularity costs digits: about 1e-12 mm^2 / (rho - TIP_REACH_MIN_MM))
    for r in (ddh.TIP_REACH_MAX_MM, ddh.TIP_REACH_STRAIGHT_MM, ddh.TIP_REACH_MIN_MM + 0.01):
        for ang in np.radians([-150.0, -30.0, 0.0, 60.0, 179.0]):
            target = (r * math.cos(ang), r * math.sin(ang))
            assert ddh.fingertip(*ddh.link_angles(*target, side), side) == pytest.approx(target, abs=1e-9)


def test_link_angles_order_and_ranges():
    for side in ("L", "R"):
        t0, t1 = ddh.link_angles(140.0, 60.0 if side == "L" else -60.0, side)
        a1, a2 = ddh.a1_a2(t0, t1)
        assert a2 > ddh.A2_TIP_FARTHEST_DEG
        assert (t0 - t1 > 0) == (side == "L")  # L0 = a1 + a2 > L1; R0 = a1 - a2 < R1
        assert -180.0 <= a1 < 180.0


def _virtual_arm_ik(x: float, y: float, side: str) -> tuple[float, float]:
    """Independent IK (the authors' driver's construction): an arm of l1 and the rigid virtual link from the
    proximal/distal joint to the tip, elbow on the far side for each finger, then the distal joint."""
    v = math.sqrt(L2**2 + L3**2 - 2 * L2 * L3 * math.cos(math.radians(GAMMA)))
    g = math.degrees(math.asin(math.sin(math.radians(GAMMA)) * L3 / v))  # angle between l2 and the virtual link
    rho, bearing = math.hypot(x, y), math.degrees(math.atan2(y, x))
    at_origin = math.degrees(math.acos((L1**2 + rho**2 - v**2) / (2 * L1 * rho)))
    at_elbow = math.degrees(math.acos((L1**2 + v**2 - rho**2) / (2 * L1 * v)))
    s = 1.0 if side == "L" else -1.0
    q1 = bearing - s * at_origin
    q2 = q1 + s * (180.0 - (at_elbow - g))
    dx = L1 * math.cos(math.radians(q1)) + L2 * math.cos(math.radians(q2))
    dy = L1 * math.sin(math.radians(q1)) + L2 * math.sin(math.radians(q2))
    r = math.hypot(dx, dy)
    return math.degrees(math.atan2(dy, dx)), math.degrees(math.acos((L1**2 + r**2 - L2**2) / (2 * L1 * r)))


@pytest.mark.parametrize("target", [(157.0, 41.0), (155.0, 45.0), (120.0, -30.0), (140.0, 60.0), (100.0, 10.0)])
def test_main_branch_matches_virtual_arm_ik(target):
    for side, (x, y) in (("L", target), ("R", (target[0], -target[1]))):
        a1, a2 = ddh.a1_a2(*ddh.link_angles(x, y, side))
        e1, e2 = _virtual_arm_ik(x, y, side)
        assert (a1, a2) == pytest.approx((e1, e2), abs=1e-8)


@pytest.mark.parametrize(
    "target",
    [(0.0, 0.0), (50.0, 0.0), (0.0, -90.0), (170.0, 0.0), (ddh.TIP_REACH_MAX_MM + 1e-6, 0.0),
     (0.0, ddh.TIP_REACH_MIN_MM)],
)
def test_unreachable_targets_raise(target):
    for side in ("L", "R"):
        with pytest.raises(ValueError, match="out of the workspace"):
            ddh.link_angles(*target, side)
    with pytest.raises(ValueError, match="out of the workspace"):
        ddh.link_angles(np.array([140.0, target[0]]), np.array([0.0, target[1]]), "L")


def test_extended_branch_only_near_full_stretch():
    with pytest.raises(ValueError, match="extended"):
        ddh.link_angles(150.0, 0.0, "L", branch="extended")
    t = ddh.link_angles(ddh.TIP_REACH_STRAIGHT_MM, 0.0, "R", branch="extended")
    assert ddh.a1_a2(*t)[1] == pytest.approx(0.0, abs=1e-6)


def test_bad_arguments():
    with pytest.raises(ValueError, match="side"):
        ddh.fingertip(0.0, 10.0, "left")
    with pytest.raises(ValueError, match="side"):
        ddh.link_angles(140.0, 0.0, "X")
    with pytest.raises(ValueError, match="branch"):
        ddh.link_angles(140.0, 0.0, "L", branch="other")
    with pytest.raises(ValueError, match="axis"):
        ddh.theta_from_turns(0.0, "R2")
    with pytest.raises(ValueError, match="side"):
        ddh.gripper_from_motor(0.0, 0.0, "C")


@pytest.mark.parametrize("axis", ddh.AXES)
def test_calibration(axis):
    offset, direction = ddh.MOTOR_OFFSET_TURNS[axis], ddh.MOTOR_DIR[axis]
    link = ddh.LINK_OFFSET_DEG[axis]
    assert ddh.theta_from_turns(offset, axis) == pytest.approx(link, abs=1e-12)
    assert ddh.turns_from_theta(link, axis) == pytest.approx(offset, abs=1e-15)
    assert ddh.theta_from_turns(offset + 0.25, axis) == pytest.approx(link + 90.0 * direction, abs=1e-9)
    turns = np.linspace(-1.5, 1.5, 31)
    np.testing.assert_allclose(ddh.turns_from_theta(ddh.theta_from_turns(turns, axis), axis), turns, atol=1e-14)
    thetas = np.linspace(-200.0, 200.0, 41)
    np.testing.assert_allclose(ddh.theta_from_turns(ddh.turns_from_theta(thetas, axis), axis), thetas, atol=1e-11)
    # one encoder count is 360 / 16384 deg of link angle
    step = ddh.theta_from_turns(offset + 1.0 / ddh.ENCODER_CPR, axis) - link
    assert abs(step) == pytest.approx(360.0 / 16384, rel=1e-9)


def test_values_from_calibrated_encoders_to_tip():
    # encoders at the motors' zero positions give the link offsets: R = (-45, 45), L = (45, -45), i.e.
    # a1 = 0, a2 = 45 > 44.43: beyond reach (the zero is a calibration pose, off the linkage).
    r0, r1 = (ddh.theta_from_turns(ddh.MOTOR_OFFSET_TURNS[a], a) for a in ddh.SIDE_AXES["R"])
    assert ddh.a1_a2(r0, r1) == pytest.approx((0.0, 45.0))
    # a reachable pose through the calibration and back
    t0, t1 = ddh.link_angles(157.0, 41.0, "L")
    p0, p1 = ddh.turns_from_theta(t0, "L0"), ddh.turns_from_theta(t1, "L1")
    tip = ddh.fingertip(ddh.theta_from_turns(p0, "L0"), ddh.theta_from_turns(p1, "L1"), "L")
    assert tip == pytest.approx((157.0, 41.0), abs=1e-9)


def test_gripper_motor_frames():
    assert ddh.gripper_from_motor(0.0, 0.0, "L") == (0.0, -35.0)
    assert ddh.gripper_from_motor(0.0, 0.0, "R") == (0.0, 35.0)
    assert ddh.motor_from_gripper(150.0, 0.0, "L") == (150.0, 35.0)
    assert ddh.motor_from_gripper(150.0, 0.0, "R") == (150.0, -35.0)
    xs, ys = np.linspace(-50, 170, 12), np.linspace(-80, 80, 12)
    for side in ("L", "R"):
        gx, gy = ddh.gripper_from_motor(xs, ys, side)
        np.testing.assert_allclose(gy - ys, ddh.MOTOR_Y_MM[side], atol=1e-12)
        np.testing.assert_allclose(ddh.motor_from_gripper(gx, gy, side), (xs, ys), atol=1e-12)


def test_scalars_give_floats_and_arrays_broadcast():
    tip = ddh.fingertip(40.0, -20.0, "L")
    assert all(type(v) is float for v in tip)
    assert all(type(v) is float for v in ddh.link_angles(*tip, "L"))
    assert type(ddh.theta_from_turns(0.1, "R0")) is float
    arr = ddh.fingertip(np.array([40.0, 10.0]), -20.0, "L")
    assert arr[0].shape == (2,)
    assert arr[0][0] == tip[0] and arr[1][0] == tip[1]
