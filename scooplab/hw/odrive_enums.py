"""ODrive firmware 0.5.1 enum values and error flags, as on the board (``Firmware/odrive-interface.yaml`` of tag
``fw-v0.5.1``: flags are numbered from bit 0 in file order unless a ``bit:`` is given).

The axis error layout is 0.5.1's. From 0.5.2 the component failures (``MOTOR_FAILED``, ``ENCODER_FAILED``,
``CONTROLLER_FAILED``, ...) left ``axis.error`` for the components' own ``error`` properties; the watchdog bit
``WATCHDOG_TIMER_EXPIRED`` = 0x800 and ``INVALID_STATE`` = 0x1 are the same in every 0.5.x. Controller errors
are those of :mod:`scooplab.robots.odrive_axis`.
"""

from __future__ import annotations

from scooplab.robots.odrive_axis import (
    CONTROLLER_ERROR_INVALID_INPUT_MODE,
    CONTROLLER_ERROR_OVERSPEED,
    CONTROLLER_ERROR_UNSTABLE_GAIN,
)

# ODrive.Axis.AxisState
AXIS_STATE_UNDEFINED = 0
AXIS_STATE_IDLE = 1
AXIS_STATE_CLOSED_LOOP_CONTROL = 8
AXIS_STATES = {0: "UNDEFINED", 1: "IDLE", 2: "STARTUP_SEQUENCE", 3: "FULL_CALIBRATION_SEQUENCE",
               4: "MOTOR_CALIBRATION", 5: "SENSORLESS_CONTROL", 6: "ENCODER_INDEX_SEARCH",
               7: "ENCODER_OFFSET_CALIBRATION", 8: "CLOSED_LOOP_CONTROL", 9: "LOCKIN_SPIN", 10: "ENCODER_DIR_FIND",
               11: "HOMING"}

# ODrive.Controller.ControlMode / InputMode (the ones the rig uses; odrive_axis models these)
CONTROL_MODE_TORQUE = 1
CONTROL_MODE_VELOCITY = 2
CONTROL_MODE_POSITION = 3
INPUT_MODE_PASSTHROUGH = 1
INPUT_MODE_POS_FILTER = 3

# ODrive.Axis.Error (0.5.1)
AXIS_ERROR_INVALID_STATE = 0x1
AXIS_ERROR_MOTOR_FAILED = 0x40
AXIS_ERROR_ENCODER_FAILED = 0x100
AXIS_ERROR_CONTROLLER_FAILED = 0x200
AXIS_ERROR_WATCHDOG_TIMER_EXPIRED = 0x800
AXIS_ERRORS = {0x1: "INVALID_STATE", 0x2: "DC_BUS_UNDER_VOLTAGE", 0x4: "DC_BUS_OVER_VOLTAGE",
               0x8: "CURRENT_MEASUREMENT_TIMEOUT", 0x10: "BRAKE_RESISTOR_DISARMED", 0x20: "MOTOR_DISARMED",
               0x40: "MOTOR_FAILED", 0x80: "SENSORLESS_ESTIMATOR_FAILED", 0x100: "ENCODER_FAILED",
               0x200: "CONTROLLER_FAILED", 0x400: "POS_CTRL_DURING_SENSORLESS", 0x800: "WATCHDOG_TIMER_EXPIRED",
               0x1000: "MIN_ENDSTOP_PRESSED", 0x2000: "MAX_ENDSTOP_PRESSED", 0x4000: "ESTOP_REQUESTED",
               0x20000: "HOMING_WITHOUT_ENDSTOP", 0x40000: "OVER_TEMP"}

# ODrive.Motor.Error (0.5.1)
MOTOR_ERROR_DRV_FAULT = 0x8
MOTOR_ERROR_MODULATION_MAGNITUDE = 0x80
MOTOR_ERRORS = {0x1: "PHASE_RESISTANCE_OUT_OF_RANGE", 0x2: "PHASE_INDUCTANCE_OUT_OF_RANGE", 0x4: "ADC_FAILED",
                0x8: "DRV_FAULT", 0x10: "CONTROL_DEADLINE_MISSED", 0x20: "NOT_IMPLEMENTED_MOTOR_TYPE",
                0x40: "BRAKE_CURRENT_OUT_OF_RANGE", 0x80: "MODULATION_MAGNITUDE", 0x100: "BRAKE_DEADTIME_VIOLATION",
                0x200: "UNEXPECTED_TIMER_CALLBACK", 0x400: "CURRENT_SENSE_SATURATION",
                0x1000: "CURRENT_LIMIT_VIOLATION", 0x2000: "BRAKE_DUTY_CYCLE_NAN",
                0x4000: "DC_BUS_OVER_REGEN_CURRENT", 0x8000: "DC_BUS_OVER_CURRENT"}

# ODrive.Encoder.Error (0.5.1); the AS5048A is read over SPI, so a lost encoder shows as ABS_SPI_COM_FAIL
ENCODER_ERROR_ABS_SPI_COM_FAIL = 0x80
ENCODER_ERRORS = {0x1: "UNSTABLE_GAIN", 0x2: "CPR_POLEPAIRS_MISMATCH", 0x4: "NO_RESPONSE",
                  0x8: "UNSUPPORTED_ENCODER_MODE", 0x10: "ILLEGAL_HALL_STATE", 0x20: "INDEX_NOT_FOUND_YET",
                  0x40: "ABS_SPI_TIMEOUT", 0x80: "ABS_SPI_COM_FAIL", 0x100: "ABS_SPI_NOT_READY"}

CONTROLLER_ERRORS = {CONTROLLER_ERROR_OVERSPEED: "OVERSPEED", CONTROLLER_ERROR_INVALID_INPUT_MODE: "INVALID_INPUT_MODE",
                     CONTROLLER_ERROR_UNSTABLE_GAIN: "UNSTABLE_GAIN", 0x8: "INVALID_MIRROR_AXIS",
                     0x10: "INVALID_LOAD_ENCODER", 0x20: "INVALID_ESTIMATE"}


def describe_flags(bits: int, names: dict[int, str]) -> str:
    """``"WATCHDOG_TIMER_EXPIRED|ENCODER_FAILED"`` for the set bits (unknown bits in hex), ``"NONE"`` for 0."""
    if not bits:
        return "NONE"
    parts = [name for bit, name in sorted(names.items()) if bits & bit]
    unknown = bits & ~sum(names)
    if unknown:
        parts.append(f"0x{unknown:x}")
    return "|".join(parts)
