"""The ODrive axis law (scooplab.robots.axis_law) is compiled, and the hand's one-call step is the per-axis path bit
for bit. That the compiled law is the former plain-Python one bit for bit is what tests/test_golden.py shows: the
golden logs were written before it was compiled."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scooplab.robots import axis_law as L
from scooplab.robots.encoder_pll import EncoderPLL
from scooplab.robots.jit import COMPILED
from scooplab.robots.odrive_axis import AxisConfig, AxisController


def test_numba_compiles_the_law():
    """numba is a core dependency: without it the hand would run ~5x slower, silently."""
    assert COMPILED
    assert hasattr(L.axes_step, "py_func") and hasattr(L.axis_update, "py_func")


def _bank(cfg, dt, n=4):
    x, c, e, ec = L.new_rows(n, L.N_X), L.new_rows(n, L.N_C), L.new_rows(n, L.N_E), L.new_rows(n, L.N_EC)
    axes = [AxisController(cfg, dt, state=x[i], packed=c[i]) for i in range(n)]
    encs = [EncoderPLL(dt, state=e[i], packed=ec[i]) for i in range(n)]
    for a in axes:
        a.pack_config()
    return x, c, e, ec, axes, encs


@pytest.mark.parametrize("use_pll", [True, False])
@pytest.mark.parametrize("resistance", [None, 11.6])
def test_compiled_step_equals_interpreted_and_per_axis(use_pll, resistance):
    """axes_step (compiled), its Python source (calling the compiled per-axis kernels), and the four AxisController /
    EncoderPLL calls agree exactly
    over 3000 steps of a random walk that saturates the torque and trips overspeed on some axes."""
    cfg = AxisConfig(pos_gain=150.0, phase_resistance_ohm=resistance, motor_torque_constant=0.318)
    dt = 2.5e-4
    cal = np.array([[1.0, 10.0, 0.1], [-1.0, -5.0, 0.2], [1.0, 0.0, -0.3], [-1.0, 3.0, 0.0]])
    banks = [_bank(cfg, dt) for _ in range(3)]
    rng = np.random.default_rng(7)
    q, qd = np.zeros(4), np.zeros(4)
    outs = [(np.zeros(4), np.zeros(4)) for _ in banks[:2]]
    for k in range(3000):
        qd = qd + rng.normal(0.0, 0.5, 4)
        q = q + qd * dt
        if k % 100 == 0:
            for *_, axes, _ in banks:
                for i, a in enumerate(axes):
                    a.set_input_pos(0.05 * (k % 700) / 700 * (i + 1))
                    a.set_bandwidth(5.0 + k % 300)
                    a.pack_config()
        for (x, c, e, ec, *_), fn, (ts, tj) in zip(banks[:2], (L.axes_step, L.axes_step.py_func), outs[:2],
                                                          strict=True):
            fn(q, qd, cal, x, c, e, ec, use_pll, ts, tj)
        *_, axes, encs = banks[2]
        ref = []
        for i, (a, enc) in enumerate(zip(axes, encs, strict=True)):
            d, lo, off = cal[i]
            turns = d * (math.degrees(q[i]) - lo) / 360.0 + off  # as the hand did before the kernel
            vel = d * qd[i] / (2.0 * math.pi)
            a.update(*enc.update(turns)) if use_pll else a.update(turns, vel)
            ref.append(a.shaft_torque(vel))
        assert outs[0][0].tolist() == outs[1][0].tolist() == ref, k
    assert banks[0][0].tobytes() == banks[1][0].tobytes() == banks[2][0].tobytes()
    assert any(a.error for a in banks[0][4]) or any(a.limited for a in banks[0][4])


@pytest.mark.parametrize("use_pll", [True, False])
def test_board_rate_step_of_one_tick_is_the_physics_rate_step(use_pll):
    """At one board tick per physics step (8 kHz) the board-rate kernel is axes_step, bit for bit."""
    cfg = AxisConfig(pos_gain=150.0, phase_resistance_ohm=11.6, motor_torque_constant=0.318)
    dt = 1.0 / 8000.0
    cal = np.array([[1.0, 10.0, 0.1], [-1.0, -5.0, 0.2], [1.0, 0.0, -0.3], [-1.0, 3.0, 0.0]])
    (x1, c1, e1, ec1, a1, _), (x2, c2, e2, ec2, a2, _) = _bank(cfg, dt), _bank(cfg, dt)
    pred = L.new_rows(4, L.N_P)
    pred[:, L.P_INERTIA] = 6e-5
    rng = np.random.default_rng(3)
    q, qd = np.zeros(4), np.zeros(4)
    t1, j1, t2, j2 = np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4)
    for k in range(2000):
        qd = qd + rng.normal(0.0, 0.5, 4)
        q = q + qd * dt
        if k % 250 == 0:
            for axes in (a1, a2):
                for i, a in enumerate(axes):
                    a.set_input_pos(0.03 * (k % 700) / 700 * (i + 1))
                    a.pack_config()
        L.axes_step(q, qd, cal, x1, c1, e1, ec1, use_pll, t1, j1)
        L.axes_step_board(q, qd, dt, 1, cal, x2, c2, e2, ec2, use_pll, pred, t2, j2)
        assert t1.tolist() == t2.tolist() and j1.tolist() == j2.tolist(), k
    assert x1.tobytes() == x2.tobytes()


def _rotor_run(dt: float, n: int, mode: str, inertia: float, load_nm: float, use_pll: bool = False,
               steps_8khz: int = 4000):
    """One axis on a rigid rotor of `inertia` (kg m^2) against a constant `load_nm`, integrated at the physics step
    `dt` (semi-implicit Euler, as Bullet): the board at n ticks per step ("board") or once per step ("step"). Returns
    the rotor's speed at every physics step, rad/s."""
    cfg = AxisConfig(pos_gain=60.0, vel_gain=1.0, phase_resistance_ohm=11.6, motor_torque_constant=0.318)
    x, c, e, ec, (axis, *_), _ = _bank(cfg, dt / n if mode == "board" else dt, n=1)
    axis.set_input_pos(0.02)
    axis.pack_config()
    cal = np.array([[1.0, 0.0, 0.0]])
    pred = L.new_rows(1, L.N_P)
    pred[0, L.P_INERTIA] = inertia
    q, qd, ts, tj = np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1)
    out = []
    for _ in range(steps_8khz * 1 // round(dt * 8000)):
        if mode == "board":
            L.axes_step_board(q, qd, dt, n, cal, x, c, e, ec, use_pll, pred, ts, tj)
        else:
            L.axes_step(q, qd, cal, x, c, e, ec, use_pll, ts, tj)
        qd = qd + (tj - load_nm) / inertia * dt
        q = q + qd * dt
        out.append(float(qd[0]))
    return np.array(out)


def test_board_rate_loop_at_2khz_follows_the_8khz_board():
    """On a rigid rotor with a load, the board's loop at 8 kHz inside 2 kHz physics steps (the shaft predicted) tracks
    the 8 kHz reference; the loop run once per 2 kHz step does not: its k = s vel_gain dt / (2 pi J) is ~1.8 here
    (s = 0.318 / (0.04 x 11.6), J 3e-5 kg m^2, at the plausible range's end). The first 10 steps are left out: the
    predictor learns the load from the first step."""
    inertia, load = 3e-5, 0.02
    ref = _rotor_run(1 / 8000, 1, "step", inertia, load)[3::4]  # the reference's speed at the 2 kHz instants
    board = _rotor_run(1 / 2000, 4, "board", inertia, load)
    step = _rotor_run(1 / 2000, 1, "step", inertia, load)
    scale = np.max(np.abs(ref))
    err_board, err_step = (np.max(np.abs(v - ref)[10:]) / scale for v in (board, step))
    assert err_board < 0.05 and err_board < 0.2 * err_step, (err_board, err_step)
