"""ODrive 0.5.x axis model: input filter, cascade, limits and integrator against the firmware's control law."""

from __future__ import annotations

import math

import pytest

from scooplab.robots.encoder_pll import EncoderPLL
from scooplab.robots.gimbal_motor import gimbal_shaft_torque, torque_from_voltage_limit, velocity_loop_sample_factor
from scooplab.robots.odrive_axis import (
    CONTROLLER_ERROR_OVERSPEED,
    AxisConfig,
    AxisController,
)

DT = 1e-3  # the simulation's physics rate


def step_response(omega_t: float) -> float:
    """Critically damped 2nd-order step response, double pole at -bw: 1 - (1 + w t) exp(-w t)."""
    return 1.0 - (1.0 + omega_t) * math.exp(-omega_t)


def crossing(fraction: float) -> float:
    """w t at which the analytic step response reaches ``fraction`` (bisection)."""
    lo, hi = 0.0, 50.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if step_response(mid) < fraction else (lo, mid)
    return 0.5 * (lo + hi)


def simulate(ctrl: AxisController, target: float, duration_s: float, inertia: float, viscous: float,
             x0: float = 0.0, encoder: EncoderPLL | None = None):
    """Rigid rotor (J kg m^2, viscous Nm s/rad) under the held shaft torque; semi-implicit Euler like PyBullet.

    Returns the lists of positions (turns), velocities (turns/s) and commands (Nm) per step.
    """
    j_turn = 2.0 * math.pi * inertia   # Nm per (turn/s^2)
    b_turn = 2.0 * math.pi * viscous   # Nm per (turn/s)
    x, v = x0, 0.0
    ctrl.reset(x)
    if encoder is not None:
        encoder.reset(x)
    ctrl.set_input_pos(target)
    xs, vs, cmds = [], [], []
    for _ in range(round(duration_s / ctrl.dt)):
        pos_est, vel_est = encoder.update(x) if encoder is not None else (x, v)
        cmd = ctrl.update(pos_est, vel_est)
        tau = ctrl.shaft_torque(v)
        v += ctrl.dt * (tau - b_turn * v) / j_turn
        x += ctrl.dt * v
        xs.append(x)
        vs.append(v)
        cmds.append(cmd)
    return xs, vs, cmds


# --- configuration ------------------------------------------------------------------------------------------
def test_defaults_are_the_authors_armed_board():
    cfg = AxisConfig()
    assert (cfg.control_mode, cfg.input_mode, cfg.motor_type) == ("POSITION", "POS_FILTER", "GIMBAL")
    assert (cfg.pos_gain, cfg.vel_gain, cfg.vel_limit, cfg.input_filter_bandwidth) == (20.0, 1.0, 2.0, 2.0)
    assert cfg.vel_integrator_gain == pytest.approx(0.3333, abs=1e-4)
    assert cfg.enable_vel_limit and cfg.enable_current_mode_vel_limit and cfg.enable_overspeed_error
    # max_available_torque = Kt * min(current_lim [V], 0.98 vbus / sqrt 3) = 0.04 * 10
    assert cfg.max_torque_nm == pytest.approx(0.4)
    assert AxisConfig(vbus_voltage=12.0).max_torque_nm == pytest.approx(0.04 * 0.98 * 12.0 / math.sqrt(3))
    assert AxisConfig(torque_limit_nm=0.1).max_torque_nm == 0.1
    assert AxisConfig(torque_lim=0.2).max_torque_nm == 0.2


def test_enum_values_and_names_are_accepted():
    cfg = AxisConfig(control_mode=3, input_mode=1, motor_type=2)
    assert (cfg.control_mode, cfg.input_mode, cfg.motor_type) == ("POSITION", "PASSTHROUGH", "GIMBAL")
    assert AxisConfig(input_mode="INPUT_MODE_POS_FILTER").input_mode == "POS_FILTER"
    with pytest.raises(ValueError, match="input_mode"):
        AxisConfig(input_mode=5)
    with pytest.raises(ValueError, match="control_mode"):
        AxisConfig(control_mode="VOLTAGE")


