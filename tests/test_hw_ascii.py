"""ODrive ASCII protocol (fw 0.5.x): host formatting/parsing against the board side, checksums, hostile input."""

from __future__ import annotations

import contextlib
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scooplab.hw import ascii_firmware as fw
from scooplab.hw import ascii_protocol as ap
from scooplab.hw.ascii_protocol import AsciiProtocolError, ChecksumError, DeviceReplyError

FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
float32s = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False, width=32)


class RecordingBoard:
    """A fw.Board that records what the firmware side hands it."""

    fw_version = (0, 5, 1)

    def __init__(self):
        self.calls = []
        self.values = {"axis0.controller.input_pos": fw.Prop("float", lambda: 1.5, lambda v: self.calls.append(v)),
                       "axis0.current_state": fw.Prop("int", lambda: 8),
                       "axis1.config.enable_watchdog": fw.Prop("bool", lambda: True, lambda v: self.calls.append(v))}

    def prop(self, path):
        return self.values.get(path)

    def set_position(self, axis, pos, vel_ff, torque_ff):
        self.calls.append(("p", axis, pos, vel_ff, torque_ff))

    def set_velocity(self, axis, vel, torque_ff):
        self.calls.append(("v", axis, vel, torque_ff))

    def set_torque(self, axis, torque):
        self.calls.append(("c", axis, torque))

    def feedback(self, axis):
        return (-0.30837726593, 1.25)

    def feed_watchdog(self, axis):
        self.calls.append(("u", axis))

    def info_lines(self):
        return ["Firmware version: 0.5.1"]

    def clear_errors(self):
        self.calls.append("sc")


def run(board, command: str, with_checksum: bool = False) -> bytes:
    return fw.execute_line(board, ap.encode_line(command, with_checksum=with_checksum).rstrip(b"\n"))


# --- checksums and line format --------------------------------------------------------------------------------
def test_checksum_matches_the_firmware_docs_example():
    assert ap.encode_line("r vbus_voltage", with_checksum=True) == b"r vbus_voltage *93\n"
    assert fw.split_command(b"r vbus_voltage *93") == ("r vbus_voltage ", True)


def test_bad_checksum_gets_no_reply_and_good_one_a_checksummed_reply():
    board = RecordingBoard()
    assert fw.execute_line(board, b"r axis0.current_state *1") == b""
    assert fw.execute_line(board, b"p 0 1 *0") == b"" and board.calls == []
    reply = run(board, "r axis0.current_state", with_checksum=True)
    assert reply == b"8*56\r\n" and ap.decode_reply(reply, with_checksum=True) == "8"
    assert ap.decode_reply(run(board, "r axis0.current_state"), with_checksum=False) == "8"


def test_reply_formats_per_firmware_version():
    assert fw.encode_reply("8", True, (0, 5, 1)) == b"8*56\r\n"
    assert fw.encode_reply("8", True, (0, 5, 2)) == b"8*56"       # 0.5.2: no line end after a checksum
    assert fw.encode_reply("8", True, (0, 5, 6)) == b"8*56\r\n"
    assert fw.encode_reply("8", False, (0, 5, 2)) == b"8\r\n"
    long = fw.encode_reply("x" * 80, False, (0, 5, 1))            # respond()'s 64-byte buffer
    assert long == b"x" * 63 + b"\0\r\n"
    with pytest.raises(AsciiProtocolError):
        ap.decode_reply(long, with_checksum=False)


def test_comment_and_line_ends_as_on_the_board():
    assert fw.split_command(b"u 1 ; feed it") == ("u 1 ", False)
    lines = fw.LineAssembler()
    assert lines.feed(b"r a\rr b!r c\n\nr d") == [b"r a", b"r b", b"r c", b""]
    assert lines.feed(b"\n") == [b"r d"]
    assert lines.feed(b"x" * 300 + b"\nr e\n") == [b"r e"]         # 256 bytes or more: dropped whole
    assert lines.feed(b"y" * 255 + b"\n") == [b"y" * 255]


