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
