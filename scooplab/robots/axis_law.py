"""The ODrive 0.5 axis law as compiled kernels on flat float64 arrays: one axis's cascade (`axis_update`), its encoder
PLL (`pll_update`), its gimbal shaft torque (`shaft_torque`), and all the hand's axes in one call per physics step:
once per step on the step's state (`axes_step`), or at the board's tick rate on a predicted shaft (`axes_step_board`).

This is the only implementation of the law: `odrive_axis.AxisController` and `encoder_pll.EncoderPLL` keep their
state and configuration in these arrays and call these kernels; their docstrings give the firmware sources and
the units (turns, turns/s, Nm, rad/s). Each kernel does the firmware's floating-point operations in the order the
plain-Python model did them, so compiled (`scooplab.robots.jit`) and interpreted runs agree bit for bit (the golden
logs replay).

Array layouts (indices below): an axis's state ``x`` (`X_*`), its configuration ``c`` (`C_*`, packed by
`AxisController.pack_config` from its `AxisConfig`), a PLL's state ``e`` (`E_*`) and configuration ``ec`` (`EC_*`).
"""

from __future__ import annotations

import math

import numpy as np

from scooplab.robots.jit import jit

# axis state x
X_POS_SP, X_VEL_SP, X_TORQUE_SP, X_VEL_INT = 0, 1, 2, 3        # set points (turns, turns/s, Nm), integrator (Nm)
X_INPUT_POS, X_INPUT_VEL, X_INPUT_TORQUE = 4, 5, 6              # the driver's writes
X_VEL_DES, X_TORQUE_OUT, X_LIMITED, X_ERROR, X_IDLE = 7, 8, 9, 10, 11
N_X = 12
# axis configuration c
(C_INPUT_MODE, C_RANK, C_SUBSTEPS, C_H, C_DT, C_FILTER_KP, C_FILTER_KI, C_INERTIA, C_POS_GAIN, C_VEL_GAIN,
 C_VEL_INT_GAIN, C_VEL_LIMIT, C_ENABLE_VEL_LIMIT, C_ENABLE_CM_VEL_LIMIT, C_ENABLE_OVERSPEED, C_VEL_LIMIT_TOL,
 C_MAX_TORQUE, C_VEL_INT_LIMIT, C_DECAY, C_GIMBAL_MODEL, C_BOARD_KT, C_MOTOR_KT, C_RESISTANCE,
 C_VOLTAGE_LIM) = range(24)
N_C = 24
INPUT_MODE_CODES = {"INACTIVE": 0.0, "PASSTHROUGH": 1.0, "POS_FILTER": 3.0}
RANK_VELOCITY, RANK_POSITION = 2.0, 3.0
ERROR_OVERSPEED, ERROR_INVALID_INPUT_MODE = 0x01, 0x02  # odrive-interface.yaml, ODrive.Controller.error
# PLL state e and configuration ec
E_LAST_TRUE, E_POS_COUNTS, E_VEL_COUNTS = 0, 1, 2
N_E = 3
EC_SUBSTEPS, EC_H, EC_CPR, EC_HKP, EC_HKI, EC_SNAP = range(6)
N_EC = 6
# DDHHand's per-axis calibration row: motor direction, link offset (deg), turns offset
CAL_DIR, CAL_LINK_OFFSET_DEG, CAL_TURNS_OFFSET = 0, 1, 2
# `axes_step_board`'s per-axis shaft predictor: the joint speed (rad/s) and joint torque (Nm) of the last physics
# step, the shaft's own inertia (kg m^2), and whether the first two are set yet
P_QD_PREV, P_TAU_PREV, P_INERTIA, P_PRIMED = range(4)
N_P = 4

_DEG_TO_RAD = math.pi / 180.0  # CPython's math.degrees is x / (pi / 180): the same division, not x * (180 / pi)
_TWO_PI = 2.0 * math.pi


