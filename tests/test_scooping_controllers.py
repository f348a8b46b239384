"""Paper A's scooping and direct-pinch controllers on synthetic observation streams (no simulator).

The arm is a speedl-like kinematic model (velocity slews to the command at the commanded acceleration), the
digits track their set points ideally, and a collision is injected by opening a finger's linkage (a2) at a
known tick.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from scooplab.experiments.scooping.direct_pinch import DirectPinch, PinchPhase, link_angles_from_a1_phi
from scooplab.experiments.scooping.scooping import (
    AXES,
    COMMAND_FIELDS,
    Scooping,
    ScoopPhase,
    finger_a2_deg,
    prescoop_points,
)
from scooplab.params import defaults
from scooplab.robots import ddh

DT = 0.001
Z0 = 0.40  # TCP height at the start, m

# shared/reference/scooping_configs.csv, the top-down rows (hss_wall_book is the wall scenario)
CONFIG_COLUMNS = ("object_length_mm", "object_thickness_mm", "gripper_tilt_deg", "contact_distance_mm",
                  "finger_prescoop_position", "thumb_prescoop_position", "gripper_center", "digits_speed",
                  "finger_prescoop_stiffness", "thumb_prescoop_stiffness", "finger_scoop_stiffness",
                  "thumb_scoop_stiffness", "finger_grasp_stiffness", "thumb_grasp_stiffness", "digit_grasp_x_mm",
                  "digit_grasp_y_mm", "smack_vel_m_s", "slow_dist_m")
CONFIGS = {
    "hss_domino_fast": (43, 3, 60, 150, 0.9, 0.2, 0.8, 100, 30, 60, 50, 80, 100, 100, 155, 45, 0.47, 0.02),
    "hss_go_fast": (23, 6, 60, 150, 0.8, 0.2, 0.8, 100, 30, 60, 50, 80, 100, 100, 155, 45, 0.47, 0.02),
    "hss_card_fast": (54, 0.75, 55, 150, 0.9, 0.03, 1.5, 300, 30, 60, 50, 80, 100, 100, 155, 47, 0.47, 0.01),
    "hss_cracker": (88, 5, 55, 150, 0.8, 0.05, 1.1, 100, 5, 10, 5, 20, 80, 80, 155, 45, 0.35, 0.02),
    "hss_doritos": (40, 3, 60, 150, 0.7, 0.2, 0.8, 100, 0, 10, 2, 10, 60, 60, 155, 45, 0.25, 0.01),
    "hss_scoop_spd_exp": (33, 4, 70, 150, 0.9, 0.2, 1.5, 5, 50, 50, 50, 50, 120, 120, 155, 45, 0.25, 0.03),
}


def config(name: str, **over) -> dict:
    return {**defaults(Scooping.PARAMS), **dict(zip(CONFIG_COLUMNS, CONFIGS[name], strict=True)), **over}


def open_a2(pos: dict[str, float], side: str, delta_deg: float) -> dict[str, float]:
    """Encoder readings with finger `side`'s half-opening a2 grown by delta_deg (a1 unchanged)."""
    out = dict(pos)
    a0, a1 = ddh.SIDE_AXES[side]
    s = 1.0 if side == "L" else -1.0  # L0 = a1 + a2, L1 = a1 - a2; R0 = a1 - a2, R1 = a1 + a2
    out[a0] = ddh.turns_from_theta(ddh.theta_from_turns(pos[a0], a0) + s * delta_deg, a0)
    out[a1] = ddh.turns_from_theta(ddh.theta_from_turns(pos[a1], a1) - s * delta_deg, a1)
    return out


def run(ctrl, n: int, collide_at: int | None = None, delta_deg: float = 0.5, sides=("R",),
        moving_until: float = -1.0, z0: float = Z0):
    """Step `ctrl` n ticks against the kinematic arm; returns the list of (obs, cmd) pairs."""
    pos = dict(next(iter(ctrl.setpoints().values())))  # digits start on the first (prescoop / open) set points
    z, vz = z0, 0.0
    trace = []
    for k in range(n):
        t = k * DT
        seen = pos
        if collide_at is not None and k >= collide_at:
            for side in sides:
                seen = open_a2(seen, side, delta_deg)
        if t < moving_until:  # digits still swinging toward their set points: a2 wanders by +-0.2 deg
            for side in ("L", "R"):
                seen = open_a2(seen, side, 0.2 * math.sin(0.3 * k))
        obs = {"t": t, "tcp.x": 0.0, "tcp.y": 0.0, "tcp.z": z, "tcp.vx": 0.0, "tcp.vz": vz}
        for a in AXES:
            obs[f"{a}.pos"] = seen[a]
            obs[f"{a}.vel"] = 0.5 if t < moving_until else 0.0
        cmd = ctrl.step(obs)
        trace.append((obs, cmd))
        pos = {a: cmd[f"{a}.input_pos"] for a in AXES}
        dv = cmd["arm.vz"] - vz
        vz += max(-cmd["arm.acc"] * DT, min(cmd["arm.acc"] * DT, dv))
        z += vz * DT
    return trace


