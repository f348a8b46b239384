"""The ODrive ASCII client against the emulator over real pseudo-terminals, and against a hostile scripted port.

Deadlines are measured: a silent or late board must raise :class:`OdriveTimeout` within the deadline plus
``tests.hw_helpers.SLACK_S`` (scheduling on a loaded machine), before a late reply could have come.
"""

from __future__ import annotations

import sys
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scooplab.hw import odrive_enums as E
from scooplab.hw.ascii_protocol import AsciiProtocolError, DeviceReplyError
from scooplab.hw.deadline import HardwareError
from scooplab.hw.odrive_ascii import (
    AsciiLink,
    AxisErrors,
    AxisFault,
    OdriveAscii,
    OdriveTimeout,
    SerialUnavailable,
    VerifyError,
)
from tests.hw_helpers import SLACK_S, arm, wait_for

DEADLINE_S = 0.05
LATE_S = DEADLINE_S + SLACK_S + 0.2   # a late board replies after any deadline the tests accept as kept


# --- against the emulator over a pty ---------------------------------------------------------------------------
@pytest.fixture
def emu():
    pytest.importorskip("serial")
    from scooplab.hw.emulator import OdriveEmulator

    with OdriveEmulator(n_boards=2) as e:
        yield e
    assert e.internal_errors == []


@pytest.fixture
def board(emu):
    with OdriveAscii(emu.paths[0], timeout_s=DEADLINE_S) as b:
        yield b


def test_reads_writes_and_verified_writes(emu, board):
    assert board.fw_version == (0, 5, 1) and len(emu.paths) == 2
    assert board.read_float("vbus_voltage") == 24.0
    assert board.read_bool("axis1.config.enable_watchdog") is False
    board.write("axis0.controller.config.pos_gain", 37.5)
    assert board.read_float("axis0.controller.config.pos_gain") == 37.5
    assert board.read_floats(["vbus_voltage", "axis0.controller.config.pos_gain"]) == [24.0, 37.5]  # pipelined
    assert board.write_verified("axis0.controller.config.input_filter_bandwidth", 123.456789) == "123.45678"  # float32
    assert board.write_verified("axis1.config.enable_watchdog", True) == "1"
    with pytest.raises(AsciiProtocolError, match="9-character"):
        board.read_int("serial_number")         # 48 bits do not fit in r's 9 characters


def test_rejected_and_unverifiable_writes(board):
    with pytest.raises(DeviceReplyError, match="not implemented"):
        board.write_verified("axis0.current_state", 8)          # read-only
    with pytest.raises(DeviceReplyError) as info:
        board.write_verified("axis0.no_such_thing", 1.0)         # the w and the r both fail
    assert info.value.reply == "invalid property"
    assert board.read_float("vbus_voltage") == 24.0              # still in step with the board


def test_a_silent_write_rejected_surfaces_at_the_next_exchange(board):
    board.write("axis0.controller.config.no_such_gain", 1.0)
    with pytest.raises(DeviceReplyError, match="no_such_gain"):
        board.read("vbus_voltage")
    assert board.read("vbus_voltage") == "24.000000"


def test_set_points_move_the_emulated_axis(emu, board):
    axis = board.axes[0]
    arm(axis)
    axis.set_input_pos(0.25)
    assert wait_for(lambda: abs(axis.feedback()[0] - 0.25) < 0.005, 1.5)
    (p0, _), (p1, _) = board.feedback()
    assert abs(p0 - 0.25) < 0.005 and p1 == 0.0                 # both axes in one round trip
    assert axis.errors() == AxisErrors(0, 0, 0, 0) and not axis.errors().any


def test_watchdog_expiry_sets_the_error_and_idles_the_axis(board):
    axis = board.axes[0]
    arm(axis)
    axis.enable_watchdog(0.05)
    for _ in range(20):                                          # fed every 10 ms by set points: stays armed
        axis.set_input_pos(0.0)
        time.sleep(0.01)
    assert axis.current_state() == E.AXIS_STATE_CLOSED_LOOP_CONTROL
    assert wait_for(lambda: axis.current_state() == E.AXIS_STATE_IDLE, 0.05 + SLACK_S)
    assert axis.errors().axis == E.AXIS_ERROR_WATCHDOG_TIMER_EXPIRED
    with pytest.raises(AxisFault, match="WATCHDOG_TIMER_EXPIRED"):
        axis.request_state(E.AXIS_STATE_CLOSED_LOOP_CONTROL)    # errors block arming
    axis.disable_watchdog()
    axis.clear_errors()
    axis.request_state(E.AXIS_STATE_CLOSED_LOOP_CONTROL)


