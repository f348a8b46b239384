"""Emulated ODrive boards stepped directly (no pty, no clock): state machine, watchdog, faults, the motor model."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scooplab.hw import ascii_protocol as ap
from scooplab.hw import odrive_enums as E
from scooplab.hw.ascii_firmware import execute_line
from scooplab.hw.emulated_board import EmulatedBoards
from scooplab.hw.emulated_plant import RotorPlant

DT = 1e-3


def cmd(board, line: str) -> str:
    return execute_line(board, line.encode()).decode().rstrip("\r\n")


def armed(**kw):
    """One board, axis 0 in POS_FILTER at vel_gain 1 and bandwidth 20 rad/s, closed loop."""
    hw = EmulatedBoards(1, **kw)
    b = hw.boards[0]
    for line in ("w axis0.controller.config.input_mode 3", "w axis0.controller.config.vel_gain 1",
                 "w axis0.controller.config.input_filter_bandwidth 20", "w axis0.requested_state 8"):
        assert cmd(b, line) == ""
    hw.step(1)
    assert cmd(b, "r axis0.current_state") == "8"
    return hw, b


def test_boots_as_the_authors_board_file():
    b = EmulatedBoards(2).boards[1]
    assert cmd(b, "r axis1.current_state") == "1"
    assert cmd(b, "r axis1.controller.config.input_mode") == "1"
    assert cmd(b, "r axis1.controller.config.vel_gain") == "0.166700"
    assert cmd(b, "r axis1.controller.config.pos_gain") == "20.000000"
    assert cmd(b, "r axis1.config.enable_watchdog") == "0"
    assert cmd(b, "r fw_version_minor") == "5" and cmd(b, "r vbus_voltage") == "24.000000"
    assert cmd(b, "i").splitlines()[1] == "Firmware version: 0.5.1"


def test_requested_state_is_taken_at_the_next_tick_and_reads_back_zero():
    hw = EmulatedBoards(1)
    b = hw.boards[0]
    cmd(b, "w axis0.requested_state 8")
    assert cmd(b, "r axis0.current_state") == "1"
    hw.step(1)
    assert (cmd(b, "r axis0.current_state"), cmd(b, "r axis0.requested_state")) == ("8", "0")
    cmd(b, "w axis0.requested_state 4")            # motor calibration: not modelled
    hw.step(1)
    assert cmd(b, "r axis0.current_state") == "1" and int(cmd(b, "r axis0.error")) == E.AXIS_ERROR_INVALID_STATE


def test_set_point_moves_the_axis_through_the_input_filter():
    hw, b = armed()
    cmd(b, "p 0 0.25")
    hw.step(600)                                   # 20 rad/s double pole: 1 - 13 e^-12 = 99.99 % at 0.6 s
    pos, vel = map(float, cmd(b, "f 0").split())
    assert pos == pytest.approx(0.25, abs=0.003) and abs(vel) < 0.05
    assert hw.plant.pos[0] == pytest.approx(0.25, abs=0.003)
    assert float(cmd(b, "r axis0.controller.pos_setpoint")) == pytest.approx(0.25, abs=1e-4)
    assert hw.plant.pos[1] == 0.0                  # axis 1 idle, untouched


def test_high_gain_step_is_stable_at_the_emulators_rate():
    hw, b = armed()
    cmd(b, "w axis0.controller.config.pos_gain 300")
    cmd(b, "w axis0.controller.config.input_filter_bandwidth 100")
    cmd(b, "p 0 0.1")
    hw.step(500)
    assert cmd(b, "r axis0.error") == "0" and hw.plant.pos[0] == pytest.approx(0.1, abs=0.002)


def test_watchdog_expires_after_its_timeout_and_drops_to_idle():
    hw, b = armed()
    cmd(b, "w axis0.config.watchdog_timeout 0.1")
    cmd(b, "u 0")                                  # feed, then enable: the counter holds the last feed's reload
    cmd(b, "w axis0.config.enable_watchdog 1")
    cmd(b, "u 0")
    for _ in range(3):                             # fed every 50 ms: stays armed
        hw.step(50)
        cmd(b, "p 0 0.01")
    hw.step(100)
    assert cmd(b, "r axis0.current_state") == "8"
    hw.step(1)                                     # 101 ms after the last feed
    assert cmd(b, "r axis0.current_state") == "1"
    assert int(cmd(b, "r axis0.error")) == E.AXIS_ERROR_WATCHDOG_TIMER_EXPIRED
    cmd(b, "w axis0.requested_state 8")            # errors block arming until cleared
    hw.step(1)
    assert cmd(b, "r axis0.current_state") == "1"
    cmd(b, "w axis0.error 0")
    cmd(b, "w axis0.requested_state 8")            # arming feeds the watchdog
    hw.step(1)
    assert cmd(b, "r axis0.current_state") == "8"


def test_enabling_the_watchdog_without_a_feed_expires_at_once():
    hw, b = armed()
    cmd(b, "w axis0.config.watchdog_timeout 0.5")
    cmd(b, "w axis0.config.enable_watchdog 1")    # last feed was at arming, with timeout 0
    hw.step(1)
    assert int(cmd(b, "r axis0.error")) == E.AXIS_ERROR_WATCHDOG_TIMER_EXPIRED


def test_idle_stride_matches_tick_by_tick():
    """The idle fast path (one stride over settled, idle axes) expires the watchdog on the same step: a
    0.0372 s timeout reloads 297 ticks of 8 kHz, 8 per step; the check finds the counter empty at step 38."""
    for stride in (True, False):
        hw = EmulatedBoards(1)
        b = hw.boards[0]
        hw.step(5)
        cmd(b, "w axis1.config.watchdog_timeout 0.0372")
        cmd(b, "u 1")
        cmd(b, "w axis1.config.enable_watchdog 1")
        if stride:
            assert all(a.settled for a in hw.axes) and hw.plant.at_rest()
            hw.step(37)
        else:
            for _ in range(37):
                hw.axes[1]._settled = False        # force the full tick
                hw.step(1)
        assert cmd(b, "r axis1.error") == "0"
        hw.step(1)
        assert int(cmd(b, "r axis1.error")) == E.AXIS_ERROR_WATCHDOG_TIMER_EXPIRED


def test_injected_axis_error_disarms_and_persists_until_cleared():
    hw, b = armed()
    b.axes[0].inject_error()
    hw.step(1)
    assert cmd(b, "r axis0.current_state") == "1"
    assert int(cmd(b, "r axis0.error")) == E.AXIS_ERROR_MOTOR_FAILED
    assert int(cmd(b, "r axis0.motor.error")) == E.MOTOR_ERROR_DRV_FAULT
    for path in ("error", "motor.error"):
        cmd(b, f"w axis0.{path} 0")
    cmd(b, "w axis0.requested_state 8")
    hw.step(1)
    assert cmd(b, "r axis0.current_state") == "8"


def test_lost_encoder_freezes_the_estimate_while_the_rotor_coasts():
    hw, b = armed()
    cmd(b, "p 0 0.5")
    hw.step(60)                                    # moving
    b.axes[0].lose_encoder()
    hw.step(1)
    frozen = cmd(b, "f 0")
    hw.step(20)
    assert cmd(b, "f 0") == frozen and frozen.endswith(" 0.000000")
    assert abs(hw.plant.vel[0]) > 0.1              # the shaft still turns, unpowered
    assert cmd(b, "r axis0.current_state") == "1"
    assert int(cmd(b, "r axis0.error")) & E.AXIS_ERROR_ENCODER_FAILED
    assert int(cmd(b, "r axis0.encoder.error")) == E.ENCODER_ERROR_ABS_SPI_COM_FAIL
    cmd(b, "w axis0.error 0")
    cmd(b, "w axis0.encoder.error 0")
    hw.step(1)                                     # still lost: the error comes straight back
    assert int(cmd(b, "r axis0.error")) & E.AXIS_ERROR_ENCODER_FAILED
    b.axes[0].restore_encoder()
    cmd(b, "w axis0.error 0")
    cmd(b, "w axis0.encoder.error 0")
    hw.step(1)
    assert cmd(b, "r axis0.error") == "0"


def test_overspeed_is_a_controller_failure():
    hw, b = armed()
    cmd(b, "w axis0.controller.config.enable_current_mode_vel_limit 0")
    cmd(b, "w axis0.controller.config.input_mode 1")  # PASSTHROUGH: POS_FILTER would ignore input_torque
    cmd(b, "c 0 0.4")                              # torque mode, full torque, nothing limits the speed
    hw.step(500)
    assert int(cmd(b, "r axis0.controller.error")) == 0x1  # OVERSPEED
    assert int(cmd(b, "r axis0.error")) == E.AXIS_ERROR_CONTROLLER_FAILED
    assert cmd(b, "r axis0.current_state") == "1"


def test_nan_set_point_is_a_modulation_fault_not_a_crash():
    hw, b = armed()
    cmd(b, "p 0 nan")
    hw.step(3)
    assert int(cmd(b, "r axis0.motor.error")) == E.MOTOR_ERROR_MODULATION_MAGNITUDE
    assert cmd(b, "r axis0.current_state") == "1"


def test_unmodelled_settings_are_refused_visibly():
    b = EmulatedBoards(1).boards[0]
    assert cmd(b, "w axis0.controller.config.input_mode 5") == "not implemented"   # TRAP_TRAJ
    assert cmd(b, "w axis0.controller.config.control_mode 0") == "not implemented"  # VOLTAGE
    assert cmd(b, "t 0 1") == "not implemented"
    assert cmd(b, "w axis0.controller.config.pos_gain") == "not implemented"        # no value


def test_firmware_052_checksummed_replies_lack_the_line_end():
    b = EmulatedBoards(1, fw_version=(0, 5, 2)).boards[0]
    line = ap.encode_line("r fw_version_revision", with_checksum=True).rstrip(b"\n")
    assert execute_line(b, line) == b"2*50"
    b.axes[0].inject_error()
    execute_line(b, b"sc")                         # 0.5.2 added "sc": clear errors
    assert b.axes[0].error == 0


def test_free_rotor_stops_by_friction_and_the_group_goes_quiet():
    plant = RotorPlant(2, DT)
    plant.vel[0] = 0.5
    hw = EmulatedBoards(1, plant=plant)
    hw.step(3000)
    assert plant.vel[0] == 0.0 and 0.0 < plant.pos[0] < 0.5
    assert plant.at_rest() and all(a.settled for a in hw.axes)


def test_plant_must_match_the_boards():
    with pytest.raises(ValueError, match="4"):
        EmulatedBoards(2, plant=RotorPlant(2, DT))


VOCAB = ["w axis0.controller.config.torque_constant 0", "w axis0.controller.config.vel_gain inf",
         "w axis0.config.watchdog_timeout nan", "w axis0.config.enable_watchdog 1", "w axis0.requested_state 8",
         "w axis0.controller.config.input_filter_bandwidth nan", "w axis0.motor.config.torque_constant 0",
         "w axis0.motor.config.current_lim -1", "w axis0.controller.config.vel_limit 0", "p 0 1e30", "p 0 nan 1e38",
         "v 0 inf", "c 0 -inf", "r axis0.motor.current_control.Iq_setpoint",
         "r axis0.motor.current_control.Iq_measured", "w axis0.controller.config.input_mode 1",
         "w axis0.controller.config.control_mode 2", "w axis0.error 0", "u 0", "f 0", "sr", "ss"]


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(VOCAB), st.integers(0, 30)), max_size=10))
def test_hostile_settings_never_crash_the_model(script):
    hw = EmulatedBoards(1)
    b = hw.boards[0]
    for line, steps in script:
        reply = execute_line(b, line.encode())
        assert reply == b"" or reply.endswith(b"\r\n")
        hw.step(steps)