def first_tick(trace, phase) -> int:
    return next(k for k, (_, cmd) in enumerate(trace) if cmd["phase"] == float(phase))


def kinds(events, kind):
    return [d for k, d in events if k == kind]


# --- interface -------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("cls", [Scooping, DirectPinch])
def test_interface_fields_and_params(cls):
    ctrl = cls(defaults(cls.PARAMS))
    cmd = run(ctrl, 1)[0][1]
    assert tuple(cmd) == COMMAND_FIELDS == ctrl.COMMAND_FIELDS
    assert COMMAND_FIELDS[:4] == ("L0.input_pos", "L0.pos_gain", "L0.vel_gain", "L0.bandwidth")
    assert COMMAND_FIELDS[-5:] == ("arm.vx", "arm.vy", "arm.vz", "arm.acc", "phase")
    assert all(type(v) is float for v in cmd.values())
    for name, p in cls.PARAMS.items():
        assert p.doc and p.check(p.default) is None, name


def test_defaults_are_the_domino_config_and_script_values():
    d = defaults(Scooping.PARAMS)
    assert {c: d[c] for c in CONFIG_COLUMNS} == dict(zip(CONFIG_COLUMNS, CONFIGS["hss_domino_fast"], strict=True))
    # hss_domino_fast.yaml: lift_vel 0.47, lift_dist 0.22, stop_acc 5; driver arm(): vel_gain 1; script: 0.3 deg
    assert (d["lift_vel_m_s"], d["lift_dist_m"], d["stop_acc_m_s2"]) == (0.47, 0.22, 5.0)
    assert (d["vel_gain"], d["collision_threshold_deg"]) == (1.0, 0.3)


# --- set points ---------------------------------------------------------------------------------------------------

def test_prescoop_setpoints_domino_by_hand():
    # initialize_pose with L = 43, tilt 60, d = 150: F_dist 38.7, T_dist 8.6, center 34.4
    # F = (150 + 4.3 cos 60, -4.3 sin 60) = (152.15, -3.723909) gripper -> +35 in y: left motor frame
    # T = (150 - 43 cos 60, 43 sin 60) = (128.5, 37.239092) gripper -> -35 in y: right motor frame
    ctrl = Scooping(config("hss_domino_fast"))
    pts = ctrl.prescoop
    assert pts.finger_motor == pytest.approx((152.15, 31.276090763726913), abs=1e-9)
    assert pts.thumb_motor == pytest.approx((128.5, 2.239092362730858), abs=1e-9)
    assert pts.finger_gripper == pytest.approx((152.15, -3.723909236273087), abs=1e-9)
    assert pts.finger_offset_mm == pytest.approx(38.7 - 21.5)
    cmd = run(ctrl, 1)[0][1]
    assert cmd["L0.pos_gain"] == cmd["L1.pos_gain"] == 30.0 and cmd["R0.pos_gain"] == cmd["R1.pos_gain"] == 60.0
    assert cmd["R0.bandwidth"] == 100.0 and cmd["L1.vel_gain"] == 1.0
    thetas = {a: ddh.theta_from_turns(cmd[f"{a}.input_pos"], a) for a in AXES}
    assert ddh.fingertip(thetas["L0"], thetas["L1"], "L") == pytest.approx(pts.finger_motor, abs=1e-9)
    assert ddh.fingertip(thetas["R0"], thetas["R1"], "R") == pytest.approx(pts.thumb_motor, abs=1e-9)
    # (a1, a2) the driver's Gripper.ik_finger_tip gives for these targets (its formulas evaluated by hand)
    assert ddh.a1_a2(thetas["L0"], thetas["L1"]) == pytest.approx((5.227734067, 21.652284295), abs=1e-6)
    assert ddh.a1_a2(thetas["R0"], thetas["R1"]) == pytest.approx((25.161171193, 37.505347054), abs=1e-6)
    assert (thetas["R0"] < thetas["R1"]) and (thetas["L0"] > thetas["L1"])  # R0 = a1 - a2, L0 = a1 + a2