def test_config_is_copied_per_axis():
    cfg = AxisConfig()
    a, b = AxisController(cfg, DT), AxisController(cfg, DT)
    a.set_gains(pos_gain=150.0, vel_gain=0.5, vel_integrator_gain=0.0)
    assert (a.config.pos_gain, a.config.vel_gain, a.config.vel_integrator_gain) == (150.0, 0.5, 0.0)
    assert (b.config.pos_gain, cfg.pos_gain) == (20.0, 20.0)


# --- input filter -------------------------------------------------------------------------------------------
def test_filter_gains_follow_update_filter_gains():
    ctrl = AxisController(AxisConfig(input_filter_bandwidth=50.0), DT)
    assert ctrl.substeps == 8  # 1 kHz calls, 8 kHz firmware ticks
    assert (ctrl.input_filter_ki, ctrl.input_filter_kp) == pytest.approx((100.0, 2500.0))
    ctrl.set_bandwidth(5000.0)  # clamped at 0.25 * 8000
    assert ctrl.filter_bandwidth == pytest.approx(2000.0)
    slow = AxisController(AxisConfig(input_filter_bandwidth=500.0, control_rate_hz=1000.0), DT)
    assert slow.substeps == 1 and slow.filter_bandwidth == pytest.approx(250.0)  # 0.25 / dt at 1 kHz


@pytest.mark.parametrize("bw", [2.0, 20.0, 100.0, 500.0])
def test_pos_filter_step_is_critically_damped(bw):
    step = 0.1
    ctrl = AxisController(AxisConfig(input_filter_bandwidth=bw), DT)
    ctrl.reset(0.0)
    ctrl.set_input_pos(step)
    n = round(10.0 / bw / DT) + 1
    ts, ps, vs = [], [], []
    for k in range(1, n + 1):
        ctrl.update(ctrl.pos_setpoint, 0.0)
        ts.append(k * DT)
        ps.append(ctrl.pos_setpoint)
        vs.append(ctrl.vel_setpoint)
    # Against the analytic solution at several times. The firmware's filter is a semi-implicit Euler recurrence
    # at 8 kHz, which lags the ideal continuous filter by about 0.31 * bw * 125 us of the step: 0.08 % at
    # bw 20, 2 % at bw 500 (its discrete poles are real and split around -bw). The model keeps that recurrence.
    tol_pos = step * max(1e-4, 0.4 * bw / 8000.0)
    tol_vel = step * bw * max(1e-4, 0.25 * bw / 8000.0)
    for wt in (0.5, 1.0, 2.0, 3.0, 5.0, 8.0):
        k = round(wt / bw / DT) - 1
        assert ps[k] == pytest.approx(step * step_response(bw * ts[k]), abs=tol_pos), f"w t = {wt}"
        v_exact = step * bw * bw * ts[k] * math.exp(-bw * ts[k])
        assert vs[k] == pytest.approx(v_exact, abs=tol_vel), f"w t = {wt}"
    # Monotonic, no overshoot (the discrete filter's poles are real and positive).
    assert all(b >= a for a, b in zip(ps, ps[1:], strict=False))
    assert max(ps) <= step
    assert min(vs) >= 0.0
    # 63 % and 95 % timings: w t = 2.146 and 4.744 for a double pole at -bw.
    for fraction, wt in ((1 - math.exp(-1), 2.146), (0.95, 4.744)):
        assert crossing(fraction) == pytest.approx(wt, abs=1e-3)
        t_cross = next(t for t, p in zip(ts, ps, strict=True) if p >= fraction * step)
        assert t_cross == pytest.approx(wt / bw, abs=DT + 0.02 * wt / bw)


def test_substeps_reproduce_the_firmware_ticks_exactly():
    """One 1 ms call = eight 125 us firmware ticks of the input filter (plant-independent)."""
    cfg = AxisConfig(input_filter_bandwidth=300.0)
    coarse, fine = AxisController(cfg, DT), AxisController(cfg, 1.0 / 8000.0)
    for c in (coarse, fine):
        c.reset(0.0)
        c.set_input_pos(0.3)
    for _ in range(30):
        coarse.update(0.0, 0.0)
        for _ in range(8):
            fine.update(0.0, 0.0)
        assert (coarse.pos_setpoint, coarse.vel_setpoint) == pytest.approx((fine.pos_setpoint, fine.vel_setpoint),
                                                                           rel=1e-12, abs=1e-15)


