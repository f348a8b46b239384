"""Paper A's book row (issue 23, section 4): the authors' thumb pose, the driver's limits, the collision check
near the five-bar's singular limit.

Sources (read, not copied): JS-RML/high_speed_scooping@6e630cc (config/hss_wall_book.yaml, config/ddh_scooping.yaml,
script/ddh.py, script/scooping_primitives.py wall_init, script/hss_test.ipynb "picking book from wall":
``scoop.wall_init(-0.2, 20)``) and HKUST-RML/ddh_driver@def56ef (config/default.yaml, ddh_driver/gripper.py).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from scooplab.cli import main
from scooplab.experiments.scooping import scoop_geometry as G
from scooplab.experiments.scooping.scooping import AXES, PARAMS, Scooping, ScoopPhase
from scooplab.params import defaults
from scooplab.robots import ddh

PROTOCOLS = Path(__file__).resolve().parents[1] / "scooplab" / "protocols" / "scooping"
DT = 0.002
# hss_wall_book (shared/reference/scooping_configs.csv): L, tilt, d, F, T, centre
BOOK = dict(object_length_mm=148.0, gripper_tilt_deg=50.0, contact_distance_mm=145.0,
            finger_prescoop_position=0.65, thumb_prescoop_position=0.05, gripper_center=0.5)
BOOK_GAINS = dict(object_thickness_mm=8.0, digits_speed=500.0, finger_prescoop_stiffness=100.0,
                  thumb_prescoop_stiffness=150.0, finger_scoop_stiffness=150.0, thumb_scoop_stiffness=150.0,
                  finger_grasp_stiffness=300.0, thumb_grasp_stiffness=300.0, digit_grasp_x_mm=145.0,
                  digit_grasp_y_mm=60.0, smack_vel_m_s=0.3, slow_dist_m=0.01, lift_vel_m_s=0.4)


def book_params(**over) -> dict:
    return {**defaults(PARAMS), **BOOK, **BOOK_GAINS, "thumb_offset_mm": 20.0, **over}


# --- the driver's geometry and limits -----------------------------------------------------------------------------

def test_the_simulated_five_bar_has_the_drivers_geometry():
    """ddh_scooping.yaml's geometry block, and the driver's virtual link l3' and its angle gamma' to l2."""
    assert (ddh.L1_MM, ddh.L2_MM, ddh.L3_MM, ddh.GAMMA_DEG, ddh.BETA_DEG) == (50, 35, 80.04, 160.66, 150)
    l3v = math.sqrt(35**2 + 80.04**2 - 2 * 35 * 80.04 * math.cos(math.radians(160.66)))
    gamma_v = math.degrees(math.asin(math.sin(math.radians(160.66)) / l3v * 80.04))
    assert l3v == pytest.approx(ddh.VIRTUAL_LINK_MM, abs=1e-12)
    assert math.degrees(ddh._DELTA_RAD) == pytest.approx(gamma_v, abs=1e-9)
    assert G.DRIVER_R_MAX_MM == 84.0


def test_the_drivers_r_min_is_the_singular_pose():
    """r_min = sqrt(l1^2 - l2^2) + 0: ik_finger_pos's a2 = arccos((l2^2 - l1^2 - r^2) / (-2 l1 r)) there is the
    singular a2, so the clamp does not hold the thumb short of the singularity: it puts it on it."""
    r = G.DRIVER_R_MIN_MM
    assert r == pytest.approx(ddh.L1_MM * math.cos(math.radians(ddh.A2_SINGULAR_DEG)), abs=1e-12)
    a2 = math.degrees(math.acos((ddh.L2_MM**2 - ddh.L1_MM**2 - r**2) / (-2 * ddh.L1_MM * r)))
    assert a2 == pytest.approx(ddh.A2_SINGULAR_DEG, abs=1e-6)


def test_the_books_thumb_without_the_wall_offset_is_inside_the_reach():
    pts = G.prescoop_points(**BOOK)
    rho = math.hypot(*pts.thumb_motor)
    assert rho == pytest.approx(96.63, abs=0.01) and rho < ddh.TIP_REACH_MIN_MM
    with pytest.raises(ValueError, match=r"inside the linkage's reach 97.85 mm; the driver's ik_finger_pos would "
                                         r"clamp its distal joint to r_min = 35.71 mm, the singular pose"):
        G.tip_setpoint_turns(*pts.thumb_motor, G.THUMB_SIDE)


def test_wall_init_thumb_offset_matches_the_authors_formula():
    """wall_init mirrors the roles (finger R, thumb L): T_g = (d - (c + b) cos t, -(c + b) sin t)
    + off (sin t, -cos t), then minus P_gripper_MotorL = (0, -35). Ours, thumb R, is its mirror image."""
    t = math.radians(50.0)
    cb = (0.5 + 0.05) * 148.0
    authors_l = (145.0 - cb * math.cos(t) + 20.0 * math.sin(t), -cb * math.sin(t) - 20.0 * math.cos(t) + 35.0)
    pts = G.prescoop_points(**BOOK, thumb_offset_mm=20.0)
    assert pts.thumb_motor == pytest.approx((authors_l[0], -authors_l[1]), abs=1e-12)
    assert pts.thumb_motor == pytest.approx((108.00, 40.21), abs=0.01)
    assert pts.finger_motor == G.prescoop_points(**BOOK).finger_motor  # the finger does not move
    theta0, theta1 = ddh.link_angles(*pts.thumb_motor, G.THUMB_SIDE)
    assert abs(theta0 - theta1) / 2 == pytest.approx(41.87, abs=0.01)  # 2.56 deg clear of the limit


def test_zero_offset_is_initialize_pose_bit_for_bit():
    base = G.prescoop_points(54, 55, 150, 0.9, 0.03, 1.5)
    assert G.prescoop_points(54, 55, 150, 0.9, 0.03, 1.5, 0.0) == base


# --- the collision rule near the singular limit ---------------------------------------------------------------------

def test_collision_rise_is_the_authors_threshold_where_it_fits():
    assert G.collision_rise_deg(41.80, 0.3) == 0.3
    assert G.collision_rise_deg(43.84, 0.3) == 0.3  # the cracker's thumb at slam start (0.59 deg of room)
    assert G.collision_rise_deg(44.25, 0.3) == pytest.approx((ddh.A2_SINGULAR_DEG - 44.25) / 2, abs=1e-12)
    assert G.collision_rise_deg(ddh.A2_SINGULAR_DEG + 0.01, 0.3) == 0.0


def _drive(ctrl: Scooping, n: int, a2_rest: float, collide_at: int | None, rise: float) -> list:
    """Step `ctrl` n ticks: the thumb's readings opened by a2_rest (deg, a1 kept) from tick 0, by a2_rest + rise
    from collide_at; the arm follows its speedl commands kinematically."""
    pos = dict(ctrl.setpoints()["prescoop"])
    z, vz, trace = 0.4, 0.0, []
    for k in range(n):
        extra = a2_rest + (rise if collide_at is not None and k >= collide_at else 0.0)
        th0 = ddh.theta_from_turns(pos["R0"], "R0") - extra  # R0 = a1 - a2, R1 = a1 + a2
        th1 = ddh.theta_from_turns(pos["R1"], "R1") + extra
        obs = {"t": k * DT, "tcp.x": 0.0, "tcp.y": 0.0, "tcp.z": z, "tcp.vx": 0.0, "tcp.vz": vz,
               **{f"{a}.pos": pos[a] for a in AXES}, **{f"{a}.vel": 0.0 for a in AXES},
               "R0.pos": ddh.turns_from_theta(th0, "R0"), "R1.pos": ddh.turns_from_theta(th1, "R1")}
        cmd = ctrl.step(obs)
        trace.append(cmd)
        dv = cmd["arm.vz"] - vz
        vz += max(-cmd["arm.acc"] * DT, min(cmd["arm.acc"] * DT, dv))
        z += vz * DT
        if int(ctrl.phase) == ScoopPhase.PRESCOOP:
            pos = {a: cmd[f"{a}.input_pos"] for a in AXES}
    return trace


def test_near_the_singular_limit_the_collision_fires_on_what_the_pose_allows():
    ctrl = Scooping(book_params())
    rest = 44.25 - 41.8699  # the thumb resting 0.18 deg short of the limit, as the 0.02 pose did
    trace = _drive(ctrl, 400, rest, collide_at=300, rise=0.12)  # a 0.12 deg rise: never 0.3 there
    assert [int(c["phase"]) for c in trace].index(ScoopPhase.SCOOP) == 300
    (slam,) = [d for k, d in ctrl.events if k == "phase" and d["phase"] == "slam"]
    assert slam["collision_rise_deg"] == pytest.approx((ddh.A2_SINGULAR_DEG - slam["a2_init_deg"]) / 2)
    ctrl = Scooping(book_params())
    trace = _drive(ctrl, 400, rest, collide_at=300, rise=0.08)  # under half the room: not yet
    assert all(int(c["phase"]) == ScoopPhase.SLAM for c in trace[150:])


def test_away_from_the_limit_the_rule_is_the_authors():
    for rise, phase in ((0.29, ScoopPhase.SLAM), (0.31, ScoopPhase.SCOOP)):
        ctrl = Scooping(book_params())
        trace = _drive(ctrl, 400, 0.0, collide_at=300, rise=rise)
        assert int(trace[300]["phase"]) == phase and int(trace[299]["phase"]) == ScoopPhase.SLAM
        (slam,) = [d for k, d in ctrl.events if k == "phase" and d["phase"] == "slam"]
        assert "collision_rise_deg" not in slam


def test_a_thumb_on_the_limit_aborts_before_the_slam():
    ctrl = Scooping(book_params())
    trace = _drive(ctrl, 300, ddh.A2_SINGULAR_DEG - 0.05 - 41.8699, collide_at=None, rise=0.0)
    assert all(c["arm.vz"] == 0.0 for c in trace)  # never slammed
    (ab,) = [d for k, d in ctrl.events if k == "aborted"]
    assert ab["reason"] == "collision_undetectable" and ab["collision_rise_deg"] < 0.05


# --- what the user sees --------------------------------------------------------------------------------------------

def _book_protocol(tmp_path: Path, **over) -> Path:
    src = (PROTOCOLS / "table1.toml").read_text()
    head = src[:src.index("# --- durable objects")]
    book = src[src.index("# --- a book against a wall"):src.index("[outcome]")]
    for key, value in over.items():
        book = re.sub(rf"^{key} = .*$", "" if value is None else f"{key} = {value}", book, flags=re.M)
    path = tmp_path / "book.toml"
    path.write_text(head + book + '[outcome]\ncriterion = "held_at_lift_end"\nhold_s = 0.2\n')
    return path


def test_the_shipped_book_rows_are_the_authors_pose():
    for name in ("table1.toml", "table1-uncalibrated.toml"):
        text = (PROTOCOLS / name).read_text()
        book = text[text.index("# --- a book against a wall"):]
        assert re.search(r"^thumb_prescoop_position = 0\.05 ", book, re.M), name
        assert re.search(r"^thumb_offset_mm = 20\.0 ", book, re.M), name
        r = CliRunner().invoke(main, ["validate", str(PROTOCOLS / name)])
        assert r.exit_code == 0 and "valid, 335 trials" in r.output, r.output


def test_validate_names_the_drivers_clamp_for_the_pose_without_the_offset(tmp_path):
    r = CliRunner().invoke(main, ["validate", str(_book_protocol(tmp_path, thumb_offset_mm=None))])
    assert r.exit_code == 2
    line = r.output.strip().splitlines()[-1]
    assert line.startswith("Error: ") and "Traceback" not in r.output
    assert "96.63 mm from its motor axis" in line and "the singular pose a2 = 44.4270 deg" in line


@pytest.mark.slow
def test_the_book_row_runs_to_a_collision(tmp_path):
    """One book trial at the authors' pose: the thumb's collision is detected and the trial is judged (it had
    aborted on approach_travel in every trial at the 0.02 pose)."""
    import scooplab

    out = tmp_path / "run"
    r = CliRunner().invoke(main, ["run", str(_book_protocol(tmp_path)), "-o", str(out), "-j", "1", "--reps", "1",
                                  "--rerun", "none"])
    assert r.exit_code == 0, r.output
    df = scooplab.load_trials(out)
    assert len(df) == 1 and df["outcome"].iloc[0] in ("success", "failure")
    assert df["collision_detected.a2_deg"].iloc[0] - df["phase.slam.a2_init_deg"].iloc[0] > 0.3
    assert df["phase.slam.a2_init_deg"].iloc[0] == pytest.approx(41.8, abs=0.1)