@pytest.mark.parametrize("fault", ["silent", "late"])
def test_a_silent_or_late_board_raises_within_its_deadline(emu, board, fault):
    if fault == "silent":
        emu.set_silent(0)
    else:
        emu.set_reply_delay(0, LATE_S)
    for _ in range(3):
        start = time.monotonic()
        with pytest.raises(OdriveTimeout) as info:
            board.read("axis0.error")
        elapsed = time.monotonic() - start
        assert DEADLINE_S <= elapsed < DEADLINE_S + SLACK_S, elapsed
        assert info.value.elapsed_s >= DEADLINE_S and isinstance(info.value, HardwareError)
    emu.set_silent(0, False)
    emu.set_reply_delay(0, 0.2 * DEADLINE_S)                     # late but within the deadline: fine again
    time.sleep(LATE_S)                                           # let the stale replies land (resync drops them)
    assert board.read("vbus_voltage") == "24.000000"
    assert board.read_int("axis0.current_state") == E.AXIS_STATE_IDLE


def test_a_silent_board_starves_its_watchdog(emu, board):
    axis = board.axes[1]
    arm(axis)
    axis.enable_watchdog(0.05)
    emu.set_silent(0)
    time.sleep(0.1)
    emu.set_silent(0, False)
    assert axis.current_state() == E.AXIS_STATE_IDLE
    assert axis.errors().axis == E.AXIS_ERROR_WATCHDOG_TIMER_EXPIRED


def test_disarm_idles_both_axes_and_a_silent_board_fails_within_the_deadline(emu, board):
    for axis in board.axes:
        arm(axis)
    board.disarm()
    assert [a.current_state() for a in board.axes] == [E.AXIS_STATE_IDLE] * 2
    arm(board.axes[0])
    emu.set_silent(0)
    start = time.monotonic()
    with pytest.raises(OdriveTimeout):
        board.disarm()
    assert time.monotonic() - start < DEADLINE_S + SLACK_S


def test_the_link_recovers_at_the_rigs_20_ms_deadline(emu):
    with OdriveAscii(emu.paths[1], timeout_s=0.02) as b:
        emu.set_silent(1)
        with pytest.raises(OdriveTimeout):
            b.read("vbus_voltage")
        emu.set_silent(1, False)
        assert b.read("vbus_voltage") == "24.000000"   # resync (10 ms quiet) and the reply fit in 20 ms


def test_an_injected_axis_error_disarms_and_is_reported(emu, board):
    axis = board.axes[1]
    arm(axis)
    emu.inject_axis_error(0, 1)
    assert wait_for(lambda: axis.current_state() == E.AXIS_STATE_IDLE, 0.2)
    errors = axis.errors()
    assert errors.axis == E.AXIS_ERROR_MOTOR_FAILED and errors.motor == E.MOTOR_ERROR_DRV_FAULT
    assert "DRV_FAULT" in errors.describe()
    with pytest.raises(AxisFault, match="MOTOR_FAILED"):
        axis.request_state(E.AXIS_STATE_CLOSED_LOOP_CONTROL)
    axis.clear_errors()
    axis.request_state(E.AXIS_STATE_CLOSED_LOOP_CONTROL)


def test_a_lost_encoder_freezes_feedback_and_disarms(emu, board):
    axis = board.axes[0]
    arm(axis, bandwidth=5.0)
    axis.set_input_pos(1.0)                                      # slow move, then the encoder goes
    time.sleep(0.1)
    emu.lose_encoder(0, 0)
    assert wait_for(lambda: axis.current_state() == E.AXIS_STATE_IDLE, 0.2)
    frozen = axis.feedback()
    time.sleep(0.05)
    assert axis.feedback() == frozen and frozen[1] == 0.0
    errors = axis.errors()
    assert errors.axis & E.AXIS_ERROR_ENCODER_FAILED and errors.encoder == E.ENCODER_ERROR_ABS_SPI_COM_FAIL
    with pytest.raises(AxisFault, match="ENCODER_FAILED"):
        axis.clear_errors()                                      # still lost: the error comes back at once
    emu.lose_encoder(0, 0, lost=False)
    axis.clear_errors()


def test_checksums_over_the_link(emu):
    with OdriveAscii(emu.paths[1], timeout_s=DEADLINE_S, with_checksum=True) as b:
        assert b.read_float("vbus_voltage") == 24.0
        b.axes[0].set_gains(pos_gain=55.0)
        assert b.read_float("axis0.controller.config.pos_gain") == 55.0
        with pytest.raises(DeviceReplyError):
            b.read("axis0.nope")


