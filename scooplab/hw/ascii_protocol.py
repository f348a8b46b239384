"""The ODrive ASCII protocol of firmware 0.5.x, host side: command lines out, replies in. Pure: no I/O.

Followed: ``odriverobotics/ODrive`` tags ``fw-v0.5.1`` .. ``fw-v0.5.6``: ``Firmware/communication/ascii_protocol.cpp``
(``process_line``, ``respond``, the ``cmd_*`` handlers), ``docs/ascii-protocol.md`` and fibre's ``to_string`` /
``from_string`` (``Firmware/fibre/cpp/include/fibre/protocol.hpp``). The board's half (line splitting, its scanf,
its reply formats) is :mod:`scooplab.hw.ascii_firmware`, used by the emulator.

Line format, host to board: ``command *N ; comment`` and a ``\\n`` (the firmware also ends a line at ``\\r`` and
``!``, and drops lines longer than 256 bytes). ``N``, optional, is the XOR of every byte before the ``*``, in
decimal. If and only if a line carries a valid checksum, its reply carries one; a line with a wrong checksum
is ignored: no reply, no effect.

Replies, board to host: one line per reply, ``text\\r\\n`` or ``text*N\\r\\n`` (``N`` = XOR of ``text``). fw 0.5.2
alone sends a checksummed reply *without* the ``\\r\\n`` (``respond`` in that tag; fixed in 0.5.3), so a client
cannot find the end of such a reply: :class:`~scooplab.hw.odrive_ascii.OdriveAscii` refuses checksums there.

| command | reply | effect on the board |
|---|---|---|
| ``p axis pos [vel_ff [torque_ff]]`` | none | POSITION mode; input_pos turn, input_vel turn/s, input_torque Nm |
| ``v axis vel [torque_ff]`` | none | VELOCITY mode; input_vel turn/s, input_torque Nm |
| ``c axis torque`` | none | TORQUE mode; input_torque Nm |
| ``f axis`` | ``pos vel`` (printf ``%f %f``: turn, turn/s) | none |
| ``u axis`` | none | feeds the axis watchdog, nothing else (in 0.5 ``u`` is no current command) |
| ``r path`` | the value: ``%f`` floats, decimal integers, ``1``/``0`` bools; **9 characters** at most | none |
| ``w path value`` | none (silent: verify with ``r``) | writes the property |
| ``i`` | three lines: hardware version, firmware version, serial number | none |

``p``, ``v``, ``c`` and ``u`` feed the axis watchdog.

Error replies (exact texts): ``invalid command format``, ``invalid motor N``, ``invalid property`` (no such
path, or not a value: ``axisN.watchdog_feed`` is a *function* in 0.5's object tree, reachable from the native
protocol only; over ASCII the watchdog is fed by ``u``, ``p``, ``v``, ``c``), ``not implemented`` (a write to a
read-only property or an unparsable value), ``unknown command``.

The 9 characters of ``r``: fibre prints into a 10-byte buffer, so ``-12.3456789`` reads back ``-12.34567``
(5 decimals), and an integer of 9 or more digits (a 48-bit serial number, error bits of 2^30) is cut without
notice: :func:`parse_int` refuses such replies. :func:`readback_matches` compares a written float with its
read-back at the precision the reply actually has.

Everything that parses board output raises :class:`AsciiProtocolError` (or a subclass) and nothing else.
"""

from __future__ import annotations

import math
import re
import struct

from scooplab.hw.deadline import HardwareError

AXIS_COUNT = 2            # an ODrive v3 has axis0 and axis1
MAX_LINE_BYTES = 256      # the firmware drops longer command lines (ascii_protocol.hpp MAX_LINE_LENGTH)
MAX_REPLY_BYTES = 128     # a reply line is at most 64 bytes of text + "*255\r\n"; more is not a board talking
READ_REPLY_CHARS = 9      # `r` prints into char[10]: at most 9 characters survive

# The firmware's own error replies (ascii_protocol.cpp), matched exactly.
ERROR_REPLIES = ("invalid command format", "invalid property", "not implemented", "unknown command")
_INVALID_MOTOR = re.compile(r"invalid motor \d+")

_PATH = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")
_INT = re.compile(r"[+-]?\d+")
_FLOAT = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
_NONFINITE = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan, "-nan": math.nan}


class AsciiProtocolError(HardwareError):
    """A board's reply is not what the protocol allows (malformed, wrong checksum, too long, not a number)."""


class ChecksumError(AsciiProtocolError):
    """A reply's ``*N`` checksum is missing or does not match its text."""


class DeviceReplyError(AsciiProtocolError):
    """The board answered with one of its error replies; ``reply`` is the text (e.g. "invalid property")."""

    def __init__(self, message: str, reply: str):
        super().__init__(message)
        self.reply = reply