def test_passthrough_gives_the_set_point_at_once():
    ctrl = AxisController(AxisConfig(input_mode="PASSTHROUGH"), DT)
    ctrl.reset(0.2)
    assert ctrl.pos_setpoint == 0.2 and ctrl.input_pos == 0.2  # arming holds the current position
    ctrl.set_input_pos(0.35)
    ctrl.set_input_vel(0.1)
    ctrl.set_input_torque(0.01)
    ctrl.update(0.2, 0.0)
    assert (ctrl.pos_setpoint, ctrl.vel_setpoint, ctrl.torque_setpoint) == (0.35, 0.1, 0.01)


def test_bandwidth_change_mid_move_is_continuous():
    ctrl = AxisController(AxisConfig(input_filter_bandwidth=5.0), DT)
    ctrl.reset(0.0)
    ctrl.set_input_pos(0.2)
    prev_p, prev_v, max_dp = 0.0, 0.0, 0.0
    for _ in range(200):  # 0.2 s at bw 5: mid-move
        ctrl.update(ctrl.pos_setpoint, 0.0)
        max_dp = max(max_dp, ctrl.pos_setpoint - prev_p)
        prev_p, prev_v = ctrl.pos_setpoint, ctrl.vel_setpoint
    assert 0.02 < prev_p < 0.18
    ctrl.set_bandwidth(200.0)
    assert (ctrl.pos_setpoint, ctrl.vel_setpoint) == (prev_p, prev_v)  # state untouched by the gain change
    ctrl.update(ctrl.pos_setpoint, 0.0)
    # One period later: position moved by at most (v + a_max dt) dt, velocity by at most a_max dt.
    a_max = ctrl.input_filter_kp * (0.2 - prev_p) + ctrl.input_filter_ki * abs(prev_v)
    assert abs(ctrl.vel_setpoint - prev_v) <= a_max * DT
    assert abs(ctrl.pos_setpoint - prev_p) <= (abs(prev_v) + a_max * DT) * DT
    ps = [ctrl.pos_setpoint]
    for _ in range(100):
        ctrl.update(ctrl.pos_setpoint, 0.0)
        ps.append(ctrl.pos_setpoint)
    assert all(b >= a for a, b in zip(ps, ps[1:], strict=False)) and max(ps) <= 0.2
    assert ps[-1] == pytest.approx(0.2, abs=1e-4)


# --- cascade ------------------------------------------------------------------------------------------------
def test_torque_law_single_step_hand_computed():
    cfg = AxisConfig(input_mode="PASSTHROUGH", pos_gain=20.0, vel_gain=1.0, vel_integrator_gain=0.3333)
    ctrl = AxisController(cfg, DT)
    ctrl.reset(0.0)
    ctrl.set_input_pos(0.01)
    ctrl.set_input_vel(0.02)
    # vel_des = 0.02 + 20 * (0.01 - 0.0) = 0.22; v_err = 0.22 - 0.05 = 0.17; integrator still 0.
    assert ctrl.update(0.0, 0.05) == pytest.approx(0.17, abs=1e-12)
    assert ctrl.vel_des == pytest.approx(0.22)
    assert ctrl.vel_integrator_torque == pytest.approx(0.3333 * DT * 0.17)
    # Next tick: the integrator's previous value is added before limiting.
    assert ctrl.update(0.001, 0.05) == pytest.approx(1.0 * (0.02 + 20 * 0.009 - 0.05) + 0.3333 * DT * 0.17)


def test_pos_filter_single_firmware_tick_hand_computed():
    h = 1.0 / 8000.0
    ctrl = AxisController(AxisConfig(input_filter_bandwidth=100.0, pos_gain=50.0), h)
    assert ctrl.substeps == 1
    ctrl.reset(0.0)
    ctrl.set_input_pos(0.1)
    torque = ctrl.update(0.0, 0.01)
    accel = 100.0**2 * 0.1           # kp * delta_pos (vel_setpoint 0)
    vel_sp = h * accel               # vel_setpoint += dt * accel
    pos_sp = h * vel_sp              # pos_setpoint += dt * vel_setpoint
    assert (ctrl.vel_setpoint, ctrl.pos_setpoint) == pytest.approx((vel_sp, pos_sp))
    assert ctrl.torque_setpoint == 0.0  # inertia 0: no acceleration feed-forward
    assert torque == pytest.approx(1.0 * (vel_sp + 50.0 * pos_sp - 0.01))