def test_checksums_are_refused_on_firmware_052():
    pytest.importorskip("serial")
    from scooplab.hw.emulator import OdriveEmulator

    with OdriveEmulator(n_boards=1, fw_version=(0, 5, 2)) as e:
        with pytest.raises(AsciiProtocolError, match="0.5.2"):
            OdriveAscii(e.paths[0], timeout_s=DEADLINE_S, with_checksum=True)
        with OdriveAscii(e.paths[0], timeout_s=DEADLINE_S) as b:
            assert b.fw_version == (0, 5, 2)


def test_a_vanished_device_is_a_hardware_error():
    pytest.importorskip("serial")
    from scooplab.hw.emulator import OdriveEmulator

    e = OdriveEmulator(n_boards=1).start()
    b = OdriveAscii(e.paths[0], timeout_s=DEADLINE_S)
    e.stop()
    with pytest.raises(HardwareError):
        b.read("vbus_voltage")
    b.close()
    with pytest.raises(SerialUnavailable, match="cannot open"):
        OdriveAscii("/dev/does-not-exist", timeout_s=DEADLINE_S)


def test_missing_pyserial_is_one_clear_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "serial", None)
    with pytest.raises(SerialUnavailable) as info:
        AsciiLink("/dev/ttyACM0")
    assert "pip install" in str(info.value) and "\n" not in str(info.value)


# --- against a hostile scripted port (no pyserial needed) ------------------------------------------------------
class ScriptedPort:
    """A serial-port stand-in that answers each written line with the next scripted reply (bytes)."""

    def __init__(self, replies):
        self.replies = list(replies)
        self.sent = b""
        self._out = b""

    def __call__(self, port, **kw):
        return self

    def write(self, data):
        self.sent += data
        for _ in range(data.count(b"\n")):
            if self.replies:
                self._out += self.replies.pop(0)

    def read(self, n=1):
        if not self._out:
            time.sleep(0.001)
        chunk, self._out = self._out[:n], self._out[n:]
        return chunk

    @property
    def in_waiting(self):
        return len(self._out)

    def close(self):
        pass


def link(replies, **kw):
    return AsciiLink("scripted", timeout_s=0.02, serial_factory=ScriptedPort(replies), **kw)


def test_verified_write_that_reads_back_another_value():
    board = OdriveAscii("scripted", timeout_s=0.02, verify_firmware=False,
                        serial_factory=ScriptedPort([b"", b"2.000000\r\n"]))  # w: silent; r: 2
    with pytest.raises(VerifyError, match="holds 2.000000"):
        board.write_verified("axis0.controller.config.pos_gain", 1.0)


def test_scripted_good_and_bad_replies():
    assert link([b"24.000000\r\n"]).request("r vbus_voltage") == "24.000000"
    assert link([b"8*56\r\n"], with_checksum=True).request("r axis0.current_state") == "8"
    for bad, checksum in ((b"8*57\r\n", True), (b"8\r\n", True), (b"\xff\xfe\r\n", False), (b"x" * 600, False)):
        with pytest.raises(AsciiProtocolError):
            link([bad], with_checksum=checksum).request("r axis0.current_state")
    with pytest.raises(OdriveTimeout):
        link([b"24.0"]).request("r vbus_voltage")             # no line end


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(replies=st.lists(st.binary(max_size=40) | st.sampled_from(
    [b"invalid property\r\n", b"not implemented\r\n", b"0.1 0.2\r\n", b"1\r\n", b"\r\n", b"*\r\n", b"nan inf\r\n"]),
    max_size=4), with_checksum=st.booleans())
def test_hostile_ports_raise_only_hardware_errors(replies, with_checksum):
    from scooplab.hw.ascii_protocol import parse_feedback

    board_link = AsciiLink("scripted", timeout_s=0.003, with_checksum=with_checksum,
                           serial_factory=ScriptedPort(replies), resync_quiet_s=0.001)
    for _ in range(2):
        try:
            board_link.send("p 0 0.1")
            parse_feedback(board_link.request("f 0"))
        except HardwareError:
            pass


def test_a_failed_pipelined_exchange_leaves_the_link_in_step(board):
    with pytest.raises(DeviceReplyError):
        board.link.exchange(["r axis0.nope", "r axis0.current_state", "r vbus_voltage"])
    assert board.read("vbus_voltage") == "24.000000"
    assert board.feedback() == [(0.0, 0.0), (0.0, 0.0)]