# --- host -> board -------------------------------------------------------------------------------------------
def checksum(data: bytes | str) -> int:
    """XOR of all bytes (0..255): the GCode-style checksum of a line's text before its ``*``."""
    raw = data.encode("ascii") if isinstance(data, str) else data
    value = 0
    for b in raw:
        value ^= b
    return value


def encode_line(command: str, *, with_checksum: bool = False) -> bytes:
    """The bytes to send for ``command``: ``command\\n`` or ``command *N\\n`` (the space is part of the XOR).

    Raises:
        ValueError: the command has a character that would end, cut or corrupt the line on the board.
    """
    if not command or any(c in command for c in "\r\n!;*") or not command.isascii() or not command.isprintable():
        raise ValueError(f"not a single printable ASCII command line: {command!r}")
    text = f"{command} *{checksum(command + ' ')}" if with_checksum else command
    raw = (text + "\n").encode("ascii")
    if len(raw) > MAX_LINE_BYTES:
        raise ValueError(f"command line of {len(raw)} bytes: the firmware drops lines over {MAX_LINE_BYTES}")
    return raw


def check_axis(axis: int) -> int:
    """``axis`` if it names one of the board's two axes (0 or 1), else ValueError."""
    if isinstance(axis, bool) or not isinstance(axis, int) or not 0 <= axis < AXIS_COUNT:
        raise ValueError(f"axis must be 0 or 1, got {axis!r}")
    return axis


def check_path(path: str) -> str:
    """``path`` if it is a dotted property path as in odrivetool (``axis0.controller.input_pos``), else ValueError."""
    if not isinstance(path, str) or not _PATH.fullmatch(path) or len(path) > 200:
        raise ValueError(f"not a property path: {path!r}")
    return path


def format_value(value: float | int | bool) -> str:
    """A value as the board's scanf reads it: bools ``1``/``0``, integers in decimal, floats with 9 significant
    digits (enough for a float32 to read back exactly).

    Raises:
        ValueError: NaN, infinite or non-numeric values (never sent as a set point or setting).
    """
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float) and math.isfinite(value):
        return format(value, ".9g")
    raise ValueError(f"not a finite number: {value!r}")


def cmd_position(axis: int, pos_turns: float, vel_ff_turns_s: float | None = None,
                 torque_ff_nm: float | None = None) -> str:
    """``p axis pos [vel_ff [torque_ff]]``: a position set point (turns), optional feed-forwards; no reply."""
    parts = ["p", str(check_axis(axis)), format_value(float(pos_turns))]
    if torque_ff_nm is not None and vel_ff_turns_s is None:
        vel_ff_turns_s = 0.0  # positional arguments: a torque feed-forward needs the velocity slot filled
    if vel_ff_turns_s is not None:
        parts.append(format_value(float(vel_ff_turns_s)))
    if torque_ff_nm is not None:
        parts.append(format_value(float(torque_ff_nm)))
    return " ".join(parts)


def cmd_velocity(axis: int, vel_turns_s: float, torque_ff_nm: float | None = None) -> str:
    """``v axis vel [torque_ff]``: a velocity set point (turns/s); no reply."""
    parts = ["v", str(check_axis(axis)), format_value(float(vel_turns_s))]
    if torque_ff_nm is not None:
        parts.append(format_value(float(torque_ff_nm)))
    return " ".join(parts)


def cmd_torque(axis: int, torque_nm: float) -> str:
    """``c axis torque``: a torque set point (Nm); no reply."""
    return f"c {check_axis(axis)} {format_value(float(torque_nm))}"


def cmd_feedback(axis: int) -> str:
    """``f axis``: reply ``pos vel`` (turns, turns/s), see :func:`parse_feedback`."""
    return f"f {check_axis(axis)}"


def cmd_watchdog_feed(axis: int) -> str:
    """``u axis``: feed the axis watchdog; no reply."""
    return f"u {check_axis(axis)}"


def cmd_read(path: str) -> str:
    """``r path``: reply the value (at most 9 characters)."""
    return f"r {check_path(path)}"


def cmd_write(path: str, value: float | int | bool) -> str:
    """``w path value``: silent; a write that failed is answered only by an error reply."""
    return f"w {check_path(path)} {format_value(value)}"


