"""Emulated ODrive v3 boards (firmware 0.5.1), without I/O: axis state machines, watchdogs, property trees and
the mechanics behind them, stepped in lockstep at a fixed ``dt``. :mod:`scooplab.hw.emulator` serves them on
pseudo-terminals in real time; tests can step them directly.

Each axis runs what the board runs every control tick (``Axis::run_control_loop``, ``axis.cpp`` of
``fw-v0.5.1``): the encoder estimator (:class:`~scooplab.robots.encoder_pll.EncoderPLL`, as the simulation),
the error checks, the watchdog, then in CLOSED_LOOP_CONTROL the controller
(:class:`~scooplab.robots.odrive_axis.AxisController`, the simulation's control law) whose torque command turns
into shaft torque through the gimbal voltage model. The mechanics are a
:class:`~scooplab.hw.emulated_plant.Plant` (:mod:`scooplab.hw.emulated_plant`), by default one free rotor per
axis.

State machine (``Axis::run_state_machine_loop``): a write of ``requested_state`` is taken at the next tick and
reads back 0 afterwards. CLOSED_LOOP_CONTROL (8) arms (``Controller::reset``, set point = position estimate,
watchdog fed) unless an error is set, in which case the axis stays IDLE, as on the board, where the loop exits
on its first check. IDLE (1) disarms. Any other state (calibration, homing: not modelled; the rig's gimbal
motors and absolute encoders are pre-calibrated) sets INVALID_STATE. An error in closed loop drops the axis to
IDLE; errors stay until the client writes 0 to them (``axisN.error``, ``.motor.error``, ``.encoder.error``,
``.controller.error``). Overspeed (``AxisController``) is CONTROLLER_FAILED; a non-finite torque command (a
NaN set point or gain) is MOTOR_FAILED with MODULATION_MAGNITUDE, as the board's SVM refuses it. Error bits
follow 0.5.1's layout whatever ``fw_version`` says (:mod:`scooplab.hw.odrive_enums`).

Watchdog (``Axis::watchdog_feed`` / ``watchdog_check``): a counter of 8 kHz ticks, reloaded with
``watchdog_timeout * 8000`` by a feed (``u``, ``p``, ``v``, ``c``, entering closed loop) and counted down
only while ``enable_watchdog``; when it is empty the check sets WATCHDOG_TIMER_EXPIRED, in IDLE too. As on
the board, enabling the watchdog without a feed after setting the timeout expires at once (the counter holds
the reload of the last feed).

Faults (injected by tests): :meth:`EmulatedAxis.inject_error` (error bits; a closed-loop axis goes IDLE) and
:meth:`EmulatedAxis.lose_encoder` (SPI reads fail: ABS_SPI_COM_FAIL + ENCODER_FAILED, the estimate frozen at
its last value with zero velocity, as 0.5.1 reports it, until :meth:`EmulatedAxis.restore_encoder`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from scooplab.hw import odrive_enums as E
from scooplab.hw.ascii_firmware import Prop
from scooplab.hw.emulated_plant import Plant, RotorPlant, hand_motor_constants
from scooplab.robots.encoder_pll import EncoderPLL
from scooplab.robots.odrive_axis import (
    CONTROL_MODES,
    FIRMWARE_CONTROL_RATE_HZ,
    INPUT_MODES,
    AxisConfig,
    AxisController,
)

FW_VERSION_DEFAULT = (0, 5, 1)
HW_VERSION = (3, 6, 24)  # ODrive v3.6, 24 V variant


def board_file_config() -> AxisConfig:
    """An axis as the authors' saved board file boots it (``shared/reference``): input_mode 1 (PASSTHROUGH),
    vel_gain 0.1667, vel_integrator_gain 0.3333, pos_gain 20, vel_limit 2, bandwidth 2; the driver's arm()
    writes input_mode 3 and vel_gain 1. The motor electrics are the simulation's gimbal model."""
    m = hand_motor_constants()
    return AxisConfig(input_mode="PASSTHROUGH", vel_gain=0.1667, vel_integrator_gain=0.3333,
                      phase_resistance_ohm=m["r"], motor_torque_constant=m["kt"])