# --- commands: host formatting -> firmware parsing ----------------------------------------------------------
@FUZZ
@given(axis=st.integers(0, 1), pos=float32s, vel=float32s | st.none(), torque=float32s | st.none())
def test_position_command_round_trip(axis, pos, vel, torque):
    board = RecordingBoard()
    assert run(board, ap.cmd_position(axis, pos, vel, torque)) == b""
    want_vel = 0.0 if vel is None and torque is not None else vel
    assert board.calls == [("p", axis, pos, want_vel, torque)]


def test_velocity_torque_watchdog_feedback_info():
    board = RecordingBoard()
    run(board, ap.cmd_velocity(1, -2.5, 0.125))
    run(board, ap.cmd_torque(0, 0.05))
    run(board, ap.cmd_watchdog_feed(1))
    assert board.calls == [("v", 1, -2.5, 0.125), ("c", 0, ap.float32(0.05)), ("u", 1)]
    reply = run(board, ap.cmd_feedback(0))
    assert reply == b"-0.308377 1.250000\r\n"
    assert ap.parse_feedback(ap.decode_reply(reply, with_checksum=False)) == (-0.308377, 1.25)
    assert run(board, "i") == b"Firmware version: 0.5.1\r\n"


def test_firmware_argument_quirks():
    board = RecordingBoard()
    assert fw.execute_line(board, b"p 1.5 2") == b""               # %u stops at the dot: axis 1, pos 0.5
    assert board.calls == [("p", 1, 0.5, 2.0, None)]
    assert fw.execute_line(board, b"p -1 1") == b"invalid motor 4294967295\r\n"
    assert fw.execute_line(board, b"p 0") == b"invalid command format\r\n"
    assert fw.execute_line(board, b"f") == b"invalid command format\r\n"
    assert fw.execute_line(board, b"z 0") == b"unknown command\r\n"
    assert fw.execute_line(board, b"r") == b"invalid command format\r\n"
    assert fw.execute_line(board, b"r axis0.watchdog_feed") == b"invalid property\r\n"
    assert fw.execute_line(board, b"w axis0.current_state 1") == b"not implemented\r\n"  # read-only
    assert fw.execute_line(board, b"w axis0.controller.input_pos abc") == b"not implemented\r\n"
    assert fw.execute_line(board, b"w axis1.config.enable_watchdog 2") == b"" and board.calls[-1] is True


def test_write_and_read_values():
    board = RecordingBoard()
    assert run(board, ap.cmd_write("axis0.controller.input_pos", 0.1)) == b""
    assert board.calls == [ap.float32(0.1)]
    assert run(board, ap.cmd_write("axis1.config.enable_watchdog", False)) == b"" and board.calls[-1] is False
    assert ap.decode_reply(run(board, ap.cmd_read("axis0.controller.input_pos")), with_checksum=False) == "1.500000"


def test_host_refuses_what_the_board_would_misread():
    for bad in ("r a\nw b 1", "r a;", "r a*12", "r a!", "r \u00e9", ""):
        with pytest.raises(ValueError):
            ap.encode_line(bad)
    for value in (math.nan, math.inf, "1", None):
        with pytest.raises(ValueError):
            ap.format_value(value)
    for axis in (2, -1, True, 0.0):
        with pytest.raises(ValueError):
            ap.cmd_feedback(axis)
    for path in ("axis0..error", "axis0.error ", "a b", "0axis", ""):
        with pytest.raises(ValueError):
            ap.cmd_read(path)
    with pytest.raises(ValueError):
        ap.encode_line("w " + "a" * 300 + " 1")


# --- replies: the 9 characters of `r` and read-back --------------------------------------------------------------
def test_read_replies_are_cut_to_nine_characters():
    assert fw.format_read(fw.Prop("float", lambda: -12.3456789)) == "-12.34567"
    assert fw.format_read(fw.Prop("float", lambda: math.inf)) == "inf"
    assert fw.format_read(fw.Prop("bool", lambda: True)) == "1"
    serial = fw.format_read(fw.Prop("uint", lambda: 0x2087377E3548))
    assert serial == "357651236"
    with pytest.raises(AsciiProtocolError, match="9-character"):
        ap.parse_int(serial)
    with pytest.raises(AsciiProtocolError, match="9-character"):
        ap.parse_float(fw.format_read(fw.Prop("float", lambda: 1e12)))
    assert ap.parse_float("-12.34567") == -12.34567 and math.isnan(ap.parse_float("nan"))


