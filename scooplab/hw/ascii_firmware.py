"""The ODrive ASCII protocol of firmware 0.5.x, board side: what the firmware does with a line and how it answers.

Mirrors ``Firmware/communication/ascii_protocol.cpp`` (tags ``fw-v0.5.1`` .. ``fw-v0.5.6``) closely enough that a
client tested against it meets the board's quirks: lines end at ``\\r``, ``\\n`` or ``!``; a line of 256 bytes or
more is dropped; ``;`` starts a comment; the checksum is checked with ``sscanf("%u")``; arguments are read with
C ``sscanf`` (``p 1.5 2`` is axis 1 at 0.5 turns: ``%u`` stops at the dot); ``r`` replies are cut to 9 characters;
a reply longer than 63 characters ends in a NUL byte (``respond``'s 64-byte buffer). Used by
:mod:`scooplab.hw.emulator`; the host side is :mod:`scooplab.hw.ascii_protocol`.

Emulator choices where the firmware's behaviour is undefined or not modelled (each answers visibly):

- ``w path`` without a value (the firmware parses an uninitialised buffer): ``not implemented``.
- ``t`` (trapezoidal trajectory) and ``q`` (position with limits): ``not implemented`` (no trajectory planner).
- ``ss`` / ``se`` / ``sr`` (save, erase, reboot) and, from 0.5.2, ``sc``: no reply, as on the board; only
  ``sc`` (clear errors) acts.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from scooplab.hw.ascii_protocol import AXIS_COUNT, MAX_LINE_BYTES, READ_REPLY_CHARS, checksum, float32

RESPOND_BUFFER = 64  # respond()'s char[64]: 63 characters and the NUL survive snprintf

_WS = re.compile(r"[ \t\n\v\f\r]*")
_SCAN = {
    "u": re.compile(r"[+-]?\d+"),
    "d": re.compile(r"[+-]?\d+"),
    "f": re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|[+-]?(inf(inity)?|nan)", re.IGNORECASE),
    "s": re.compile(r"[^ \t\n\v\f\r]{1,255}"),
}


@dataclass
class Prop:
    """One property of the board's object tree as ``r`` / ``w`` see it.

    ``kind``: "float" (float32, printed ``%f``), "int", "uint" (32-bit, a written ``-1`` wraps) or "bool".
    ``get()`` returns the value; ``set(value)`` stores it and returns False to refuse it (the board's
    ``not implemented``); ``set`` None: read-only.
    """

    kind: str
    get: Callable[[], float | int | bool]
    set: Callable[[float | int | bool], bool] | None = None


class Board(Protocol):
    """What :func:`execute_line` needs from an emulated board (axes 0 and 1)."""

    fw_version: tuple[int, int, int]

    def prop(self, path: str) -> Prop | None: ...
    def set_position(self, axis: int, pos: float, vel_ff: float | None, torque_ff: float | None) -> None: ...
    def set_velocity(self, axis: int, vel: float, torque_ff: float | None) -> None: ...
    def set_torque(self, axis: int, torque: float) -> None: ...
    def feedback(self, axis: int) -> tuple[float, float]: ...
    def feed_watchdog(self, axis: int) -> None: ...
    def info_lines(self) -> list[str]: ...
    def clear_errors(self) -> None: ...


class LineAssembler:
    """``ASCII_protocol_parse_stream``: bytes in, complete command lines out (without their terminator).

    A line is dropped whole once it reaches 256 bytes without a terminator, as on the board.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self._active = True

    def feed(self, data: bytes) -> list[bytes]:
        lines = []
        for part, end in _split_keep(data):
            if self._active:
                self._buf += part
                if len(self._buf) >= MAX_LINE_BYTES:
                    self._active, self._buf = False, bytearray()
            if end:
                if self._active:
                    lines.append(bytes(self._buf))
                self._buf, self._active = bytearray(), True
        return lines


def _split_keep(data: bytes):
    """(segment, ended) pairs: each segment and whether a line terminator followed it."""
    start = 0
    for m in re.finditer(rb"[\r\n!]", data):
        yield data[start:m.start()], True
        start = m.end()
    yield data[start:], False


def split_command(line: bytes) -> tuple[str | None, bool]:
    """``(command, use_checksum)`` as ``process_line`` sees ``line``; command None: the line is ignored.

    Comment pruned at the first ``;``; checksum = XOR of the bytes before the first ``*``, compared with
    ``sscanf("%u")`` of what follows; the command is the text before the ``*`` up to any NUL byte.
    """
    line = line.split(b";", 1)[0][:MAX_LINE_BYTES]
    star = line.find(b"*")
    use_checksum = 0 <= star < len(line) - 1
    if use_checksum:
        got = scan(line[star + 1:].decode("latin-1"), "u")
        if not got or got[0] != checksum(line[:star]):
            return None, True
        line = line[:star]
    return line.decode("latin-1").split("\0", 1)[0], use_checksum


def scan(text: str, conversions: str) -> list:
    """C ``sscanf`` of ``text`` with whitespace-separated conversions (``u`` unsigned 32-bit, ``d`` int, ``f``
    float32, ``s`` word of at most 255 characters): the values converted before the first mismatch.
    """
    values: list = []
    pos = 0
    for conv in conversions:
        pos = _WS.match(text, pos).end()
        m = _SCAN[conv].match(text, pos)
        if m is None:
            break
        token, pos = m.group(), m.end()
        if conv == "f":
            values.append(float32(_strtof(token)))
        elif conv == "u":
            values.append(_strtoul(token))
        elif conv == "d":
            values.append(max(-2**31, min(2**31 - 1, int(token))))
        else:
            values.append(token)
    return values