def test_prescoop_points_match_the_authors_notebook_card():
    # script/hss_test.ipynb, "Input Bandwidth Testing" (hss_card_fast): the tips the authors set by hand
    pts = prescoop_points(54, 55, 150, 0.9, 0.03, 1.5)
    assert pts.finger_motor == pytest.approx((131.4161234622261, 61.54052623496334), abs=1e-9)
    assert pts.thumb_motor == pytest.approx((102.61111482867656, 32.67834189915651), abs=1e-9)


def test_grasp_setpoints_mirror_the_right_tip():
    ctrl = Scooping(config("hss_domino_fast"))
    sp = ctrl.setpoints()["grasp"]
    th = {a: ddh.theta_from_turns(sp[a], a) for a in AXES}
    assert ddh.fingertip(th["L0"], th["L1"], "L") == pytest.approx((155.0, 45.0), abs=1e-9)
    assert ddh.fingertip(th["R0"], th["R1"], "R") == pytest.approx((155.0, -45.0), abs=1e-9)
    # driver ik_finger_tip((155, 45), 'L'): a1 15.762696, a2 13.987468
    assert ddh.a1_a2(th["L0"], th["L1"]) == pytest.approx((15.762695764, 13.987467606), abs=1e-6)


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_every_topdown_config_is_reachable(name):
    ctrl = Scooping(config(name))
    assert set(ctrl.setpoints()["prescoop"]) == set(AXES)


def test_unreachable_setpoints_raise():
    with pytest.raises(ValueError, match="workspace"):
        Scooping(config("hss_domino_fast", contact_distance_mm=100.0))
    with pytest.raises(ValueError, match="r_max"):  # reachable by the linkage, clamped by the driver
        Scooping(config("hss_domino_fast", digit_grasp_x_mm=163.6, digit_grasp_y_mm=0.0))


# --- the sequence ---------------------------------------------------------------------------------------------

def test_scoop_sequence_on_a_synthetic_slam():
    P = config("hss_domino_fast")
    ctrl = Scooping(P)
    k_c = 600
    trace = run(ctrl, 2500, collide_at=k_c)
    phases = [int(c["phase"]) for _, c in trace]
    # settle: digits still from the start, slam at settle_min_s = 0.2 s
    k_slam = first_tick(trace, ScoopPhase.SLAM)
    assert k_slam == 200
    assert all(p == ScoopPhase.PRESCOOP for p in phases[:k_slam])
    assert trace[0][1]["arm.vz"] == 0.0
    _, c = trace[k_slam]
    assert (c["arm.vz"], c["arm.acc"]) == (-0.47, 0.47)  # speedl(-smack_vel, smack_acc = smack_vel)
    # collision exactly at the injected tick
    assert first_tick(trace, ScoopPhase.SCOOP) == k_c
    obs, c = trace[k_c]
    v = obs["tcp.vz"]
    assert v < 0
    assert c["arm.vz"] == 0.47 and c["arm.acc"] == pytest.approx(v * v / (2 * 0.02), rel=1e-12)
    assert (c["L0.pos_gain"], c["R1.pos_gain"]) == (50.0, 80.0)
    grasp = ctrl.setpoints()["grasp"]
    assert all(c[f"{a}.input_pos"] == grasp[a] for a in AXES)
    assert trace[k_c - 1][1]["L0.input_pos"] != grasp["L0"]
    (col,) = kinds(ctrl.events, "collision_detected")
    assert col["t"] == pytest.approx(k_c * DT) and col["a2_deg"] - col["a2_init_deg"] == pytest.approx(0.5)
    # grasp gains on the first tick whose TCP z speed is no longer negative
    k_lift = first_tick(trace, ScoopPhase.LIFT)
    assert k_lift == next(k for k in range(k_c + 1, len(trace)) if trace[k][0]["tcp.vz"] >= 0)
    assert all(trace[k][0]["tcp.vz"] < 0 for k in range(k_c, k_lift))
    c = trace[k_lift][1]
    assert (c["L0.pos_gain"], c["R0.pos_gain"]) == (100.0, 100.0) and c["arm.vz"] == 0.47
    # braking distance = slow_dist (to the kinematic model's one-tick resolution)
    z_c, z_stop = trace[k_c][0]["tcp.z"], trace[k_lift][0]["tcp.z"]
    assert z_c - z_stop == pytest.approx(0.02, abs=1e-3)
    # stop once lifted lift_dist from there
    k_hold = first_tick(trace, ScoopPhase.HOLD)
    assert k_hold == next(k for k in range(k_lift, len(trace)) if trace[k][0]["tcp.z"] - z_stop >= 0.22)
    assert trace[k_hold - 1][0]["tcp.z"] - z_stop < 0.22
    c = trace[k_hold][1]
    assert (c["arm.vz"], c["arm.acc"], c["L0.pos_gain"]) == (0.0, 5.0, 100.0)
    assert all(int(c["phase"]) == ScoopPhase.HOLD for _, c in trace[k_hold:])
    # phases never go back, and the events say so
    assert phases == sorted(phases)
    names = [d["phase"] for d in kinds(ctrl.events, "phase")]
    assert names == ["slam", "scoop", "lift", "hold"]
    assert not kinds(ctrl.events, "aborted")


