"""Pure-Python model of one ODrive v3 axis in closed-loop control, as in firmware 0.5.1 / 0.5.2.

Shared by the PyBullet model of paper A's direct-drive hand (one :class:`AxisController` per motor) and by
the ODrive ASCII-protocol emulator, so that the simulated hand and the rig run the same control law on the
same configuration values. No simulator, no ``odrive`` package: the law is compiled (numba) in
``scooplab.robots.axis_law``, on the state and configuration rows this class keeps.

Sources followed (``odriverobotics/ODrive``, tags ``fw-v0.5.1`` and ``fw-v0.5.2``, whose controller code is
identical in everything modelled here; the authors' saved board file has the 0.5.1/0.5.2 key
``enable_current_mode_vel_limit``, renamed ``enable_torque_mode_vel_limit`` in 0.5.3):

- ``Firmware/MotorControl/controller.cpp``

  - ``Controller::update_filter_gains``: ``bandwidth = min(input_filter_bandwidth, 0.25 * current_meas_hz)``,
    ``input_filter_ki_ = 2 * bandwidth``, ``input_filter_kp_ = 0.25 * ki^2`` (= bandwidth^2: a critically
    damped second-order filter, double pole at -bandwidth rad/s). Re-run by the config setter
    ``set_input_filter_bandwidth`` (``controller.hpp``), i.e. at once when the bandwidth is written.
  - ``Controller::update``, case ``INPUT_MODE_POS_FILTER``: ``accel = kp * (input_pos - pos_setpoint) +
    ki * (input_vel - vel_setpoint)``; ``torque_setpoint = accel * inertia``; ``vel_setpoint += dt * accel``;
    ``pos_setpoint += dt * vel_setpoint`` (semi-implicit Euler). Case ``INPUT_MODE_PASSTHROUGH``: the three
    setpoints are the three inputs.
  - ``Controller::update``, position control: ``vel_des = vel_setpoint + pos_gain * (pos_setpoint -
    pos_estimate)``; "Velocity limiting": ``if enable_vel_limit: vel_des = clamp(vel_des, +-vel_limit)``
    (0.5.1/0.5.2 clamp ``vel_des`` only, not the filter's ``vel_setpoint``); overspeed check: ``if
    enable_overspeed_error and |vel_estimate| > vel_limit_tolerance * vel_limit`` -> ``ERROR_OVERSPEED``.
  - Velocity control: ``v_err = vel_des - vel_estimate``; ``torque = torque_setpoint + vel_gain * v_err +
    vel_integrator_torque`` (the integrator's value from the previous tick, "before limiting").
  - "Velocity limiting in current mode": ``limitVel`` clamps the torque to ``[(-vel_limit - vel) * vel_gain,
    (vel_limit - vel) * vel_gain]``, **only when control_mode < VELOCITY_CONTROL** (torque mode) and
    ``enable_current_mode_vel_limit``. In the authors' position mode it has no effect.
  - "Torque limiting": ``torque = clamp(torque, +-Motor::max_available_torque())``, remembering whether it
    limited. "Velocity integrator (behaviour dependent on limiting)": in torque mode the integrator is reset
    to 0; otherwise, if limited, ``vel_integrator_torque *= 0.99`` (per 8 kHz tick, a decay time constant of
    12.4 ms), else ``vel_integrator_torque += vel_integrator_gain * dt * v_err``. There is no other clamp on
    the integrator in 0.5.1/0.5.2 (``vel_integrator_limit`` arrived in 0.5.4; here ``vel_integrator_limit``,
    default infinite). This freeze-and-decay keeps ``|vel_integrator_torque|`` within the torque limit as long
    as ``vel_gain > vel_integrator_gain * dt`` and there is no torque feed-forward (see ``test_odrive_axis``).
  - ``Controller::reset`` (called by ``Motor::arm`` in ``motor.cpp``) zeroes the setpoints and the
    integrator; ``Axis::run_closed_loop_control_loop`` (``axis.cpp``) then sets ``pos_setpoint_`` and
    ``input_pos_`` to the current ``pos_estimate``. :meth:`AxisController.reset` does both.

- ``Firmware/MotorControl/motor.cpp``: ``Motor::effective_current_lim`` (gimbal motors: ``min(current_lim,
  0.98 * vbus / sqrt(3))``, "gimbal motor is voltage control"), ``Motor::max_available_torque``
  (``clamp(effective_current_lim * torque_constant, 0, torque_lim)``), ``Motor::update`` (``iq = torque /
  torque_constant``, clamped to the current limit, then ``FOC_voltage(id, iq, ...)`` for
  ``MOTOR_TYPE_GIMBAL``: the "current" is applied as a q-axis *voltage*, in V, with no current loop).
- ``Firmware/MotorControl/encoder.cpp``: ``Encoder::update_pll_gains`` (``pll_kp = 2 * bandwidth``, ``pll_ki =
  0.25 * pll_kp^2``, ``ERROR_UNSTABLE_GAIN`` unless ``dt * pll_kp < 1``) and the PLL in ``Encoder::update``
  (predict, integer phase detector on the count, feedback, snap to zero velocity) -> :class:`EncoderPLL`.
- ``Firmware/Board/v3/Inc/main.h``: ``CURRENT_MEAS_HZ = 168 MHz / (2 * 3500 * 3) = 8000 Hz``, the rate of
  all the loops above on an ODrive v3.
- ``Firmware/odrive-interface.yaml``: controller error flags (``OVERSPEED`` = 0x01, ...).
- The authors' board file ``HKUST-RML/ddh_driver: odrive_config/GB54-2.json`` and ``ddh_driver/actuator.py``
  (arming sets ``input_mode = INPUT_MODE_POS_FILTER`` and ``vel_gain = 1``), summarised in
  ``shared/reference/README.md``. The file also has ``enable_overspeed_error: true``,
  ``vel_limit_tolerance: 1.2``, ``inertia: 0``, ``motor_type: 2`` (gimbal), ``phase_resistance: 0`` (never
  measured: gimbal motors skip calibration), ``torque_lim: inf``.

Units (the firmware's): positions in turns, velocities in turns/s, torques in Nm, gains ``pos_gain``
[(turn/s)/turn], ``vel_gain`` [Nm/(turn/s)], ``vel_integrator_gain`` [Nm/turn], bandwidths in rad/s.

Running at the physics rate instead of 8 kHz (``dt`` = the period between :meth:`AxisController.update`
calls, e.g. 1 ms):

- The input filter does not depend on the plant, so it is sub-stepped at the firmware's rate
  (``AxisConfig.control_rate_hz``, 8 kHz: ``n = round(dt * 8000)`` steps of ``dt / n``): the set-point
  trajectory is the board's, and the bandwidth clamp is the board's (``0.25 * 8000 = 2000`` rad/s, above the
  experiments' digits_speed of 5..500). Setting ``control_rate_hz = 1 / dt`` instead would clamp the
  bandwidth at ``0.25 / dt`` (250 rad/s at 1 kHz) and add Euler error.
- The cascade (position loop, velocity loop, limits, integrator) runs once per call on the estimates it is
  given, and its torque is held for ``dt`` by the caller: the board recomputes every 125 us. The integrator
  gains ``vel_integrator_gain * dt * v_err`` per call (the same rate of integration) and decays by
  ``0.99 ** n`` per saturated call (the same time constant; held at the limit it saws by 8 % instead of
  1 %). The overspeed check sees only the sampled velocities.
- Sampling changes stability. With the torque held for ``dt`` and an explicit plant step, the velocity
  loop alone is stable only if ``k = s * vel_gain * dt / (2 pi J) < 2`` (and does not ring if ``k < 1``), with
  ``J`` the inertia on the motor axis in kg m^2 and ``s`` the shaft torque per commanded Nm (below):
  :func:`velocity_loop_sample_factor`. For ``vel_gain = 1``, ``s = 1``, ``dt = 1 ms`` this needs ``J >
  8e-5 kg m^2``; a 2e-5 kg m^2 rotor needs ``s < 0.25`` or a faster step (at 8 kHz it is stable with
  ``s = 1``). The board itself adds the encoder PLL's lag (bandwidth 1000 rad/s, :class:`EncoderPLL`), so on
  the rig ``vel_gain = 1`` is stable only if ``s / J`` is small enough: that the rig works bounds the
  unknown ``s`` below.

Gimbal mode (``motor_type`` "GIMBAL", the authors' setting). The controller's "torque" is turned into a
q-axis voltage ``V = torque / torque_constant`` (V, clamped to ``current_lim`` = 10 V), so the shaft torque
is ``Kt_motor * (V - (2/3) Kt_motor omega) / R`` (steady-state dq model, ``omega`` in rad/s, inductance
neglected; ``(2/3) Kt`` is the q-axis back-EMF constant for ODrive's ``Kt = 8.27 / KV`` convention). The
phase resistance ``R`` and the real ``Kt_motor`` are unknown (the board's 0.04 Nm/A is the firmware default,
never calibrated in gimbal mode). At low speed only their ratio matters: shaft torque ~ ``s * torque`` with
``s = Kt_motor / (torque_constant * R)``, and the shaft torque limit is ``Kt_motor * 10 V / R`` =
:func:`torque_from_voltage_limit` = ``s * 0.4 Nm``. Two documented choices, by ``AxisConfig``:

- ``phase_resistance_ohm = None`` (default): the simplification ``s = 1``: the command *is* the shaft torque,
  limited by ``torque_limit_nm`` (default the firmware's ``Kt * min(current_lim, 0.98 vbus / sqrt 3)`` =
  0.4 Nm), i.e. as if the board ran its current loop with a correct ``Kt``. The gains then mean what their
  units say.
- ``phase_resistance_ohm = R`` (and optionally ``motor_torque_constant``): the voltage model above, via
  :meth:`AxisController.shaft_torque` / :func:`gimbal_shaft_torque`, including the back-EMF damping.

Not modelled: gain scheduling, anticogging, circular set points, INPUT_MODE_VEL_RAMP / TORQUE_RAMP /
TRAP_TRAJ / MIRROR, ACIM flux scaling, float32 rounding, the current controller and PWM (1.5-period phase
advance), the watchdog and axis state machine (the caller arms with :meth:`AxisController.reset` and reads
:attr:`AxisController.error`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from scooplab.robots import axis_law as L
from scooplab.robots.gimbal_motor import gimbal_shaft_torque

# --- Firmware constants ------------------------------------------------------------------------------------
FIRMWARE_CONTROL_RATE_HZ = 8000.0   # ODrive v3 CURRENT_MEAS_HZ (Board/v3/Inc/main.h)
INTEGRATOR_DECAY_PER_TICK = 0.99    # controller.cpp: vel_integrator_torque_ *= 0.99f while torque-limited
FILTER_BANDWIDTH_MAX_PER_HZ = 0.25  # controller.cpp update_filter_gains: bw <= 0.25 * current_meas_hz
GIMBAL_VOLTAGE_HEADROOM = 0.98      # motor.cpp effective_current_lim: 0.98 * vbus / sqrt(3) for gimbal motors

# Enum values as on the board (odrive-interface.yaml), so the emulator can accept `w ... input_mode 3`.
CONTROL_MODES = {0: "VOLTAGE", 1: "TORQUE", 2: "VELOCITY", 3: "POSITION"}
INPUT_MODES = {0: "INACTIVE", 1: "PASSTHROUGH", 3: "POS_FILTER"}  # 2, 4..7: not modelled
MOTOR_TYPES = {0: "HIGH_CURRENT", 2: "GIMBAL"}
_CONTROL_RANK = {"TORQUE": 1, "VELOCITY": 2, "POSITION": 3}      # firmware compares control_mode numerically
_RANK_POSITION, _RANK_VELOCITY = _CONTROL_RANK["POSITION"], _CONTROL_RANK["VELOCITY"]

# Controller error flags (odrive-interface.yaml, ODrive.Controller.error).
CONTROLLER_ERROR_NONE = 0x00
CONTROLLER_ERROR_OVERSPEED = 0x01
CONTROLLER_ERROR_INVALID_INPUT_MODE = 0x02
CONTROLLER_ERROR_UNSTABLE_GAIN = 0x04


def _normalise(value: int | str, table: dict[int, str], what: str) -> str:
    if isinstance(value, bool):
        raise ValueError(f"{what}: expected one of {sorted(table.values())} or {sorted(table)}, got {value!r}")
    if isinstance(value, int):
        if value not in table:
            raise ValueError(f"{what}: enum value {value} not modelled (known: {table})")
        return table[value]
    name = str(value).upper()
    for prefix in ("CONTROL_MODE_", "INPUT_MODE_", "MOTOR_TYPE_"):
        name = name.removeprefix(prefix)
    if name not in table.values():
        raise ValueError(f"{what}: expected one of {sorted(table.values())} or {sorted(table)}, got {value!r}")
    return name


@dataclass
class AxisConfig:
    """Per-axis configuration; defaults are the authors' armed board (README, ``GB54-2.json``, ``arm()``).

    Controller (``axisN.controller.config``):

    | field | default | unit | note |
    |---|---|---|---|
    | control_mode | "POSITION" | | 3; also "VELOCITY" (2), "TORQUE" (1); ints accepted |
    | input_mode | "POS_FILTER" | | 3 (the driver's ``arm()``; the saved file has 1, "PASSTHROUGH") |
    | pos_gain | 20.0 | (turn/s)/turn | the scooping "stiffness"; experiments use 0..300 |
    | vel_gain | 1.0 | Nm/(turn/s) | ``arm()`` sets 1; the saved file has 0.1667 (firmware default) |
    | vel_integrator_gain | 0.3333 | Nm/turn | (Nm/(turn/s)) per s |
    | vel_limit | 2.0 | turn/s | clamps the velocity demand |
    | input_filter_bandwidth | 2.0 | rad/s | the experiments' digits_speed overrides it (5..500) |
    | enable_vel_limit | True | | |
    | enable_current_mode_vel_limit | True | | acts in TORQUE mode only (firmware) |
    | enable_overspeed_error | True | | trips at ``vel_limit_tolerance * vel_limit`` = 2.4 turn/s |
    | vel_limit_tolerance | 1.2 | | |
    | inertia | 0.0 | Nm/(turn/s^2) | POS_FILTER acceleration feed-forward |
    | vel_integrator_limit | inf | Nm | 0.5.4+ only; inf reproduces 0.5.1/0.5.2 |

    Motor (``axisN.motor.config``) and board:

    | field | default | unit | note |
    |---|---|---|---|
    | motor_type | "GIMBAL" | | 2; "HIGH_CURRENT" (0) uses ``current_lim`` in A |
    | torque_constant | 0.04 | Nm/A | the board's value (firmware default) |
    | current_lim | 10.0 | A, or V in gimbal mode | |
    | torque_lim | inf | Nm | ``motor.config.torque_lim`` |
    | vbus_voltage | 24.0 | V | ASSUMED supply; gimbal voltage cap ``0.98 vbus / sqrt 3`` (13.6 V) |
    | torque_limit_nm | None | Nm | None: the firmware's ``max_available_torque`` (0.4); a number overrides |

    Model (not board settings):

    | field | default | unit | note |
    |---|---|---|---|
    | control_rate_hz | 8000.0 | Hz | rate the input filter is sub-stepped at (the board's loop rate) |
    | phase_resistance_ohm | None | ohm | ASSUMPTION; None: shaft torque = command (module docstring) |
    | motor_torque_constant | None | Nm/A | real motor Kt for the gimbal voltage model; None: torque_constant |
    """

    control_mode: int | str = "POSITION"
    input_mode: int | str = "POS_FILTER"
    pos_gain: float = 20.0
    vel_gain: float = 1.0
    vel_integrator_gain: float = 1.0 / 3.0
    vel_limit: float = 2.0
    input_filter_bandwidth: float = 2.0
    enable_vel_limit: bool = True
    enable_current_mode_vel_limit: bool = True
    enable_overspeed_error: bool = True
    vel_limit_tolerance: float = 1.2
    inertia: float = 0.0
    vel_integrator_limit: float = math.inf
    motor_type: int | str = "GIMBAL"
    torque_constant: float = 0.04
    current_lim: float = 10.0
    torque_lim: float = math.inf
    vbus_voltage: float = 24.0
    torque_limit_nm: float | None = None
    control_rate_hz: float = FIRMWARE_CONTROL_RATE_HZ
    phase_resistance_ohm: float | None = None
    motor_torque_constant: float | None = None

    def __post_init__(self) -> None:
        self.control_mode = _normalise(self.control_mode, CONTROL_MODES, "control_mode")
        if self.control_mode not in _CONTROL_RANK:
            raise ValueError(f"control_mode {self.control_mode!r} not modelled (use POSITION, VELOCITY or TORQUE)")
        self.input_mode = _normalise(self.input_mode, INPUT_MODES, "input_mode")
        self.motor_type = _normalise(self.motor_type, MOTOR_TYPES, "motor_type")
        for name in ("vel_limit", "torque_constant", "current_lim", "vbus_voltage", "control_rate_hz"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if self.phase_resistance_ohm is not None and not self.phase_resistance_ohm > 0:
            raise ValueError(f"phase_resistance_ohm must be > 0 or None, got {self.phase_resistance_ohm!r}")

    @property
    def effective_current_lim(self) -> float:
        """``Motor::effective_current_lim``: A, or V for a gimbal motor (capped by the bus voltage)."""
        if self.motor_type == "GIMBAL":
            return min(self.current_lim, GIMBAL_VOLTAGE_HEADROOM * self.vbus_voltage / math.sqrt(3.0))
        return self.current_lim

    @property
    def max_torque_nm(self) -> float:
        """The controller's torque clamp (Nm, command units): ``torque_limit_nm`` or ``max_available_torque``."""
        if self.torque_limit_nm is not None:
            return max(0.0, self.torque_limit_nm)
        return min(max(self.effective_current_lim * self.torque_constant, 0.0), self.torque_lim)


def _state(index: int, doc: str, read_only: bool = False) -> property:
    """A property on one value of an `AxisController`'s state row (`axis_law.X_*`)."""
    def get(self) -> float:
        return float(self._x[index])

    def put(self, value: float) -> None:
        self._x[index] = float(value)

    return property(get, None if read_only else put, doc=doc)


class AxisController:
    """One ODrive axis controller (``Controller::update``) called every ``dt`` seconds.

    Args:
        config: the axis configuration; copied, so axes never share gains by accident.
        dt: the period between :meth:`update` calls, s (the physics or emulator tick, e.g. 1e-3). The input
            filter is sub-stepped at ``config.control_rate_hz`` (``substeps = max(1, round(dt * rate))``).
        state, packed: optional float64 rows (``axis_law.N_X``, ``axis_law.N_C`` values) to keep the state and the
            packed configuration in, e.g. rows of a hand's arrays that `axis_law.axes_step` advances for all its
            axes at once; by default the controller's own.

    Use: ``reset(pos)`` when arming, ``set_input_pos`` / ``set_gains`` / ``set_bandwidth`` as the driver
    would, then each tick ``torque = update(pos_estimate, vel_estimate)``; the shaft torque to apply in a
    simulation is ``shaft_torque(vel)`` (equal to ``torque`` unless ``config.phase_resistance_ohm`` is set).
    After an error (overspeed) the axis is idle: :meth:`update` returns 0 until :meth:`reset`.
    The law itself is `scooplab.robots.axis_law` (compiled); this class keeps its state there.
    """

    def __init__(self, config: AxisConfig | None = None, dt: float = 1e-3, state=None, packed=None):
        if not dt > 0:
            raise ValueError(f"dt must be > 0 s, got {dt!r}")
        L.warm()  # the compiled law loaded now, not on the first update of a real-time loop
        self.config = replace(config) if config is not None else AxisConfig()
        self.dt = float(dt)
        self.substeps = max(1, round(self.dt * self.config.control_rate_hz))
        self._h = self.dt / self.substeps
        self._x = state if state is not None else np.zeros(L.N_X)
        self._c = packed if packed is not None else np.zeros(L.N_C)
        self._filter_bw_cached: float | None = None
        self.input_filter_kp = 0.0
        self.input_filter_ki = 0.0
        self.update_filter_gains()
        self.input_vel = 0.0
        self.input_torque = 0.0
        self.idle = False
        self.reset(0.0)

    # --- lifecycle -----------------------------------------------------------------------------------------
    def reset(self, pos_estimate: float) -> None:
        """Arm: ``Controller::reset`` then ``pos_setpoint = input_pos = pos_estimate`` (turns); clears errors.

        The velocity and torque set points and the integrator start at 0; ``input_vel`` and ``input_torque``
        keep their values, as on the board.
        """
        x = self._x
        x[L.X_POS_SP] = float(pos_estimate)
        x[L.X_VEL_SP] = x[L.X_TORQUE_SP] = x[L.X_VEL_INT] = 0.0
        x[L.X_INPUT_POS] = float(pos_estimate)
        x[L.X_VEL_DES] = x[L.X_TORQUE_OUT] = 0.0
        self.limited = False
        self.error = CONTROLLER_ERROR_NONE

    def set_idle(self, idle: bool, pos_estimate: float) -> None:
        """``requested_state``: True = AXIS_STATE_IDLE (the PWM off, windings open: no torque, no back-EMF
        braking below the bus voltage, no overspeed check), False = AXIS_STATE_CLOSED_LOOP_CONTROL, entered as the
        board does, from where the axis is (:meth:`reset`, errors cleared: the driver's ``arm()`` clears them)."""
        idle = bool(idle)
        if self.idle and not idle:
            self.reset(pos_estimate)
        self.idle = idle

    # --- commands (what the driver writes) -------------------------------------------------------------------
    def set_input_pos(self, turns: float) -> None:
        """``axisN.controller.input_pos`` (turns)."""
        self._x[L.X_INPUT_POS] = float(turns)

    def set_input_vel(self, turns_s: float) -> None:
        """``axisN.controller.input_vel`` (turns/s): velocity feed-forward (target velocity of the filter)."""
        self.input_vel = float(turns_s)

    def set_input_torque(self, nm: float) -> None:
        """``axisN.controller.input_torque`` (Nm): feed-forward in PASSTHROUGH (ignored by POS_FILTER)."""
        self.input_torque = float(nm)

    def set_gains(self, pos_gain: float | None = None, vel_gain: float | None = None,
                  vel_integrator_gain: float | None = None) -> None:
        """Write any of the three gains; they act from the next :meth:`update` (no state is reset)."""
        if pos_gain is not None:
            self.config.pos_gain = float(pos_gain)
        if vel_gain is not None:
            self.config.vel_gain = float(vel_gain)
        if vel_integrator_gain is not None:
            self.config.vel_integrator_gain = float(vel_integrator_gain)

    def set_bandwidth(self, bandwidth: float) -> None:
        """``config.input_filter_bandwidth`` (rad/s) with its setter's ``update_filter_gains``; state is kept."""
        self.config.input_filter_bandwidth = float(bandwidth)
        self.update_filter_gains()

    def set_input_mode(self, mode: int | str) -> None:
        """``config.input_mode`` (name or enum value); the set points carry over, as on the board."""
        self.config.input_mode = _normalise(mode, INPUT_MODES, "input_mode")

    def update_filter_gains(self) -> None:
        """``Controller::update_filter_gains`` at the sub-step rate: ki = 2 bw, kp = ki^2 / 4."""
        bw = min(self.config.input_filter_bandwidth, FILTER_BANDWIDTH_MAX_PER_HZ / self._h)
        self.input_filter_ki = 2.0 * bw
        self.input_filter_kp = 0.25 * self.input_filter_ki * self.input_filter_ki
        self._filter_bw_cached = self.config.input_filter_bandwidth

    def clear_errors(self) -> None:
        self.error = CONTROLLER_ERROR_NONE

    def pack_config(self) -> np.ndarray:
        """Write the configuration (filter gains refreshed if the bandwidth changed) into the packed row the
        kernels read (`axis_law.C_*`), and return it. `update` does it each call; a caller that runs the kernels
        itself (`axis_law.axes_step`) calls it after changing the configuration."""
        cfg, c = self.config, self._c
        if cfg.input_filter_bandwidth != self._filter_bw_cached:
            self.update_filter_gains()
        c[L.C_INPUT_MODE] = L.INPUT_MODE_CODES.get(cfg.input_mode, -1.0)
        c[L.C_RANK] = _CONTROL_RANK[cfg.control_mode]
        c[L.C_SUBSTEPS], c[L.C_H], c[L.C_DT] = self.substeps, self._h, self.dt
        c[L.C_FILTER_KP], c[L.C_FILTER_KI], c[L.C_INERTIA] = self.input_filter_kp, self.input_filter_ki, cfg.inertia
        c[L.C_POS_GAIN], c[L.C_VEL_GAIN], c[L.C_VEL_INT_GAIN] = cfg.pos_gain, cfg.vel_gain, cfg.vel_integrator_gain
        c[L.C_VEL_LIMIT], c[L.C_VEL_LIMIT_TOL] = cfg.vel_limit, cfg.vel_limit_tolerance
        c[L.C_ENABLE_VEL_LIMIT] = bool(cfg.enable_vel_limit)
        c[L.C_ENABLE_CM_VEL_LIMIT] = bool(cfg.enable_current_mode_vel_limit)
        c[L.C_ENABLE_OVERSPEED] = bool(cfg.enable_overspeed_error)
        c[L.C_MAX_TORQUE], c[L.C_VEL_INT_LIMIT] = cfg.max_torque_nm, cfg.vel_integrator_limit
        c[L.C_DECAY] = INTEGRATOR_DECAY_PER_TICK ** self.substeps
        gimbal = cfg.phase_resistance_ohm is not None and cfg.motor_type == "GIMBAL"
        c[L.C_GIMBAL_MODEL] = gimbal
        c[L.C_BOARD_KT] = cfg.torque_constant
        c[L.C_MOTOR_KT] = cfg.torque_constant if cfg.motor_torque_constant is None else cfg.motor_torque_constant
        c[L.C_RESISTANCE] = cfg.phase_resistance_ohm if gimbal else 1.0
        c[L.C_VOLTAGE_LIM] = cfg.effective_current_lim
        return c

    # --- state (rows of the kernels' arrays) ---------------------------------------------------------------
    input_pos = _state(L.X_INPUT_POS, "``axisN.controller.input_pos``, turns")
    input_vel = _state(L.X_INPUT_VEL, "``axisN.controller.input_vel``, turns/s")
    input_torque = _state(L.X_INPUT_TORQUE, "``axisN.controller.input_torque``, Nm")
    pos_setpoint = _state(L.X_POS_SP, "Filtered position set point, turns (``controller.pos_setpoint``)", True)
    vel_setpoint = _state(L.X_VEL_SP, "Velocity set point (feed-forward from the filter), turns/s", True)
    torque_setpoint = _state(L.X_TORQUE_SP, "Torque feed-forward, Nm (``accel * inertia`` in POS_FILTER)", True)
    vel_integrator_torque = _state(L.X_VEL_INT, "Velocity integrator, Nm (``controller.vel_integrator_torque``)",
                                   True)
    vel_des = _state(L.X_VEL_DES, "Last velocity demand after the position loop and the vel_limit clamp, turns/s",
                     True)
    torque_output = _state(L.X_TORQUE_OUT, "Last torque command, Nm (what :meth:`update` returned)", True)

    @property
    def error(self) -> int:
        """Controller error flags (``CONTROLLER_ERROR_*``)."""
        return int(self._x[L.X_ERROR])

    @error.setter
    def error(self, value: int) -> None:
        self._x[L.X_ERROR] = float(value)

    @property
    def idle(self) -> bool:
        return bool(self._x[L.X_IDLE])

    @idle.setter
    def idle(self, value: bool) -> None:
        self._x[L.X_IDLE] = float(bool(value))

    @property
    def limited(self) -> bool:
        """Whether the last command was torque-limited."""
        return bool(self._x[L.X_LIMITED])

    @limited.setter
    def limited(self, value: bool) -> None:
        self._x[L.X_LIMITED] = float(bool(value))

    @property
    def filter_bandwidth(self) -> float:
        """Bandwidth the filter actually runs at, rad/s (after the firmware's 0.25 * rate clamp)."""
        return 0.5 * self.input_filter_ki

    # --- the loop -----------------------------------------------------------------------------------------
    def update(self, pos_estimate: float, vel_estimate: float) -> float:
        """Advance by ``dt`` and return the torque command (Nm) to hold until the next call.

        Args:
            pos_estimate: encoder position estimate, turns.
            vel_estimate: encoder velocity estimate, turns/s.
        """
        return float(L.axis_update(self._x, self.pack_config(), float(pos_estimate), float(vel_estimate)))

    def shaft_torque(self, vel_turns_s: float, torque_cmd: float | None = None) -> float:
        """Shaft torque (Nm) produced by ``torque_cmd`` (default: the last command) at ``vel_turns_s``.

        The identity unless ``config.phase_resistance_ohm`` is set and the motor is a gimbal motor, in which
        case :func:`gimbal_shaft_torque` with ``config.motor_torque_constant`` (default the board's Kt).
        """
        if (self.idle or self.error) and torque_cmd is None:
            return 0.0  # idle (requested, or after an error): the PWM is off, the windings open
        cmd = self.torque_output if torque_cmd is None else float(torque_cmd)
        cfg = self.config
        if cfg.phase_resistance_ohm is None or cfg.motor_type != "GIMBAL":
            return cmd
        kt = cfg.torque_constant if cfg.motor_torque_constant is None else cfg.motor_torque_constant
        return gimbal_shaft_torque(cmd, vel_turns_s, board_torque_constant=cfg.torque_constant,
                                   motor_torque_constant=kt, phase_resistance_ohm=cfg.phase_resistance_ohm,
                                   voltage_lim_v=cfg.effective_current_lim)

    def shaft_torque_scale(self) -> float:
        """Shaft torque per commanded Nm at standstill: 1, or ``Kt_motor / (Kt_board R)`` in the voltage model."""
        cfg = self.config
        if cfg.phase_resistance_ohm is None or cfg.motor_type != "GIMBAL":
            return 1.0
        kt = cfg.torque_constant if cfg.motor_torque_constant is None else cfg.motor_torque_constant
        return kt / (cfg.torque_constant * cfg.phase_resistance_ohm)