# --- board -> host -------------------------------------------------------------------------------------------
def decode_reply(raw: bytes, *, with_checksum: bool) -> str:
    """The text of one reply line (``raw`` with or without its ``\\r\\n``), its checksum checked and removed.

    Raises:
        AsciiProtocolError: not printable ASCII, too long, or a checksum where none was asked for.
        ChecksumError: ``with_checksum`` and the ``*N`` is missing, malformed or wrong.
    """
    if not isinstance(raw, bytes | bytearray):
        raise AsciiProtocolError(f"reply is not bytes: {type(raw).__name__}")
    if len(raw) > MAX_REPLY_BYTES:
        raise AsciiProtocolError(f"reply of {len(raw)} bytes: longer than any the firmware sends")
    line = bytes(raw)
    if line.endswith(b"\n"):
        line = line[:-1]
    if line.endswith(b"\r"):
        line = line[:-1]
    if not all(32 <= b < 127 for b in line):
        raise AsciiProtocolError(f"reply is not printable ASCII: {bytes(raw)!r}")
    text = line.decode("ascii")
    if not with_checksum:
        if "*" in text:
            raise AsciiProtocolError(f"checksummed reply {text!r} to a command sent without checksum")
        return text
    body, star, digits = text.rpartition("*")
    if not star:
        raise ChecksumError(f"reply {text!r} lacks the checksum its command asked for")
    if not digits.isdigit() or len(digits) > 3 or int(digits) != checksum(body):
        raise ChecksumError(f"reply {text!r}: checksum {digits!r} does not match its text (XOR = {checksum(body)})")
    return body


def is_error_reply(text: str) -> bool:
    """Whether ``text`` is one of the firmware's error replies (``invalid property``, ``invalid motor 3``, ...)."""
    return text in ERROR_REPLIES or _INVALID_MOTOR.fullmatch(text) is not None


def raise_if_error(text: str, command: str = "") -> str:
    """``text`` unless it is one of the firmware's error replies, which raise :class:`DeviceReplyError`."""
    if is_error_reply(text):
        where = f" to {command!r}" if command else ""
        raise DeviceReplyError(f"board answered {text!r}{where}", text)
    return text


def parse_float(text: str, command: str = "") -> float:
    """A float reply (``%f``: ``-0.308377``, ``inf``, ``nan``), as a Python float."""
    raise_if_error(text, command)
    value = _number(text, text, command)
    if "." not in text and text not in _NONFINITE and len(text) >= READ_REPLY_CHARS:
        raise AsciiProtocolError(f"reply {text!r}{_to(command)} may have lost digits to the 9-character limit of r")
    return value


def parse_int(text: str, command: str = "") -> int:
    """An integer reply (enums, error bits, counters)."""
    raise_if_error(text, command)
    if not _INT.fullmatch(text):
        raise AsciiProtocolError(f"reply {text!r}{_to(command)} is not an integer")
    if len(text) >= READ_REPLY_CHARS:
        raise AsciiProtocolError(f"reply {text!r}{_to(command)} may have lost digits to the 9-character limit of r")
    return int(text)


def parse_bool(text: str, command: str = "") -> bool:
    """A bool reply: ``1`` or ``0``."""
    raise_if_error(text, command)
    if text not in ("0", "1"):
        raise AsciiProtocolError(f"reply {text!r}{_to(command)} is not a bool (0 or 1)")
    return text == "1"


def parse_feedback(text: str, command: str = "") -> tuple[float, float]:
    """The reply to ``f``: ``(pos_estimate turns, vel_estimate turns/s)``."""
    raise_if_error(text, command)
    parts = text.split(" ")
    if len(parts) != 2:
        raise AsciiProtocolError(f"feedback reply {text!r}{_to(command)} is not 'pos vel'")
    return _number(parts[0], text, command), _number(parts[1], text, command)


def _number(part: str, text: str, command: str) -> float:
    if part in _NONFINITE:
        return _NONFINITE[part]
    if not _FLOAT.fullmatch(part):
        raise AsciiProtocolError(f"reply {text!r}{_to(command)} is not a number")
    return float(part)


def _to(command: str) -> str:
    return f" to {command!r}" if command else ""


# --- read-back of written values -----------------------------------------------------------------------------
def float32(value: float) -> float:
    """``value`` rounded to the board's float32 (overflow gives +-inf, as strtof does)."""
    try:
        return struct.unpack("<f", struct.pack("<f", value))[0]
    except OverflowError:
        return math.copysign(math.inf, value)


def readback_matches(written: float | int | bool, text: str) -> bool:
    """Whether the reply ``text`` of ``r`` is what the board holds after ``w`` of ``written``.

    Integers and bools compare exactly (an integer written to a float property as a float); floats at the
    reply's own precision: the float32 of ``written`` printed
    with ``%f`` and cut to 9 characters keeps ``d`` decimals, so they match within 10^-d (plus the float32's
    own rounding).

    Raises:
        AsciiProtocolError: the reply is an error or not a value of that kind.
    """
    if isinstance(written, bool):
        return parse_bool(text) == written
    if isinstance(written, int) and _INT.fullmatch(text):
        return parse_int(text) == written
    got = parse_float(text)   # also an integer written to a float property (``pos_gain 20`` reads 20.000000)
    want = float32(float(written))
    if math.isnan(want) or math.isinf(want):
        return got == want or (math.isnan(got) and math.isnan(want))
    if not math.isfinite(got):
        return False
    decimals = len(text.partition(".")[2])
    return abs(got - want) <= 1.01 * 10.0 ** -decimals + 1e-7 * abs(want)