def test_collision_needs_growth_beyond_the_threshold():
    ctrl = Scooping(config("hss_domino_fast"))
    trace = run(ctrl, 900, collide_at=400, delta_deg=0.29)
    assert all(c["phase"] == ScoopPhase.SLAM for _, c in trace[200:])
    ctrl = Scooping(config("hss_domino_fast"))  # a2 shrinking (signed test, as the script) is not a collision
    trace = run(ctrl, 900, collide_at=400, delta_deg=-1.0)
    assert all(c["phase"] == ScoopPhase.SLAM for _, c in trace[200:])
    ctrl = Scooping(config("hss_domino_fast"))  # the finger (L) opening is not watched in scooping
    trace = run(ctrl, 900, collide_at=400, delta_deg=1.0, sides=("L",))
    assert all(c["phase"] == ScoopPhase.SLAM for _, c in trace[200:])


@pytest.mark.parametrize("v", [-0.47, -0.3, -0.05])
@pytest.mark.parametrize("slow", [0.01, 0.02, 0.03])
def test_deceleration_is_v_squared_over_twice_slow_dist(v, slow):
    ctrl = Scooping(config("hss_domino_fast", slow_dist_m=slow))
    for k in range(201):
        ctrl.step(_still_obs(ctrl, k * DT, vz=0.0 if k < 200 else v))
    assert int(ctrl.phase) == ScoopPhase.SLAM
    a2 = ctrl._a2_init  # then the thumb opens by 1 deg
    cmd = ctrl.step(_still_obs(ctrl, 0.201, vz=v, thumb_open=1.0))
    assert finger_a2_deg(_still_obs(ctrl, 0, thumb_open=1.0), "R") == pytest.approx(a2 + 1.0)
    assert cmd["phase"] == ScoopPhase.SCOOP
    assert cmd["arm.acc"] == pytest.approx(v * v / (2 * slow), rel=1e-12)


def test_zero_speed_reading_at_collision_falls_back_to_smack_vel():
    ctrl = Scooping(config("hss_domino_fast"))
    for k in range(201):
        ctrl.step(_still_obs(ctrl, k * DT))
    cmd = ctrl.step(_still_obs(ctrl, 0.201, vz=0.0, thumb_open=1.0))
    assert cmd["arm.acc"] == pytest.approx(0.47**2 / (2 * 0.02))


def _still_obs(ctrl, t, vz=0.0, z=Z0, thumb_open=0.0):
    pos = ctrl.setpoints()["prescoop"]
    if thumb_open:
        pos = open_a2(pos, "R", thumb_open)
    obs = {"t": t, "tcp.x": 0.0, "tcp.y": 0.0, "tcp.z": z, "tcp.vx": 0.0, "tcp.vz": vz}
    for a in AXES:
        obs[f"{a}.pos"], obs[f"{a}.vel"] = pos[a], 0.0
    return obs


# --- aborts -----------------------------------------------------------------------------------------------------