@jit
def axis_update(x, c, pos_estimate, vel_estimate):
    """``Controller::update`` for one axis: advance ``x`` by ``c[C_DT]`` s; return the torque command, Nm.

    Idle or in error: 0. Otherwise the input filter (sub-stepped), position and velocity loops, limits and
    integrator of `odrive_axis` (its module docstring), on the estimates given (turns, turns/s).
    """
    if x[X_ERROR] != 0.0 or x[X_IDLE] != 0.0:
        x[X_TORQUE_OUT] = 0.0
        return 0.0
    mode = c[C_INPUT_MODE]
    if mode == 1.0:  # PASSTHROUGH
        x[X_POS_SP] = x[X_INPUT_POS]
        x[X_VEL_SP] = x[X_INPUT_VEL]
        x[X_TORQUE_SP] = x[X_INPUT_TORQUE]
    elif mode == 3.0:  # POS_FILTER
        kp, ki, h = c[C_FILTER_KP], c[C_FILTER_KI], c[C_H]
        pos, vel, accel = x[X_POS_SP], x[X_VEL_SP], 0.0
        input_pos, input_vel = x[X_INPUT_POS], x[X_INPUT_VEL]
        for _ in range(int(c[C_SUBSTEPS])):
            accel = kp * (input_pos - pos) + ki * (input_vel - vel)
            vel += h * accel
            pos += h * vel
        x[X_POS_SP], x[X_VEL_SP] = pos, vel
        x[X_TORQUE_SP] = accel * c[C_INERTIA]
    elif mode != 0.0:
        x[X_ERROR] = float(int(x[X_ERROR]) | ERROR_INVALID_INPUT_MODE)
        x[X_TORQUE_OUT] = 0.0
        return 0.0

    rank = c[C_RANK]
    vel_des = x[X_VEL_SP]
    if rank >= RANK_POSITION:
        vel_des += c[C_POS_GAIN] * (x[X_POS_SP] - pos_estimate)
    vel_limit = c[C_VEL_LIMIT]
    if c[C_ENABLE_VEL_LIMIT] != 0.0:
        vel_des = min(max(vel_des, -vel_limit), vel_limit)
    x[X_VEL_DES] = vel_des
    if c[C_ENABLE_OVERSPEED] != 0.0 and abs(vel_estimate) > c[C_VEL_LIMIT_TOL] * vel_limit:
        x[X_ERROR] = float(int(x[X_ERROR]) | ERROR_OVERSPEED)
        x[X_TORQUE_OUT] = 0.0
        return 0.0

    torque = x[X_TORQUE_SP]
    v_err = 0.0
    if rank >= RANK_VELOCITY:
        v_err = vel_des - vel_estimate
        torque += c[C_VEL_GAIN] * v_err + x[X_VEL_INT]
    if rank < RANK_VELOCITY and c[C_ENABLE_CM_VEL_LIMIT] != 0.0:
        t_max = (vel_limit - vel_estimate) * c[C_VEL_GAIN]
        t_min = (-vel_limit - vel_estimate) * c[C_VEL_GAIN]
        torque = min(max(torque, t_min), t_max)
    t_lim = c[C_MAX_TORQUE]
    limited = abs(torque) > t_lim
    if limited:
        torque = math.copysign(t_lim, torque)
    x[X_LIMITED] = 1.0 if limited else 0.0
    if rank < RANK_VELOCITY:
        x[X_VEL_INT] = 0.0
    elif limited:
        x[X_VEL_INT] *= c[C_DECAY]
    else:
        x[X_VEL_INT] += c[C_VEL_INT_GAIN] * c[C_DT] * v_err
    lim = c[C_VEL_INT_LIMIT]
    x[X_VEL_INT] = min(max(x[X_VEL_INT], -lim), lim)
    x[X_TORQUE_OUT] = torque
    return torque


