"""What both ODrive transports share: the axis error words, the faults, and the axis configuration and state
logic written once over a board's primitives (``read_int``, ``write``, ``write_verified``) and the axis's own
``path``, ``feed_watchdog`` and ``errors``; `AsciiAxis` and `UsbAxis` differ only in how those travel."""

from __future__ import annotations

import time
from dataclasses import dataclass

from scooplab.hw import odrive_enums as E
from scooplab.hw.deadline import HardwareError


class VerifyError(HardwareError):
    """A verified write read back something else than what was written."""


class AxisFault(HardwareError):
    """An axis reports errors, or did not reach the state it was asked for. ``errors``: its :class:`AxisErrors`."""

    def __init__(self, message: str, errors: AxisErrors | None = None):
        super().__init__(message)
        self.errors = errors


@dataclass(frozen=True)
class AxisErrors:
    """An axis's error words (0.5.1 layout, :mod:`scooplab.hw.odrive_enums`)."""

    axis: int
    motor: int
    encoder: int
    controller: int

    @property
    def any(self) -> bool:
        return bool(self.axis or self.motor or self.encoder or self.controller)

    def describe(self) -> str:
        """``axis WATCHDOG_TIMER_EXPIRED; motor NONE; ...`` for the operator."""
        return "; ".join(f"{name} {E.describe_flags(bits, table)}" for name, bits, table in (
            ("axis", self.axis, E.AXIS_ERRORS), ("motor", self.motor, E.MOTOR_ERRORS),
            ("encoder", self.encoder, E.ENCODER_ERRORS), ("controller", self.controller, E.CONTROLLER_ERRORS)))


_ERROR_PATHS = ("error", "motor.error", "encoder.error", "controller.error")


class AxisSetup:
    """Mixin of `AsciiAxis` and `UsbAxis`: verified configuration, state requests. Units: turns, turns/s, Nm,
    rad/s."""

    # --- configuration (verified) -----------------------------------------------------------------------
    def set_gains(self, pos_gain: float | None = None, vel_gain: float | None = None,
                  vel_integrator_gain: float | None = None) -> None:
        """Controller gains, each written and read back: pos_gain (turn/s)/turn, vel_gain Nm/(turn/s),
        vel_integrator_gain Nm/turn."""
        for name, value in (("pos_gain", pos_gain), ("vel_gain", vel_gain),
                            ("vel_integrator_gain", vel_integrator_gain)):
            if value is not None:
                self.board.write_verified(self.path(f"controller.config.{name}"), float(value))

    def set_input_filter_bandwidth(self, bandwidth_rad_s: float) -> None:
        self.board.write_verified(self.path("controller.config.input_filter_bandwidth"), float(bandwidth_rad_s))

    def set_input_mode(self, mode: int) -> None:
        """``controller.config.input_mode`` (1 PASSTHROUGH, 3 POS_FILTER), verified."""
        self.board.write_verified(self.path("controller.config.input_mode"), int(mode))

    def enable_watchdog(self, timeout_s: float) -> None:
        """Watchdog on with ``timeout_s``: timeout written, fed, then enabled (each verified). Feeding before
        enabling matters: the counter holds the reload of the *last* feed, so enabling after a bare timeout
        write would expire at once."""
        self.board.write_verified(self.path("config.watchdog_timeout"), float(timeout_s))
        self.feed_watchdog()
        self.board.write_verified(self.path("config.enable_watchdog"), True)
        self.feed_watchdog()

    def disable_watchdog(self) -> None:
        self.board.write_verified(self.path("config.enable_watchdog"), False)

    # --- state and errors -------------------------------------------------------------------------------
    def current_state(self) -> int:
        return self.board.read_int(self.path("current_state"))

    def request_state(self, state: int, *, timeout_s: float = 0.5, poll_s: float = 0.005) -> None:
        """Write ``requested_state`` and wait until ``current_state`` reports it.

        Raises:
            AxisFault: the axis reports errors (an axis with errors stays IDLE), or is not there by the timeout.
            OdriveTimeout: the board stopped answering.
        """
        self.board.write(self.path("requested_state"), int(state))
        deadline = time.monotonic() + timeout_s
        while True:
            now_state = self.current_state()
            if now_state == state:
                return
            errors = self.errors()   # an axis with errors never arms: no point waiting
            if errors.any or time.monotonic() >= deadline:
                raise AxisFault(f"{self.board.port} axis{self.index}: {E.AXIS_STATES.get(now_state, now_state)}, not "
                                f"{E.AXIS_STATES.get(state, state)} as requested ({errors.describe()})", errors)
            time.sleep(poll_s)