def test_approach_timeout_aborts_and_stops_the_arm():
    ctrl = Scooping(config("hss_domino_fast", approach_timeout_s=0.5, approach_travel_m=1.0))
    trace = run(ctrl, 1500, collide_at=1000)  # the collision would come too late
    k = first_tick(trace, ScoopPhase.ABORTED)
    assert k == 200 + 500
    (ab,) = kinds(ctrl.events, "aborted")
    assert ab["reason"] == "approach_timeout"
    for _, c in trace[k:]:
        assert (c["phase"], c["arm.vx"], c["arm.vy"], c["arm.vz"], c["arm.acc"]) == (5.0, 0.0, 0.0, 0.0, 5.0)
    assert not kinds(ctrl.events, "collision_detected")


def test_travel_budget_aborts():
    ctrl = Scooping(config("hss_domino_fast", approach_travel_m=0.05))
    trace = run(ctrl, 1500)
    k = first_tick(trace, ScoopPhase.ABORTED)
    z_slam = trace[200][0]["tcp.z"]
    assert z_slam - trace[k][0]["tcp.z"] > 0.05 >= z_slam - trace[k - 1][0]["tcp.z"]
    (ab,) = kinds(ctrl.events, "aborted")
    assert ab["reason"] == "approach_travel" and ab["travel_m"] > 0.05
    assert trace[k][1]["arm.vz"] == 0.0


def test_slam_waits_for_still_digits_and_aborts_if_they_never_settle():
    ctrl = Scooping(config("hss_domino_fast"))
    trace = run(ctrl, 800, moving_until=0.4)
    assert first_tick(trace, ScoopPhase.SLAM) == 450  # still from 0.400 s, window 0.05 s
    ctrl = Scooping(config("hss_domino_fast", settle_timeout_s=1.0))
    trace = run(ctrl, 1200, moving_until=10.0)
    assert first_tick(trace, ScoopPhase.ABORTED) == 1000
    assert kinds(ctrl.events, "aborted")[0]["reason"] == "digits_not_settled"


# --- determinism and purity -------------------------------------------------------------------------------------

def test_deterministic_replay_of_observations():
    a = Scooping(config("hss_card_fast"))
    trace = run(a, 1500, collide_at=700)
    b = Scooping(config("hss_card_fast"))
    again = [b.step(dict(obs)) for obs, _ in trace]
    assert again == [cmd for _, cmd in trace]
    assert b.events == a.events
    b.reset()
    assert [b.step(dict(obs)) for obs, _ in trace] == again