def _strtof(token: str) -> float:
    low = token.lower().lstrip("+")
    if low.lstrip("-") in ("inf", "infinity"):
        return -math.inf if low.startswith("-") else math.inf
    if low.lstrip("-") == "nan":
        return math.nan
    return float(token)


def _strtoul(token: str) -> int:
    value = int(token)
    if abs(value) > 2**32 - 1:
        return 2**32 - 1        # strtoul saturates at ULONG_MAX (32 bits on the STM32)
    return value % 2**32        # "-1" -> 4294967295, as C's unsigned conversion


def format_float(value: float) -> str:
    """printf ``%f`` of a float32 value (``24.000000``, ``inf``, ``nan``)."""
    return format(float32(value), "f")


def format_read(prop: Prop) -> str:
    """The reply text of ``r`` for ``prop``: fibre's ``to_string`` into char[10], so at most 9 characters."""
    value = prop.get()
    if prop.kind == "float":
        text = format_float(float(value))
    elif prop.kind == "bool":
        text = "1" if value else "0"
    else:
        text = str(int(value))
    return text[:READ_REPLY_CHARS]


def parse_write(prop: Prop, token: str) -> float | int | bool | None:
    """fibre's ``from_string`` of ``token`` for ``prop``'s kind; None when sscanf converts nothing."""
    conv = {"float": "f", "uint": "u", "int": "d", "bool": "d"}[prop.kind]
    got = scan(token, conv)
    if not got:
        return None
    if prop.kind == "bool":
        return got[0] != 0
    return got[0]


def encode_reply(text: str, use_checksum: bool, fw_version: tuple[int, int, int]) -> bytes:
    """``respond()`` of the given firmware: ``text`` (cut to the 64-byte buffer), its checksum, the line end.

    0.5.1 and 0.5.3+ end every reply with ``\\r\\n``; 0.5.2 ends a checksummed reply after its ``*N``.
    """
    raw = text.encode("latin-1")
    if len(raw) >= RESPOND_BUFFER:
        raw = raw[:RESPOND_BUFFER - 1] + b"\0"  # snprintf truncated; len = min(len, 64) sends the NUL too
    if not use_checksum:
        return raw + b"\r\n"
    tail = b"*%d" % checksum(raw)
    return raw + tail if fw_version[:3] == (0, 5, 2) else raw + tail + b"\r\n"


def execute_line(board: Board, line: bytes) -> bytes:
    """Run one command line (without its terminator) on ``board``; the reply bytes, b"" for none."""
    cmd, use_checksum = split_command(line)
    if not cmd:
        return b""
    replies = _dispatch(board, cmd)
    return b"".join(encode_reply(r, use_checksum, board.fw_version) for r in replies)


def _dispatch(board: Board, cmd: str) -> list[str]:
    head, rest = cmd[0], cmd[1:]
    if head in "pvcfu":
        return _axis_command(board, head, rest)
    if head == "r":
        return _read(board, rest)
    if head == "w":
        return _write(board, rest)
    if head == "i":
        return board.info_lines()
    if head == "h":
        return ["Please see documentation for more details"]
    if head == "s":
        if rest[:1] == "c" and board.fw_version >= (0, 5, 2):
            board.clear_errors()
        return []
    if head in "tq":
        return ["not implemented"]   # emulator: no trajectory planner / limit command (module docstring)
    if head == "e" and board.fw_version >= (0, 5, 2):
        return ["invalid command format"] if rest[:1] != "s" else ["not implemented"]
    return ["unknown command"]


_AXIS_ARGS = {"p": ("ufff", 2), "v": ("uff", 2), "c": ("uf", 2), "f": ("u", 1), "u": ("u", 1)}


def _axis_command(board: Board, head: str, rest: str) -> list[str]:
    conversions, needed = _AXIS_ARGS[head]
    got = scan(rest, conversions)
    if len(got) < needed:
        return ["invalid command format"]
    axis = got[0]
    if axis >= AXIS_COUNT:
        return [f"invalid motor {axis}"]
    extra = got[1:] + [None] * (len(conversions) - len(got))
    if head == "p":
        board.set_position(axis, extra[0], extra[1], extra[2])
    elif head == "v":
        board.set_velocity(axis, extra[0], extra[1])
    elif head == "c":
        board.set_torque(axis, extra[0])
    elif head == "u":
        board.feed_watchdog(axis)
    else:
        pos, vel = board.feedback(axis)
        return [f"{format_float(pos)} {format_float(vel)}"]
    return []


def _read(board: Board, rest: str) -> list[str]:
    got = scan(rest, "s")
    if not got:
        return ["invalid command format"]
    prop = board.prop(got[0])
    return ["invalid property"] if prop is None else [format_read(prop)]


def _write(board: Board, rest: str) -> list[str]:
    got = scan(rest, "ss")
    if not got:
        return ["invalid command format"]
    prop = board.prop(got[0])
    if prop is None:
        return ["invalid property"]
    value = parse_write(prop, got[1]) if len(got) > 1 else None
    if prop.set is None or value is None or prop.set(value) is False:
        return ["not implemented"]
    return []