class EmulatedAxis:
    """One axis of an emulated board: what ``r`` / ``w`` / ``p`` / ``f`` reach, and its control tick."""

    def __init__(self, config: AxisConfig, dt_s: float, encoder_model: str = "pll"):
        if encoder_model not in ("pll", "exact"):
            raise ValueError(f"encoder_model must be 'pll' or 'exact', got {encoder_model!r}")
        self.ctrl = AxisController(config, dt_s)
        self.dt_s = dt_s
        self._fw_ticks = max(1, round(dt_s * FIRMWARE_CONTROL_RATE_HZ))  # 8 kHz ticks per step
        self.encoder = EncoderPLL(dt_s) if encoder_model == "pll" else None
        self.state = E.AXIS_STATE_IDLE
        self.requested_state = E.AXIS_STATE_UNDEFINED
        self.error = self.motor_error = self.encoder_error = 0
        self.watchdog_timeout_s = 0.0
        self.enable_watchdog = False
        self._watchdog_left = 0           # 8 kHz ticks, as the firmware counts
        self.encoder_lost = False
        self.pos_estimate = self.vel_estimate = 0.0
        self.torque_cmd = self.shaft_torque = 0.0
        self._settled = False
        self.feed_watchdog()

    # --- what the protocol reaches ----------------------------------------------------------------------
    def feed_watchdog(self) -> None:
        timeout = self.watchdog_timeout_s
        if math.isnan(timeout):
            timeout = 0.0     # std::clamp passes NaN on; the float-to-uint cast of NaN gives 0 on the STM32
        self._watchdog_left = int(min(max(timeout, 0.0), 2**32 / 8001) * FIRMWARE_CONTROL_RATE_HZ)

    def set_position(self, pos: float, vel_ff: float | None, torque_ff: float | None) -> None:
        self.ctrl.config.control_mode = "POSITION"
        self.ctrl.set_input_pos(pos)
        if vel_ff is not None:
            self.ctrl.set_input_vel(vel_ff)
        if torque_ff is not None:
            self.ctrl.set_input_torque(torque_ff)
        self.feed_watchdog()

    def set_velocity(self, vel: float, torque_ff: float | None) -> None:
        self.ctrl.config.control_mode = "VELOCITY"
        self.ctrl.set_input_vel(vel)
        if torque_ff is not None:
            self.ctrl.set_input_torque(torque_ff)
        self.feed_watchdog()

    def set_torque(self, torque: float) -> None:
        self.ctrl.config.control_mode = "TORQUE"
        self.ctrl.set_input_torque(torque)
        self.feed_watchdog()

    def clear_errors(self) -> None:
        self.error = self.motor_error = self.encoder_error = 0
        self.ctrl.clear_errors()

    # --- faults -----------------------------------------------------------------------------------------
    def inject_error(self, axis_error: int = E.AXIS_ERROR_MOTOR_FAILED, motor_error: int = E.MOTOR_ERROR_DRV_FAULT):
        """Report an axis error (default: a gate-driver fault, MOTOR_FAILED + DRV_FAULT)."""
        self.error |= int(axis_error)
        self.motor_error |= int(motor_error)
        self._settled = False

    def lose_encoder(self) -> None:
        """The encoder stops answering: ABS_SPI_COM_FAIL, ENCODER_FAILED, estimate frozen, velocity 0."""
        self.encoder_lost = True
        self._settled = False

    def restore_encoder(self) -> None:
        self.encoder_lost = False
        self._settled = False

    # --- the control tick -------------------------------------------------------------------------------
    def tick(self, pos_turns: float, vel_turns_s: float) -> float:
        """One step of ``dt_s`` on the true shaft state; returns the shaft torque (Nm) to hold for it."""
        before = (self.pos_estimate, self.vel_estimate, self.state, self.error)
        self._update_encoder(pos_turns, vel_turns_s)
        if self.requested_state != E.AXIS_STATE_UNDEFINED:
            self._take_requested_state()
        if self.enable_watchdog:
            if self._watchdog_left + 1 <= self._fw_ticks:
                self.error |= E.AXIS_ERROR_WATCHDOG_TIMER_EXPIRED
                self._watchdog_left = 0
            else:
                self._watchdog_left -= self._fw_ticks
        self.torque_cmd = 0.0
        if self.state == E.AXIS_STATE_CLOSED_LOOP_CONTROL and not self.error:
            self.torque_cmd = self.ctrl.update(self.pos_estimate, self.vel_estimate)
            if self.ctrl.error:
                self.error |= E.AXIS_ERROR_CONTROLLER_FAILED
            elif not math.isfinite(self.torque_cmd):   # NaN set point or gain: SVM refuses the modulation
                self.motor_error |= E.MOTOR_ERROR_MODULATION_MAGNITUDE
                self.error |= E.AXIS_ERROR_MOTOR_FAILED
        if self.error:
            self.state = E.AXIS_STATE_IDLE    # the loop breaks on any error; PWM off
            self.torque_cmd = 0.0
        self.shaft_torque = self.ctrl.shaft_torque(vel_turns_s, self.torque_cmd) if self.torque_cmd else 0.0
        self._settled = (self.state == E.AXIS_STATE_IDLE and self.requested_state == E.AXIS_STATE_UNDEFINED
                         and before == (self.pos_estimate, self.vel_estimate, self.state, self.error))
        return self.shaft_torque

    @property
    def settled(self) -> bool:
        """Idle, nothing requested, and the last tick changed nothing: only the watchdog can change now."""
        return self._settled

    def idle_forward(self, n_steps: int) -> None:
        """Advance ``n_steps`` at once; only valid while :attr:`settled` and the shaft is at rest."""
        if self.enable_watchdog:
            if self._watchdog_left + 1 <= n_steps * self._fw_ticks:
                self.error |= E.AXIS_ERROR_WATCHDOG_TIMER_EXPIRED
                self._watchdog_left = 0
            else:
                self._watchdog_left -= n_steps * self._fw_ticks

    def _update_encoder(self, pos: float, vel: float) -> None:
        if self.encoder_lost:
            self.encoder_error |= E.ENCODER_ERROR_ABS_SPI_COM_FAIL
            self.error |= E.AXIS_ERROR_ENCODER_FAILED
            self.vel_estimate = 0.0
            return
        if self.encoder is None:
            self.pos_estimate, self.vel_estimate = pos, vel
        else:
            self.pos_estimate, self.vel_estimate = self.encoder.update(pos)

    def _take_requested_state(self) -> None:
        want, self.requested_state = self.requested_state, E.AXIS_STATE_UNDEFINED
        self.error &= ~E.AXIS_ERROR_INVALID_STATE   # auto-cleared on every new request (axis.cpp)
        if want == E.AXIS_STATE_CLOSED_LOOP_CONTROL:
            if self.state != want and not self.error:
                self.ctrl.reset(self.pos_estimate)
                self.feed_watchdog()
                self.state = want
        elif want == E.AXIS_STATE_IDLE:
            self.state = want
        else:
            self.error |= E.AXIS_ERROR_INVALID_STATE
            self.state = E.AXIS_STATE_IDLE

    # --- the property tree ------------------------------------------------------------------------------
    def props(self) -> dict[str, Prop]:
        """This axis's properties, paths relative to ``axisN.``."""
        c = self.ctrl
        cfg = c.config

        def field(obj, name, kind="float"):
            def put(v):
                setattr(obj, name, float(v) if kind == "float" else v)
            return Prop(kind, lambda: getattr(obj, name), put)

        def ro(kind, fn):
            return Prop(kind, fn)

        def error_prop(name):
            return Prop("uint", lambda: getattr(self, name), lambda v: setattr(self, name, int(v)))

        p = {
            "error": error_prop("error"),
            "current_state": ro("int", lambda: self.state),
            "requested_state": Prop("int", lambda: self.requested_state, self._write_requested_state),
            "config.watchdog_timeout": field(self, "watchdog_timeout_s"),
            "config.enable_watchdog": field(self, "enable_watchdog", "bool"),
            "encoder.pos_estimate": ro("float", lambda: self.pos_estimate),
            "encoder.vel_estimate": ro("float", lambda: self.vel_estimate),
            "encoder.error": error_prop("encoder_error"),
            "encoder.is_ready": ro("bool", lambda: True),
            "encoder.config.cpr": ro("int", lambda: 16384),
            "encoder.config.bandwidth": ro("float", lambda: 1000.0),
            "controller.error": Prop("uint", lambda: c.error, lambda v: setattr(c, "error", int(v))),
            "controller.input_pos": Prop("float", lambda: c.input_pos, c.set_input_pos),
            "controller.input_vel": Prop("float", lambda: c.input_vel, c.set_input_vel),
            "controller.input_torque": Prop("float", lambda: c.input_torque, c.set_input_torque),
            "controller.pos_setpoint": ro("float", lambda: c.pos_setpoint),
            "controller.vel_setpoint": ro("float", lambda: c.vel_setpoint),
            "controller.torque_setpoint": ro("float", lambda: c.torque_setpoint),
            "controller.config.input_filter_bandwidth": Prop("float", lambda: cfg.input_filter_bandwidth,
                                                             c.set_bandwidth),
            "controller.config.input_mode": Prop("int", lambda: _enum_value(INPUT_MODES, cfg.input_mode),
                                                 self._write_input_mode),
            "controller.config.control_mode": Prop("int", lambda: _enum_value(CONTROL_MODES, cfg.control_mode),
                                                   self._write_control_mode),
            "motor.error": error_prop("motor_error"),
            "motor.is_calibrated": ro("bool", lambda: True),
            "motor.armed_state": ro("int", lambda: 3 if self.state == E.AXIS_STATE_CLOSED_LOOP_CONTROL else 0),
            "motor.config.pole_pairs": ro("int", lambda: 7),
            "motor.config.motor_type": ro("int", lambda: _enum_value({0: "HIGH_CURRENT", 2: "GIMBAL"},
                                                                     cfg.motor_type)),
            "motor.current_control.Iq_setpoint": ro("float", lambda: _div(self.torque_cmd, cfg.torque_constant)),
            "motor.current_control.Iq_measured": ro("float", self._iq_measured),
        }
        for name in ("pos_gain", "vel_gain", "vel_integrator_gain", "vel_limit", "vel_limit_tolerance", "inertia"):
            p[f"controller.config.{name}"] = field(cfg, name)
        for name in ("enable_vel_limit", "enable_current_mode_vel_limit", "enable_overspeed_error"):
            p[f"controller.config.{name}"] = field(cfg, name, "bool")
        for name in ("current_lim", "torque_constant", "torque_lim"):
            p[f"motor.config.{name}"] = field(cfg, name)
        return p

    def _iq_measured(self) -> float:
        kt = self.ctrl.config.motor_torque_constant or self.ctrl.config.torque_constant
        return _div(self.shaft_torque, kt)

    def _write_requested_state(self, value) -> None:
        self.requested_state = int(value)
        self._settled = False

    def _write_input_mode(self, value) -> bool:
        if value not in INPUT_MODES:
            return False  # emulator: a mode odrive_axis does not model is refused visibly ("not implemented")
        self.ctrl.set_input_mode(int(value))
        return True

    def _write_control_mode(self, value) -> bool:
        if value not in (1, 2, 3):
            return False
        self.ctrl.config.control_mode = CONTROL_MODES[int(value)]
        return True


