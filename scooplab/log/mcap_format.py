"""What writer and reader must agree on: MCAP wire constants, record layouts, scooplab's naming conventions.

The file content itself is described in `scooplab.log.mcap_io`. This module holds the pieces both sides
use: opcodes and record sizes (https://mcap.dev/spec, all integers little-endian), the numpy layouts of
Message records, the metadata names and topics scooplab puts in a file, the schema naming of per-tick
channels, the CRC that protects the trial metadata map, and the exceptions.
"""

from __future__ import annotations

import json
import re
import struct
import zlib
from pathlib import Path

import numpy as np
from mcap.opcode import Opcode

from .trial_log import Channel as LogChannel

MAGIC = b"\x89MCAP0\r\n"
# Plain ints (not the IntEnum) for cheap comparisons in the parsing loops.
OP_HEADER = int(Opcode.HEADER)
OP_FOOTER = int(Opcode.FOOTER)
OP_SCHEMA = int(Opcode.SCHEMA)
OP_CHANNEL = int(Opcode.CHANNEL)
OP_MESSAGE = int(Opcode.MESSAGE)
OP_CHUNK = int(Opcode.CHUNK)
OP_MESSAGE_INDEX = int(Opcode.MESSAGE_INDEX)
OP_CHUNK_INDEX = int(Opcode.CHUNK_INDEX)
OP_ATTACHMENT = int(Opcode.ATTACHMENT)
OP_ATTACHMENT_INDEX = int(Opcode.ATTACHMENT_INDEX)
OP_STATISTICS = int(Opcode.STATISTICS)
OP_METADATA = int(Opcode.METADATA)
OP_METADATA_INDEX = int(Opcode.METADATA_INDEX)
OP_DATA_END = int(Opcode.DATA_END)
OP_SUMMARY_OFFSET = int(Opcode.SUMMARY_OFFSET)

RECORD_PREFIX = 9  # opcode u1 + record length u8
PREFIX = struct.Struct("<BQ")
MESSAGE_HEADER = RECORD_PREFIX + 2 + 4 + 8 + 8  # + channel_id, sequence, log_time, publish_time
FOOTER_RECORD = RECORD_PREFIX + 8 + 8 + 4  # + summary_start, summary_offset_start, summary_crc
DATA_END_RECORD = RECORD_PREFIX + 4  # + data section CRC
CDR_LE_HEADER = b"\x00\x01\x00\x00"  # CDR encapsulation: plain CDR, little-endian, options 0
CDR_LE_U4 = int.from_bytes(CDR_LE_HEADER, "little")

TRIAL_METADATA = "scooplab.trial"
GEOMETRY_METADATA = "scooplab.geometry"
# MCAP Metadata records carry no CRC, and read_meta reads nothing else that could vouch for them, so
# the trial map carries its own: CRC-32 of its other items, checked by every reader.
META_CRC_KEY = "scooplab.crc32"
EVENTS_TOPIC, TF_TOPIC, SCENE_TOPIC = "/events", "/tf", "/scene"
RESERVED_CHANNELS = frozenset({"events", "tf", "scene"})  # their topics are taken
TIME_FIELD = "time_s"
LIBRARY = "scooplab.log.mcap_io"  # the Header record's library field
EVENT_SCHEMA = json.dumps(
    {
        "title": "scooplab.Event",
        "type": "object",
        "properties": {
            "tick": {"type": "integer"},
            "time_s": {"type": "number"},
            "kind": {"type": "string"},
            "detail": {"type": "object"},
        },
    }
).encode()


class LogError(Exception):
    """A trial log file cannot be written or read; `str(e)` is one line: "<path>: <what is wrong>"."""

    def __init__(self, path: Path | str, message: str) -> None:
        self.path = str(path)
        self.message = " ".join(str(message).split())
        super().__init__(f"{self.path}: {self.message}")

    def __reduce__(self):  # unpickled from its two parts (the default passes args, one string, to __init__)
        return type(self), (self.path, self.message)


LogError.__module__ = "scooplab.log.mcap_io"  # its public home (tracebacks, pickling)