@jit
def gimbal_torque(torque_cmd, vel_turns_s, board_kt, motor_kt, resistance, voltage_lim, back_emf):
    """Shaft torque, Nm, of a gimbal-mode axis (`gimbal_motor.gimbal_shaft_torque` documents the model)."""
    v_q = min(max(torque_cmd / board_kt, -voltage_lim), voltage_lim)
    v_bemf = (2.0 / 3.0) * motor_kt * vel_turns_s * 2.0 * math.pi if back_emf else 0.0
    return motor_kt * (v_q - v_bemf) / resistance


@jit
def shaft_torque(c, vel_turns_s, torque_cmd):
    """Shaft torque, Nm, from the command `torque_cmd` at `vel_turns_s`: the command itself, or the gimbal voltage
    model when ``c[C_GIMBAL_MODEL]``."""
    if c[C_GIMBAL_MODEL] == 0.0:
        return torque_cmd
    return gimbal_torque(torque_cmd, vel_turns_s, c[C_BOARD_KT], c[C_MOTOR_KT], c[C_RESISTANCE], c[C_VOLTAGE_LIM],
                         True)


@jit
def pll_update(e, ec, pos_turns):
    """``Encoder::update`` over one period: interpolate the true position (turns) over the ticks, quantise, run
    the PLL (`encoder_pll.EncoderPLL`); update ``e``."""
    n = int(ec[EC_SUBSTEPS])
    h, cpr, hkp, hki, snap = ec[EC_H], ec[EC_CPR], ec[EC_HKP], ec[EC_HKI], ec[EC_SNAP]
    start, end = e[E_LAST_TRUE], pos_turns
    span = end - start
    pos, vel = e[E_POS_COUNTS], e[E_VEL_COUNTS]
    for i in range(1, n + 1):
        count = math.floor((start + span * i / n) * cpr)
        pos += h * vel
        delta = count - math.floor(pos)
        pos += hkp * delta
        vel += hki * delta
        if abs(vel) < snap:
            vel = 0.0
    e[E_POS_COUNTS], e[E_VEL_COUNTS], e[E_LAST_TRUE] = pos, vel, end


@jit
def _turns(cal_row, q_rad):
    """Encoder turns of a motor joint at `q_rad`: dir (deg - link offset) / 360 + turns offset."""
    return cal_row[CAL_DIR] * (q_rad / _DEG_TO_RAD - cal_row[CAL_LINK_OFFSET_DEG]) / 360.0 + cal_row[CAL_TURNS_OFFSET]


@jit
def _axis_tick(x, c, e, ec, use_pll, turns, vel):
    """One axis over one update: the encoder (PLL or exact), the cascade; returns the shaft torque, Nm."""
    if use_pll:
        pll_update(e, ec, turns)
        cpr = ec[EC_CPR]
        axis_update(x, c, e[E_POS_COUNTS] / cpr, e[E_VEL_COUNTS] / cpr)
    else:
        axis_update(x, c, turns, vel)
    if x[X_IDLE] == 0.0 and x[X_ERROR] == 0.0:  # idle or in error: the PWM is off
        return shaft_torque(c, vel, x[X_TORQUE_OUT])
    return 0.0


@jit
def axes_step(q_rad, qd_rad_s, cal, x, c, e, ec, use_pll, tau_shaft, tau_joint):
    """All axes of a hand for one physics step, in one call.

    Args:
        q_rad, qd_rad_s: each motor joint's angle (rad) and speed (rad/s), the simulator's.
        cal: per axis (`CAL_*`) the direction, link offset (deg) and turns offset: turns = dir (deg - offset) /
            360 + turns offset (``scooplab.robots.ddh``).
        x, c: per axis (rows) the state and configuration; e, ec: per axis the PLL's, read when `use_pll`.
        tau_shaft, tau_joint: out: per axis the shaft torque (Nm, motor direction) and the joint torque (Nm).
    """
    for i in range(q_rad.shape[0]):
        d = cal[i, CAL_DIR]
        tau = _axis_tick(x[i], c[i], e[i], ec[i], use_pll, _turns(cal[i], q_rad[i]), d * qd_rad_s[i] / _TWO_PI)
        tau_shaft[i] = tau
        tau_joint[i] = d * tau