def _div(a: float, b: float) -> float:
    """a / b with IEEE semantics (the board's float math never traps)."""
    try:
        return a / b
    except ZeroDivisionError:
        return math.nan if a == 0 or math.isnan(a) else math.copysign(math.inf, a) * math.copysign(1.0, b)


def _enum_value(table: dict[int, str], name: str) -> int:
    return next(k for k, v in table.items() if v == name)


@dataclass
class BoardFaults:
    """Link faults of one board: ``silent`` (reads and drops every line, answers nothing; the board keeps
    running, so its watchdog starves) and ``reply_delay_s`` (each line is handled that long after it arrived)."""

    silent: bool = False
    reply_delay_s: float = 0.0


class EmulatedBoard:
    """One ODrive v3 board: two :class:`EmulatedAxis`, its root properties, its firmware version and faults.

    Implements :class:`scooplab.hw.ascii_firmware.Board`.
    """

    def __init__(self, serial_number: int, dt_s: float, config: AxisConfig | None = None,
                 fw_version: tuple[int, int, int] = FW_VERSION_DEFAULT, encoder_model: str = "pll",
                 vbus_voltage: float = 24.0):
        cfg = board_file_config() if config is None else config
        self.axes = [EmulatedAxis(replace(cfg), dt_s, encoder_model) for _ in range(2)]
        self.fw_version = tuple(int(v) for v in fw_version)
        self.serial_number = int(serial_number)
        self.vbus_voltage = float(vbus_voltage)
        self.faults = BoardFaults()
        self._props = self._build_props()

    def _build_props(self) -> dict[str, Prop]:
        root = {
            "vbus_voltage": Prop("float", lambda: self.vbus_voltage),
            "ibus": Prop("float", lambda: 0.0),
            "serial_number": Prop("uint", lambda: self.serial_number),
        }
        for i, name in enumerate(("major", "minor", "revision")):
            root[f"fw_version_{name}"] = Prop("int", lambda i=i: self.fw_version[i])
        for i, name in enumerate(("major", "minor", "variant")):
            root[f"hw_version_{name}"] = Prop("int", lambda i=i: HW_VERSION[i])
        for n, axis in enumerate(self.axes):
            root.update({f"axis{n}.{path}": prop for path, prop in axis.props().items()})
        return root

    # --- scooplab.hw.ascii_firmware.Board ---------------------------------------------------------------
    def prop(self, path: str) -> Prop | None:
        return self._props.get(path)

    def set_position(self, axis, pos, vel_ff, torque_ff) -> None:
        self.axes[axis].set_position(pos, vel_ff, torque_ff)

    def set_velocity(self, axis, vel, torque_ff) -> None:
        self.axes[axis].set_velocity(vel, torque_ff)

    def set_torque(self, axis, torque) -> None:
        self.axes[axis].set_torque(torque)

    def feedback(self, axis) -> tuple[float, float]:
        a = self.axes[axis]
        return a.pos_estimate, a.vel_estimate

    def feed_watchdog(self, axis) -> None:
        self.axes[axis].feed_watchdog()

    def clear_errors(self) -> None:
        for a in self.axes:
            a.clear_errors()

    def info_lines(self) -> list[str]:
        hw, fw = HW_VERSION, self.fw_version
        return [f"Hardware version: {hw[0]}.{hw[1]}-{hw[2]}V", f"Firmware version: {fw[0]}.{fw[1]}.{fw[2]}",
                f"Serial number: {self.serial_number:012X}"]


