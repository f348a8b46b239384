"""The ODrive 0.5 encoder estimator (``Encoder::update`` in Firmware/MotorControl/encoder.cpp, fw-v0.5.1):
the position/velocity a board reports from a 14-bit AS5048A, for feeding `AxisController.update` in a
simulation with the same quantisation and lag as the rig.
"""

from __future__ import annotations

import math

import numpy as np

from scooplab.robots import axis_law as L
from scooplab.robots.odrive_axis import FIRMWARE_CONTROL_RATE_HZ


class EncoderPLL:
    """The encoder's position/velocity estimator (``Encoder::update``, 0.5.1), for feeding :meth:`update`.

    Each call takes the true shaft position (turns) at the end of the period ``dt``, interpolates it linearly
    from the previous call over ``substeps`` firmware ticks, quantises it to ``cpr`` counts (AS5048A: 16384)
    and runs the firmware's PLL: predict ``pos += h * vel``; ``delta = count - floor(pos)`` (integer phase
    detector); ``pos += h * kp * delta``; ``vel += h * ki * delta``; velocity snapped to 0 when below
    ``0.5 * h * ki`` counts/s. ``kp = 2 bandwidth``, ``ki = kp^2 / 4`` (critically damped, bandwidth in rad/s).

    Args:
        dt: period between calls, s.
        bandwidth: ``encoder.config.bandwidth``, rad/s (authors: 1000).
        cpr: counts per turn (authors: 16384).
        control_rate_hz: rate of the PLL ticks (the board's 8 kHz).

        state, packed: optional float64 rows (``axis_law.N_E``, ``N_EC``) to keep the state and configuration in
            (rows of a hand's arrays, advanced by `axis_law.axes_step`); by default its own.

    Raises:
        ValueError: ``h * kp >= 1``, the firmware's ``ERROR_UNSTABLE_GAIN`` (e.g. bandwidth 1000 at 1 kHz
            without sub-stepping).
    """

    def __init__(self, dt: float, bandwidth: float = 1000.0, cpr: int = 16384,
                 control_rate_hz: float = FIRMWARE_CONTROL_RATE_HZ, state=None, packed=None):
        self.dt = float(dt)
        self.substeps = max(1, round(self.dt * control_rate_hz))
        self._h = self.dt / self.substeps
        self.cpr = int(cpr)
        self.pll_kp = 2.0 * bandwidth
        self.pll_ki = 0.25 * self.pll_kp * self.pll_kp
        if not self._h * self.pll_kp < 1.0:
            raise ValueError(f"encoder PLL unstable (ERROR_UNSTABLE_GAIN): tick {self._h:g} s * kp {self.pll_kp:g} "
                             ">= 1; lower the bandwidth or raise control_rate_hz")
        # the kernel's rows (`axis_law.E_*`, `EC_*`): h * kp * delta is (h * kp) * delta, so the products are
        # taken once, as the plain loop did
        self._e = state if state is not None else np.zeros(L.N_E)
        ec = self._ec = packed if packed is not None else np.zeros(L.N_EC)
        h = self._h
        ec[L.EC_SUBSTEPS], ec[L.EC_H], ec[L.EC_CPR] = self.substeps, h, self.cpr
        ec[L.EC_HKP], ec[L.EC_HKI], ec[L.EC_SNAP] = h * self.pll_kp, h * self.pll_ki, 0.5 * h * self.pll_ki
        self.reset(0.0)

    def reset(self, pos_turns: float) -> None:
        """Start locked at ``pos_turns`` with zero velocity."""
        e = self._e
        e[L.E_LAST_TRUE] = float(pos_turns)
        e[L.E_POS_COUNTS] = float(math.floor(pos_turns * self.cpr))
        e[L.E_VEL_COUNTS] = 0.0

    @property
    def pos_estimate(self) -> float:
        """turns"""
        return float(self._e[L.E_POS_COUNTS]) / self.cpr

    @property
    def vel_estimate(self) -> float:
        """turns/s"""
        return float(self._e[L.E_VEL_COUNTS]) / self.cpr

    def update(self, pos_turns: float) -> tuple[float, float]:
        """Advance by ``dt`` to the true position ``pos_turns``; return ``(pos_estimate, vel_estimate)``."""
        L.pll_update(self._e, self._ec, float(pos_turns))
        return self.pos_estimate, self.vel_estimate