def test_vel_limit_clamps_the_velocity_demand():
    ctrl = AxisController(AxisConfig(input_mode="PASSTHROUGH", pos_gain=100.0), DT)
    ctrl.reset(0.0)
    ctrl.set_input_pos(0.5)                       # 100 * 0.5 = 50 turn/s demanded
    assert ctrl.update(0.0, 1.8) == pytest.approx(1.0 * (2.0 - 1.8))
    assert ctrl.vel_des == 2.0
    ctrl.set_input_pos(-0.5)
    ctrl.update(0.0, 0.0)
    assert ctrl.vel_des == -2.0
    free = AxisController(AxisConfig(input_mode="PASSTHROUGH", pos_gain=100.0, enable_vel_limit=False,
                                     torque_limit_nm=1e3), DT)
    free.reset(0.0)
    free.set_input_pos(0.01)
    assert free.update(0.0, 0.0) == pytest.approx(1.0) and free.vel_des == pytest.approx(1.0)


def test_current_mode_vel_limit_acts_in_torque_mode_only():
    torque_mode = AxisController(AxisConfig(control_mode="TORQUE", input_mode="PASSTHROUGH"), DT)
    torque_mode.reset(0.0)
    torque_mode.set_input_torque(0.3)
    assert torque_mode.update(0.0, 1.9) == pytest.approx((2.0 - 1.9) * 1.0)  # limitVel
    assert torque_mode.update(0.0, 0.0) == pytest.approx(0.3)
    assert torque_mode.vel_integrator_torque == 0.0
    # Position mode: the limiter is bypassed (control_mode >= VELOCITY in controller.cpp).
    pos_mode = AxisController(AxisConfig(input_mode="PASSTHROUGH"), DT)
    pos_mode.reset(0.0)
    pos_mode.set_input_pos(0.5)        # vel_des clamped to 2
    pos_mode.set_input_torque(0.25)
    assert pos_mode.update(0.0, 1.9) == pytest.approx(0.25 + 1.0 * (2.0 - 1.9))  # limitVel would give 0.1


def test_torque_limit_saturates_and_the_integrator_does_not_wind_up():
    cfg = AxisConfig(input_mode="PASSTHROUGH")
    ctrl = AxisController(cfg, DT)
    ctrl.reset(0.0)
    ctrl.set_input_pos(0.01)  # blocked rotor, 0.01 turn short: P torque 1.0 * 20 * 0.01 = 0.2 Nm
    torques, integ = [], []
    for _ in range(8000):     # 8 s: unsaturated wind-up for ~3 s, then at the limit
        torques.append(ctrl.update(0.0, 0.0))
        integ.append(ctrl.vel_integrator_torque)
    t_lim = cfg.max_torque_nm
    assert max(torques) == pytest.approx(t_lim)
    assert max(abs(t) for t in torques) <= t_lim
    # The integrator freezes and decays whenever the output is limited, so it stops near Tlim - P = 0.2 Nm.
    assert max(integ) <= t_lim - 0.2 + cfg.vel_integrator_gain * DT * 0.2 + 1e-12
    # At the limit it saws between 0.2 and 0.2 * 0.99**8 (one saturated 1 ms call decays it by 8 ticks).
    assert min(integ[-1000:]) >= 0.2 * 0.99**8 - 1e-9 and max(integ[-1000:]) == pytest.approx(0.2, abs=1e-4)
    # Saturated by a large error: decays by 0.99 per firmware tick (8 per 1 ms call), no growth.
    ctrl.set_input_pos(0.5)
    i0 = ctrl.vel_integrator_torque
    for k in range(1, 51):
        assert ctrl.update(0.0, 0.0) == pytest.approx(t_lim)
        assert ctrl.vel_integrator_torque == pytest.approx(i0 * 0.99 ** (8 * k))
    # Same in the other direction.
    ctrl.set_input_pos(-0.5)
    for _ in range(50):
        assert ctrl.update(0.0, 0.0) == pytest.approx(-t_lim)
    assert 0.0 < ctrl.vel_integrator_torque < i0