class CorruptMcap(ValueError):
    """Internal: the bytes are not well-formed MCAP or fail an integrity check; the message says where."""


class NotATrial(Exception):
    """Internal: a well-formed MCAP file that is not a scooplab trial log; the message says why."""


# ------------------------------------------------------------------------------------------ naming


def ros_field_names(fields: tuple[str, ...] | list[str]) -> list[str]:
    """Valid, unique ROS 2 field names for `fields` ("ball.x" -> "ball_x"); `time_s` is reserved."""
    used = {TIME_FIELD}
    out = []
    for name in fields:
        s = re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")
        if not s or not s[0].isalpha():
            s = "f_" + s if s else "f"
        base, k = s, 2
        while s in used:
            s, k = f"{base}_{k}", k + 1
        used.add(s)
        out.append(s)
    return out


def schema_name(channel_name: str) -> str:
    """ROS-style message type name for a channel: "truth_poses" -> "scooplab/msg/TruthPoses"."""
    camel = "".join(p[:1].upper() + p[1:] for p in re.split(r"[^A-Za-z0-9]+", channel_name) if p)
    if not camel or not camel[0].isalpha():
        camel = "C" + camel
    return f"scooplab/msg/{camel}"


def channel_layout(name: str, ch: LogChannel) -> tuple[str, bytes, dict[str, str]]:
    """(schema name, ros2msg schema text, channel metadata) of one per-tick channel."""
    text = "".join(f"float64 {f}\n" for f in [TIME_FIELD, *ros_field_names(ch.fields)])
    meta = {
        "scooplab.role": "channel",
        "scooplab.channel": name,
        "scooplab.fields": json.dumps(list(ch.fields), ensure_ascii=False),
        "scooplab.units": json.dumps(list(ch.units), ensure_ascii=False),
    }
    return schema_name(name), text.encode(), meta


def map_crc(items: dict[str, str]) -> int:
    """CRC-32 of a metadata map (the trial map without its META_CRC_KEY item), in item order."""
    return zlib.crc32("\0".join(f"{k}\0{v}" for k, v in items.items()).encode())


# --------------------------------------------------------------------------------- message layouts


def cdr_message_dtype(n_floats: int) -> np.dtype:
    """Packed dtype of one whole Message record whose payload is CDR header + `n_floats` float64.

    With the 4-byte encapsulation header the float64s start at payload offset 4, i.e. offset 0 of
    the CDR body, so they are 8-byte aligned for CDR and no padding is needed.
    """
    names = ["op", "length", "channel_id", "sequence", "log_time", "publish_time", "encap"]
    formats: list[object] = ["u1", "<u8", "<u2", "<u4", "<u8", "<u8", "<u4"]
    if n_floats:
        names.append("floats")
        formats.append(("<f8", (n_floats,)))
    return np.dtype({"names": names, "formats": formats})


def run_dtype(record_size: int, n_floats: int | None) -> np.dtype:
    """Dtype to view Message records of `record_size` bytes: header fields, then the CDR float64s
    (`n_floats` of them, after the encapsulation header) or, for `n_floats=None`, the raw payload."""
    names = ["channel_id", "sequence", "log_time", "publish_time"]
    formats: list[object] = ["<u2", "<u4", "<u8", "<u8"]
    offsets = [9, 11, 15, 23]
    if n_floats is None:
        if record_size > MESSAGE_HEADER:
            names.append("payload")
            formats.append(f"V{record_size - MESSAGE_HEADER}")
            offsets.append(MESSAGE_HEADER)
    else:
        names.append("encap")
        formats.append("<u4")
        offsets.append(MESSAGE_HEADER)
        if n_floats:
            names.append("floats")
            formats.append(("<f8", (n_floats,)))
            offsets.append(MESSAGE_HEADER + 4)
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": record_size})


def is_cdr_le(encap: np.ndarray) -> bool:
    """True if every u4 encapsulation header is plain little-endian CDR with no options."""
    return bool((encap == CDR_LE_U4).all())