@FUZZ
@given(value=st.floats(min_value=-9e6, max_value=9e6, allow_nan=False))  # beyond, `r` loses the integer part
def test_readback_matches_the_boards_own_reply(value):
    text = fw.format_read(fw.Prop("float", lambda: ap.float32(value)))
    assert ap.readback_matches(value, text)
    step = 10.0 ** -len(text.partition(".")[2])
    assert not ap.readback_matches(value + 3 * step + 1e-6 * abs(value), text)


def test_readback_of_integers_and_bools():
    assert ap.readback_matches(3, "3") and not ap.readback_matches(3, "1")
    assert ap.readback_matches(20, "20.000000") and not ap.readback_matches(20, "20.100000")
    assert ap.readback_matches(True, "1") and not ap.readback_matches(False, "1")
    with pytest.raises(DeviceReplyError):
        ap.readback_matches(1.0, "not implemented")


def test_error_replies_are_device_errors():
    for text in ("invalid property", "not implemented", "unknown command", "invalid command format", "invalid motor 7"):
        with pytest.raises(DeviceReplyError) as info:
            ap.parse_float(text, "r x")
        assert info.value.reply == text
    with pytest.raises(ChecksumError):
        ap.decode_reply(b"8*57\r\n", with_checksum=True)
    with pytest.raises(ChecksumError):
        ap.decode_reply(b"8\r\n", with_checksum=True)
    with pytest.raises(AsciiProtocolError):
        ap.decode_reply(b"8*56\r\n", with_checksum=False)


# --- hostile input: only the protocol's own error, and the board never crashes -----------------------------------
PARSERS = (ap.parse_float, ap.parse_int, ap.parse_bool, ap.parse_feedback)


@FUZZ
@given(raw=st.binary(max_size=160), with_checksum=st.booleans())
def test_hostile_reply_bytes_raise_only_protocol_errors(raw, with_checksum):
    try:
        text = ap.decode_reply(raw, with_checksum=with_checksum)
    except AsciiProtocolError:
        return
    for parse in PARSERS:
        with contextlib.suppress(AsciiProtocolError):
            parse(text)


hostile_text = st.one_of(
    st.text(alphabet=st.characters(min_codepoint=32, max_codepoint=126), max_size=40),
    st.lists(st.sampled_from(["-", "+", ".", "e", "E", "1", "0", "9", " ", "nan", "inf", "x", "*"]), max_size=14)
    .map("".join),
    st.floats(allow_nan=True, allow_infinity=True).map(lambda x: f"{x:f} {x!r}"),
)


@FUZZ
@given(text=hostile_text)
def test_hostile_reply_text_raises_only_protocol_errors(text):
    for parse in PARSERS:
        try:
            value = parse(text)
        except AsciiProtocolError:
            continue
        assert value is not None


@FUZZ
@given(line=st.binary(max_size=300) | st.lists(st.sampled_from(
    [b"p", b"r", b"w", b"f", b"u", b"v", b"c", b"i", b"s", b"t", b" ", b"0", b"1", b"-", b".", b"*", b";", b"\0",
     b"axis0.controller.input_pos", b"axis1.config.enable_watchdog", b"nan", b"1e99", b"\xff"]), max_size=12)
    .map(b"".join))
def test_hostile_command_lines_never_crash_the_board(line):
    reply = fw.execute_line(_board(), line)
    assert reply == b"" or reply.endswith(b"\r\n")


_BOARD = []


def _board():
    from scooplab.hw.emulated_board import EmulatedBoard

    if not _BOARD:
        _BOARD.append(EmulatedBoard(1, 1e-3))
    return _BOARD[0]