def test_overspeed_trips_and_the_axis_goes_idle():
    ctrl = AxisController(AxisConfig(), DT)
    ctrl.reset(0.0)
    assert ctrl.update(0.0, 2.39) != 0.0 and ctrl.error == 0
    assert ctrl.update(0.0, 2.41) == 0.0       # > vel_limit_tolerance * vel_limit = 2.4 turn/s
    assert ctrl.error == CONTROLLER_ERROR_OVERSPEED
    assert ctrl.update(0.0, 0.0) == 0.0        # stays idle until re-armed
    ctrl.reset(0.0)
    assert ctrl.error == 0
    no_check = AxisController(AxisConfig(enable_overspeed_error=False), DT)
    no_check.update(0.0, 10.0)
    assert no_check.error == 0


# --- closed loop ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("pos_gain", [0.0, 5.0, 20.0, 100.0, 300.0])
@pytest.mark.parametrize(("inertia", "resistance"), [(2e-5, 10.0), (1e-4, None), (2e-4, None)])
def test_closed_loop_converges_at_the_physics_rate(pos_gain, inertia, resistance):
    """1 kHz, vel_gain 1: a bare rotor behind the gimbal voltage model (R = 10 ohm assumed, torque scale 0.1,
    k = 0.8), and heavier rotors with the ideal model (scale 1; k = 1.6, ringing but stable, and k = 0.8)."""
    cfg = AxisConfig(pos_gain=pos_gain, vel_gain=1.0, input_filter_bandwidth=50.0, phase_resistance_ohm=resistance)
    ctrl = AxisController(cfg, DT)
    assert velocity_loop_sample_factor(1.0, inertia, DT, ctrl.shaft_torque_scale()) < 2.0
    target = 0.05
    duration = 25.0 if pos_gain == 0.0 else 2.0  # pos_gain 0: only the integrator, tau = vel_gain / ki = 3 s
    xs, vs, cmds = simulate(ctrl, target, duration, inertia, viscous=1e-4)
    assert ctrl.error == 0
    assert all(math.isfinite(x) for x in xs)
    assert max(abs(v) for v in vs) < 2.4
    assert max(xs) < target * 1.5                                  # bounded overshoot
    assert abs(xs[-1] - target) < 2e-4
    tail = round(0.2 / DT)
    assert max(abs(x - target) for x in xs[-tail:]) < 5e-4        # settled, no limit cycle
    assert max(abs(c) for c in cmds[-tail:]) < cfg.max_torque_nm   # not chattering on the limit


@pytest.mark.parametrize("pos_gain", [20.0, 300.0])
def test_closed_loop_with_the_encoder_pll(pos_gain):
    """Estimates from the 16384-count PLL (bandwidth 1000 rad/s at 8 kHz): settles to within a few counts."""
    cfg = AxisConfig(pos_gain=pos_gain, input_filter_bandwidth=50.0, phase_resistance_ohm=10.0)
    ctrl = AxisController(cfg, DT)
    xs, _, cmds = simulate(ctrl, 0.05, 1.0, 2e-5, viscous=1e-4, encoder=EncoderPLL(DT))
    assert ctrl.error == 0
    count = 1.0 / 16384
    assert max(abs(x - 0.05) for x in xs[-200:]) < 5 * count  # quantisation dither only
    assert max(abs(c) for c in cmds[-200:]) < cfg.max_torque_nm