def test_modules_do_not_import_backends():
    code = ("import sys, scooplab.experiments.scooping.scooping, scooplab.experiments.scooping.direct_pinch; "
            "bad = [m for m in ('pybullet', 'odrive', 'serial', 'rtde_control', 'rtde_receive', 'rtde_io', "
            "'usb') if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


# --- direct pinch -------------------------------------------------------------------------------------------------

def test_direct_pinch_poses_are_the_notebook_ones():
    ctrl = DirectPinch(defaults(DirectPinch.PARAMS))
    sp = ctrl.setpoints()
    for key, a1, phi in (("open", -8.0, 0.0), ("pinch", 0.0, 12.0)):
        th = {a: ddh.theta_from_turns(sp[key][a], a) for a in AXES}
        left, right = ddh.finger_state(th["L0"], th["L1"], "L"), ddh.finger_state(th["R0"], th["R1"], "R")
        assert (left.a1_deg, left.phi_deg) == pytest.approx((a1, phi), abs=1e-9)
        assert (right.a1_deg, right.phi_deg) == pytest.approx((-a1, -phi), abs=1e-9)
        # the driver's ik_left_a1_phi: a2 = asin(l2 / l1 sin(a1 + beta - phi))
        a2 = math.degrees(math.asin(35 / 50 * math.sin(math.radians(a1 + 150 - phi))))
        assert left.a2_deg == pytest.approx(a2, abs=1e-9) and right.a2_deg == pytest.approx(a2, abs=1e-9)
        assert left.tip_y_mm == pytest.approx(-right.tip_y_mm, abs=1e-9)  # mirror images
    with pytest.raises(ValueError):
        link_angles_from_a1_phi(0.0, 80.0, "L")


def test_direct_pinch_sequence():
    ctrl = DirectPinch(defaults(DirectPinch.PARAMS))
    k_c = 500
    trace = run(ctrl, 1500, collide_at=k_c, delta_deg=0.35, sides=("L", "R"))
    assert first_tick(trace, PinchPhase.SLAM) == 200
    c = trace[200][1]
    assert (c["arm.vz"], c["arm.acc"], c["L0.pos_gain"], c["R0.bandwidth"]) == (-0.4, 0.4, 100.0, 500.0)
    assert first_tick(trace, PinchPhase.CLOSE) == k_c
    c = trace[k_c][1]
    pinch = ctrl.setpoints()["pinch"]
    assert all(c[f"{a}.input_pos"] == pinch[a] for a in AXES)
    assert (c["arm.vz"], c["arm.acc"], c["R1.pos_gain"]) == (0.45, 12.0, 100.0)
    k_lift = first_tick(trace, PinchPhase.LIFT)
    k_hold = first_tick(trace, PinchPhase.HOLD)
    z_stop = trace[k_lift][0]["tcp.z"]
    assert trace[k_hold][0]["tcp.z"] - z_stop >= 0.15 > trace[k_hold - 1][0]["tcp.z"] - z_stop
    assert [d["phase"] for d in kinds(ctrl.events, "phase")] == ["slam", "close", "lift", "hold"]


def test_direct_pinch_watches_the_mean_a2_by_default():
    ctrl = DirectPinch(defaults(DirectPinch.PARAMS))  # one finger opening 0.5 deg: mean grows 0.25
    trace = run(ctrl, 900, collide_at=400, delta_deg=0.5, sides=("R",))
    assert all(c["phase"] == PinchPhase.SLAM for _, c in trace[200:])
    ctrl = DirectPinch({**defaults(DirectPinch.PARAMS), "collision_digits": "R"})
    trace = run(ctrl, 900, collide_at=400, delta_deg=0.5, sides=("R",))
    assert first_tick(trace, PinchPhase.CLOSE) == 400


def test_direct_pinch_slow_dist_deceleration():
    ctrl = DirectPinch({**defaults(DirectPinch.PARAMS), "decel": "slow_dist", "slow_dist_m": 0.01})
    trace = run(ctrl, 900, collide_at=600, delta_deg=0.5, sides=("L", "R"))
    obs, c = trace[600]
    assert c["phase"] == PinchPhase.CLOSE
    assert c["arm.acc"] == pytest.approx(obs["tcp.vz"] ** 2 / (2 * 0.01), rel=1e-12)


# -- on logged observations: the committed paper A golden logs (tests/golden/golden_scoop.toml) -------------
GOLDEN_A = sorted((Path(__file__).parent / "golden").glob("*object=*.mcap"))


@pytest.mark.parametrize("path", GOLDEN_A, ids=lambda p: p.stem.split("__")[0])
def test_phase_sequence_on_logged_observations(path):
    """Each controller, fed a logged trial's observations tick by tick, goes through its phases in order and
    detects the collision on the tick the log says, with the logged a2 growth beyond the threshold."""
    from scooplab import controllers
    from scooplab.log.mcap_io import read_trial

    log = read_trial(path)
    obs = log.channels["obs"]
    ctrl = controllers.make(log.meta["controller"], log.meta["params"])
    phases, collision_tick = [], None
    for tick, row in enumerate(obs.values.tolist()):
        ctrl.step(dict(zip(obs.fields, row, strict=True)))
        if not phases or phases[-1] != int(ctrl.phase):
            phases.append(int(ctrl.phase))
        if collision_tick is None and ctrl.collision is not None:
            collision_tick = tick
    assert phases == [0, 1, 2, 3, 4]  # settle, slam, close / scoop, lift, hold: nothing skipped or repeated
    logged = next(e for e in log.events if e.kind == "collision_detected")
    assert collision_tick is not None and obs.time_s[collision_tick] == pytest.approx(logged.time_s)
    assert ctrl.collision["a2_deg"] - ctrl.collision["a2_init_deg"] > ctrl.params["collision_threshold_deg"]
    assert log.meta["outcome"] in ("success", "failure")


# --- the fragile objects' two readings of "lowering both the P-gains and D-gains" (issue 13) --------------------
FRAGILE = ("finger_slam_disarmed", "fragile_vel_gain", "fragile_reading_role")
FINGER, THUMB = ddh.SIDE_AXES["L"], ddh.SIDE_AXES["R"]
OPEN = 0.32  # deg: the cracker's thumb sits at a2 44.08 deg, 0.35 deg short of the singular pose


def _drive(ctrl, n: int, collide_at: int, sag_turns_s: float = 0.05):
    """Like `run`, but the finger's axes drift (a limp finger sagging) at sag_turns_s while its commanded
    pos_gain is 0, so that input_pos following the axes' own readings is visible."""
    pos = dict(ctrl.setpoints()["prescoop"])
    z, vz, trace = Z0, 0.0, []
    for k in range(n):
        seen = open_a2(pos, "R", OPEN) if k >= collide_at else pos
        obs = {"t": k * DT, "tcp.x": 0.0, "tcp.y": 0.0, "tcp.z": z, "tcp.vx": 0.0, "tcp.vz": vz}
        for a in AXES:
            obs[f"{a}.pos"], obs[f"{a}.vel"] = seen[a], 0.0
        cmd = ctrl.step(obs)
        trace.append((obs, cmd))
        for a in AXES:
            limp = a in FINGER and cmd[f"{a}.pos_gain"] == 0.0 and cmd[f"{a}.vel_gain"] == 0.0
            assert cmd[f"{a}.armed"] == (0.0 if limp else 1.0)  # disarmed = requested_state IDLE
            pos[a] = pos[a] + sag_turns_s * DT if limp else cmd[f"{a}.input_pos"]
        vz += max(-cmd["arm.acc"] * DT, min(cmd["arm.acc"] * DT, cmd["arm.vz"] - vz))
        z += vz * DT
    return trace


def test_fragile_variants_are_declared_and_off_by_default():
    d = defaults(Scooping.PARAMS)
    assert (d["finger_slam_disarmed"], d["fragile_vel_gain"], d["fragile_reading_role"]) == (False, -1.0, "")
    assert Scooping.PARAMS["fragile_reading_role"].choices == ("", "primary", "alternative")
    for name in FRAGILE:
        assert name not in DirectPinch.PARAMS  # the pinch has no fragile reading
    # the defaults, and a log's parameters from before these existed, command what the script does
    base = config("hss_cracker")
    old = {k: v for k, v in base.items() if k not in FRAGILE}
    a = run(Scooping(base), 2000, collide_at=600, delta_deg=OPEN)
    b = run(Scooping(old), 2000, collide_at=600, delta_deg=OPEN)
    assert [c for _, c in a] == [c for _, c in b]
    assert {c[f"{x}.vel_gain"] for _, c in a for x in AXES} == {1.0}
    assert not Scooping(base).finger_disarmed() and Scooping(base).fragile_vel_gain() is None


def test_disarmed_finger_has_no_gains_for_the_slam_and_the_scoop_stiffness_from_the_collision():
    P = config("hss_cracker", finger_slam_disarmed=True)  # finger 5 / 5 / 80, thumb 10 / 20 / 80
    ctrl = Scooping(P)
    k_c = 600
    trace = _drive(ctrl, 2500, collide_at=k_c)
    k_slam, k_lift = first_tick(trace, ScoopPhase.SLAM), first_tick(trace, ScoopPhase.LIFT)
    assert k_slam == 200 and first_tick(trace, ScoopPhase.SCOOP) == k_c
    pre, grasp = ctrl.setpoints()["prescoop"], ctrl.setpoints()["grasp"]
    for k, (obs, c) in enumerate(trace):
        fin = {(c[f"{a}.pos_gain"], c[f"{a}.vel_gain"], c[f"{a}.bandwidth"]) for a in FINGER}
        thu = {(c[f"{a}.pos_gain"], c[f"{a}.vel_gain"]) for a in THUMB}
        if k < k_slam:  # initialize_pose: armed at the prescoop stiffness
            assert fin == {(5.0, 1.0, 100.0)} and thu == {(10.0, 1.0)}
            assert all(c[f"{a}.input_pos"] == pre[a] for a in FINGER)
        elif k < k_c:  # disarm('L'): zero P, zero D; the set point follows the axis (the board re-arms from it)
            assert fin == {(0.0, 0.0, 100.0)} and thu == {(10.0, 1.0)}
            assert all(c[f"{a}.input_pos"] == obs[f"{a}.pos"] for a in FINGER)
        elif k < k_lift:  # arm(pos_gain=fg_scp_stiff, BW=digits_spd, finger='L'): vel_gain 1, scoop stiffness
            assert fin == {(5.0, 1.0, 100.0)} and thu == {(20.0, 1.0)}
            assert all(c[f"{a}.input_pos"] == grasp[a] for a in AXES)
        else:
            assert fin == {(80.0, 1.0, 100.0)} and thu == {(80.0, 1.0)}
    sagged = trace[k_c - 1][0]
    assert all(sagged[f"{a}.pos"] > pre[a] + 0.01 for a in FINGER)  # the drift was followed, not fought
    # the arm and the thumb are the script's, tick for tick
    plain = _drive(Scooping(config("hss_cracker")), 2500, collide_at=k_c)
    keep = [f for f in COMMAND_FIELDS if not f.startswith(("L0.", "L1."))]
    assert [[c[f] for f in keep] for _, c in trace] == [[c[f] for f in keep] for _, c in plain]


def test_an_abort_during_the_disarmed_slam_leaves_the_finger_disarmed():
    ctrl = Scooping(config("hss_cracker", finger_slam_disarmed=True, approach_timeout_s=0.5,
                           approach_travel_m=1.0))
    trace = run(ctrl, 1200)  # no collision
    k = first_tick(trace, ScoopPhase.ABORTED)
    assert k == 700 and ctrl.finger_disarmed()
    for _, c in trace[200:]:
        assert all((c[f"{a}.pos_gain"], c[f"{a}.vel_gain"]) == (0.0, 0.0) for a in FINGER)
        assert c["arm.vz"] == 0.0 or int(c["phase"]) == ScoopPhase.SLAM
    # an abort before the slam (digits never settled) never disarmed it
    ctrl = Scooping(config("hss_cracker", finger_slam_disarmed=True, settle_timeout_s=0.5))
    trace = run(ctrl, 700, moving_until=10.0)
    assert int(trace[-1][1]["phase"]) == ScoopPhase.ABORTED and not ctrl.finger_disarmed()
    assert trace[-1][1]["L0.pos_gain"] == 5.0 and trace[-1][1]["L0.vel_gain"] == 1.0


def test_fragile_vel_gain_lowers_the_initial_and_scoop_phases_only():
    k_c = 600
    low = run(Scooping(config("hss_cracker", fragile_vel_gain=0.15)), 2500, collide_at=k_c, delta_deg=OPEN)
    plain = run(Scooping(config("hss_cracker")), 2500, collide_at=k_c, delta_deg=OPEN)
    early = (ScoopPhase.PRESCOOP, ScoopPhase.SLAM, ScoopPhase.SCOOP)
    seen = set()
    for (_, c), (_, p) in zip(low, plain, strict=True):
        phase = int(c["phase"])
        seen.add(phase)
        assert {c[f"{a}.vel_gain"] for a in AXES} == ({0.15} if phase in early else {1.0})
        # nothing else changes: set points, P-gains, bandwidths, the arm
        assert {f: v for f, v in c.items() if not f.endswith(".vel_gain")} == \
               {f: v for f, v in p.items() if not f.endswith(".vel_gain")}
    assert seen == {0, 1, 2, 3, 4}
    # an abort keeps the prescoop commands, lowered too
    ab = run(Scooping(config("hss_cracker", fragile_vel_gain=0.1, approach_timeout_s=0.3,
                             approach_travel_m=1.0)), 800)
    assert int(ab[-1][1]["phase"]) == ScoopPhase.ABORTED and ab[-1][1]["R1.vel_gain"] == 0.1


def test_both_readings_together_rearm_at_the_scoop_phases_vel_gain():
    ctrl = Scooping(config("hss_doritos", finger_slam_disarmed=True, fragile_vel_gain=0.1))
    trace = _drive(ctrl, 2500, collide_at=600)
    c = trace[600][1]
    assert (c["L0.pos_gain"], c["L0.vel_gain"], c["R0.vel_gain"]) == (2.0, 0.1, 0.1)
    assert (trace[599][1]["L1.pos_gain"], trace[599][1]["L1.vel_gain"]) == (0.0, 0.0)


def test_default_commands_reproduce_the_golden_scoop_log_bit_for_bit():
    """The golden paper A scooping log was recorded before the fragile readings existed: the controller,
    given its logged parameters (without the new keys) and observations, commands exactly what it logged."""
    from scooplab.log.mcap_io import read_trial
    from scooplab.replay import replay_controller

    (path,) = [p for p in GOLDEN_A if p.name.startswith("scooping__") and "axis_rate" not in p.name]
    log = read_trial(path)
    verdict = replay_controller(log)
    assert verdict.ok, verdict.detail
    with_defaults = {k: defaults(Scooping.PARAMS)[k] for k in FRAGILE}  # the new keys at their defaults
    verdict = replay_controller(log, overrides=with_defaults)
    assert verdict.ok, verdict.detail
