"""A gimbal-mode BLDC axis as the motor sees it: the ODrive applies the controller's torque command as a
voltage, so shaft torque depends on the motor's real torque constant and phase resistance; and the sampled
velocity loop's stability condition. Used by `scooplab.robots.odrive_axis` and the DDH simulation.
"""

from __future__ import annotations

import math

from scooplab.robots.axis_law import gimbal_torque


def torque_from_voltage_limit(voltage_lim_v: float, motor_torque_constant: float, phase_resistance_ohm: float) -> float:
    """Stall torque (Nm) of a voltage-driven (gimbal-mode) motor: ``Kt * V / R``; back-EMF lowers it when moving.

    Args:
        voltage_lim_v: q-axis voltage limit, V (the board's ``current_lim`` in gimbal mode, capped at
            ``0.98 vbus / sqrt 3``).
        motor_torque_constant: the motor's real torque constant, Nm/A.
        phase_resistance_ohm: phase resistance, ohm (an assumption: the authors never measured it).
    """
    return motor_torque_constant * voltage_lim_v / phase_resistance_ohm


def gimbal_shaft_torque(torque_cmd: float, vel_turns_s: float, *, board_torque_constant: float,
                        motor_torque_constant: float, phase_resistance_ohm: float,
                        voltage_lim_v: float = math.inf, back_emf: bool = True) -> float:
    """Shaft torque (Nm) of a gimbal-mode axis for the controller's torque command (``Motor::update``).

    ``V = clamp(torque_cmd / board_torque_constant, +-voltage_lim_v)``; ``I = (V - (2/3) Kt omega) / R``;
    returns ``Kt * I``. Steady-state dq model: inductance and the PWM delay are neglected.

    Args:
        torque_cmd: the controller's output, Nm (command units).
        vel_turns_s: shaft velocity, turns/s (for the back-EMF).
        board_torque_constant: ``motor.config.torque_constant`` on the board, Nm/A.
        motor_torque_constant: the motor's real torque constant, Nm/A.
        phase_resistance_ohm: phase resistance, ohm.
        voltage_lim_v: voltage clamp, V (``effective_current_lim``).
        back_emf: include the back-EMF term.
    """
    return float(gimbal_torque(float(torque_cmd), float(vel_turns_s), board_torque_constant, motor_torque_constant,
                               phase_resistance_ohm, voltage_lim_v, back_emf))


def velocity_loop_sample_factor(vel_gain: float, inertia_kg_m2: float, dt: float, torque_scale: float = 1.0) -> float:
    """``k = torque_scale * vel_gain * dt / (2 pi J)``: the sampled velocity loop is stable only for k < 2.

    With the torque held over ``dt`` and an explicit plant step, the velocity error is multiplied by
    ``1 - k`` per step: it rings for ``1 < k < 2`` and diverges for ``k > 2``. The position loop and the
    integrator tighten this slightly.

    Args:
        vel_gain: Nm/(turn/s).
        inertia_kg_m2: inertia on the motor axis, kg m^2.
        dt: control (and torque hold) period, s.
        torque_scale: shaft torque per commanded Nm (1 for the ideal model; ``Kt_motor / (Kt_board R)`` in
            gimbal mode).
    """
    return torque_scale * vel_gain * dt / (2.0 * math.pi * inertia_kg_m2)