def test_sampling_limit_of_the_velocity_loop():
    """What the 1 kHz rate changes: ideal torque on a 2e-5 kg m^2 rotor, k = 8 > 2 at 1 kHz, k = 1 at 8 kHz."""
    assert velocity_loop_sample_factor(1.0, 2e-5, DT) == pytest.approx(7.96, abs=0.01)
    slow = AxisController(AxisConfig(input_filter_bandwidth=50.0, enable_overspeed_error=False), DT)
    xs, _, cmds = simulate(slow, 0.05, 0.5, 2e-5, viscous=1e-4)
    tail = cmds[-100:]
    assert max(abs(c) for c in tail) == pytest.approx(0.4)         # bang-bang on the torque limit
    assert max(abs(x - 0.05) for x in xs[-100:]) > 1e-3
    fast = AxisController(AxisConfig(input_filter_bandwidth=50.0), 1.0 / 8000.0)
    xs, _, _ = simulate(fast, 0.05, 0.5, 2e-5, viscous=1e-4)
    assert fast.error == 0 and abs(xs[-1] - 0.05) < 2e-4


# --- motor and encoder --------------------------------------------------------------------------------------
def test_gimbal_voltage_model():
    assert torque_from_voltage_limit(10.0, 0.04, 10.0) == pytest.approx(0.04)
    kw = {"board_torque_constant": 0.04, "motor_torque_constant": 0.08, "phase_resistance_ohm": 8.0}
    # At standstill: V = 0.2 / 0.04 = 5 V, I = 5 / 8 A, torque = 0.08 * 5 / 8.
    assert gimbal_shaft_torque(0.2, 0.0, **kw) == pytest.approx(0.05)
    assert gimbal_shaft_torque(1.0, 0.0, voltage_lim_v=10.0, **kw) == pytest.approx(0.08 * 10.0 / 8.0)
    moving = gimbal_shaft_torque(0.2, 1.0, **kw)  # back-EMF (2/3) Kt omega opposes the motion
    assert moving == pytest.approx(0.08 * (5.0 - (2 / 3) * 0.08 * 2 * math.pi) / 8.0)
    ctrl = AxisController(AxisConfig(phase_resistance_ohm=10.0), DT)
    assert ctrl.shaft_torque_scale() == pytest.approx(0.1)
    assert ctrl.shaft_torque(0.0, 0.4) == pytest.approx(torque_from_voltage_limit(10.0, 0.04, 10.0))
    assert AxisController(AxisConfig(), DT).shaft_torque(3.0, 0.3) == 0.3  # ideal model: identity


def test_encoder_pll_tracks_and_snaps_to_zero():
    enc = EncoderPLL(DT, bandwidth=1000.0, cpr=16384)
    enc.reset(0.1)
    for _ in range(20):
        pos, vel = enc.update(0.1)
    assert vel == 0.0 and pos == pytest.approx(0.1, abs=1.0 / 16384)
    x = 0.1
    for _ in range(50):  # 1 turn/s ramp
        x += DT
        pos, vel = enc.update(x)
    assert vel == pytest.approx(1.0, rel=0.02)
    assert pos == pytest.approx(x, abs=3.0 / 16384)
    with pytest.raises(ValueError, match="UNSTABLE_GAIN"):
        EncoderPLL(DT, bandwidth=1000.0, control_rate_hz=1000.0)  # dt * 2 bw = 2 >= 1


def test_an_idle_axis_gives_no_torque_and_no_overspeed_then_rearms_where_it_is():
    """requested_state IDLE (the driver's disarm): PWM off, so no torque, no back-EMF braking, no overspeed fault;
    back to closed loop it holds where the axis then is (the authors' fragile option re-arms at the collision)."""
    cfg = AxisConfig(phase_resistance_ohm=15.0, motor_torque_constant=0.318)
    ax = AxisController(cfg, 1e-3)
    ax.reset(0.0)
    ax.set_input_pos(0.0)
    ax.update(0.0, 0.0)
    assert ax.shaft_torque(3.0) != 0.0  # armed at rest with a speed: back-EMF braking
    ax.set_idle(True, 0.0)
    assert ax.update(0.05, 3.0) == 0.0 and ax.error == 0  # past 2.4 turn/s: no fault while idle
    assert ax.shaft_torque(3.0) == 0.0
    ax.set_idle(False, 0.25)
    assert ax.pos_setpoint == 0.25 and ax.error == 0
    ax.set_input_pos(0.25)
    assert ax.update(0.25, 0.0) == pytest.approx(0.0, abs=1e-12)