@jit
def axes_step_board(q_rad, qd_rad_s, dt, n, cal, x, c, e, ec, use_pll, pred, tau_shaft, tau_joint):
    """All axes of a hand over one physics step of `dt` s as the board runs them: `n` ticks of dt / n s (the ODrive's
    8 kHz), each reading the encoder, running the cascade and setting the torque; the simulator then applies each
    axis's mean joint torque over the step (the same impulse).

    Within the step the simulator's shaft is not known, so each tick reads a predicted one: the shaft's own rigid
    inertia ``pred[i, P_INERTIA]`` (the rotor and the proximal link about the motor axis: a lower bound of what the
    mechanism presents, so a torque change is never under-predicted) under the tick's torque less the rest of the
    mechanism's torque, held at what the last step showed: rest = tau_prev - J (qd - qd_prev) / dt (contacts, the
    linkage, gravity). Tick 0 reads the simulator's state. x, c, e, ec are configured for one tick (dt / n);
    otherwise as `axes_step`, whose arguments these are, plus ``pred`` (`P_*`, updated).
    """
    h = dt / n
    for i in range(q_rad.shape[0]):
        d = cal[i, CAL_DIR]
        xi, ci, pi = x[i], c[i], pred[i]
        inertia = pi[P_INERTIA]
        rest = 0.0
        if pi[P_PRIMED] != 0.0:
            rest = pi[P_TAU_PREV] - inertia * (qd_rad_s[i] - pi[P_QD_PREV]) / dt
        qk, wk = q_rad[i], qd_rad_s[i]
        sum_shaft = 0.0
        for _ in range(n):
            tau = _axis_tick(xi, ci, e[i], ec[i], use_pll, _turns(cal[i], qk), d * wk / _TWO_PI)
            sum_shaft += tau
            wk += (d * tau - rest) / inertia * h  # semi-implicit Euler, as the simulator integrates
            qk += wk * h
        tau_shaft[i] = sum_shaft / n
        tau_joint[i] = d * tau_shaft[i]
        pi[P_QD_PREV], pi[P_TAU_PREV], pi[P_PRIMED] = qd_rad_s[i], tau_joint[i], 1.0


_warm = False


def warm() -> None:
    """Load the compiled kernels now (from numba's cache, or compiling them once), with the argument types they are
    called with: a real-time loop (the rig's emulator answers within ~100 ms) must not stall on a first call.
    Idempotent; `AxisController` calls it when it is made."""
    global _warm
    if _warm:
        return
    x, c, e, ec = new_rows(1, N_X), new_rows(1, N_C), new_rows(1, N_E), new_rows(1, N_EC)
    c[0, C_SUBSTEPS] = ec[0, EC_SUBSTEPS] = ec[0, EC_CPR] = 1.0
    c[0, C_BOARD_KT] = c[0, C_RESISTANCE] = 1.0
    axis_update(x[0], c[0], 0.0, 0.0)
    shaft_torque(c[0], 0.0, 0.0)
    pll_update(e[0], ec[0], 0.0)
    gimbal_torque(0.0, 0.0, 1.0, 1.0, 1.0, 1.0, True)
    one = np.zeros(1)
    axes_step(one, one, new_rows(1, 3), x, c, e, ec, True, np.zeros(1), np.zeros(1))
    pred = new_rows(1, N_P)
    pred[0, P_INERTIA] = 1.0
    axes_step_board(one, one, 1.0, 1, new_rows(1, 3), x, c, e, ec, True, pred, np.zeros(1), np.zeros(1))
    _warm = True


def new_rows(n: int, width: int) -> np.ndarray:
    """Zeroed rows for `n` axes (state or configuration of `width` values)."""
    return np.zeros((n, width), dtype=np.float64)