class EmulatedBoards:
    """Boards and their plant, stepped together at the plant's ``dt_s`` (no clock, no I/O).

    Args:
        n_boards: number of boards (two axes each).
        plant: the mechanics of all ``2 n_boards`` axes (default: :class:`RotorPlant` at ``dt_s``).
        dt_s: step when no plant is given, s (1 ms: the simulation's rate; the velocity loop at vel_gain 1 on
            the bare rotor has k = 1.0 there, see ``scooplab.robots.gimbal_motor.velocity_loop_sample_factor``).
        config: every axis's boot configuration (default :func:`board_file_config`).
        fw_version: the firmware the boards report and whose reply format they use.
        encoder_model: "pll" (the board's estimator, as the simulation) or "exact".
    """

    def __init__(self, n_boards: int = 2, plant: Plant | None = None, dt_s: float = 1e-3,
                 config: AxisConfig | None = None, fw_version: tuple[int, int, int] = FW_VERSION_DEFAULT,
                 encoder_model: str = "pll"):
        self.plant = RotorPlant(2 * n_boards, dt_s) if plant is None else plant
        if self.plant.n_axes != 2 * n_boards:
            raise ValueError(f"plant has {self.plant.n_axes} axes, {n_boards} boards need {2 * n_boards}")
        self.dt_s = float(self.plant.dt_s)
        self.boards = [EmulatedBoard(0x2087377E3548 + i, self.dt_s, config, fw_version, encoder_model)
                       for i in range(n_boards)]
        self.axes = [a for b in self.boards for a in b.axes]
        self.steps = 0

    def step(self, n: int = 1) -> None:
        """Advance ``n`` steps of ``dt_s``; once everything is idle and at rest the rest go in one stride."""
        for done in range(n):
            if self.plant.at_rest() and all(a.settled for a in self.axes):
                for a in self.axes:
                    a.idle_forward(n - done)
                break
            pos, vel = self.plant.state()
            torques = [a.tick(pos[i], vel[i]) for i, a in enumerate(self.axes)]
            self.plant.step(torques)
        self.steps += n
