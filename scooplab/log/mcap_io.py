"""The durable form of a `TrialLog`: one indexed MCAP file per trial, written fast and read defensively.

File content
------------
* Per-tick channel `<name>` -> topic `/<name>`, `cdr` messages with a `ros2msg` schema
  `scooplab/msg/<Name>` (Foxglove plots it with no extension). Payload: CDR little-endian header,
  then float64 `time_s` and one float64 per field. `time_s` is in the payload, not only in the log
  time, because `round(time_s * 1e9) / 1e9` is not bit-exact. Field names like "ball.x" or
  "pad_force[3]" are not ROS identifiers; they become "ball_x", "pad_force_3" in the schema, and the
  exact names and units live in the channel metadata ("scooplab.fields", "scooplab.units").
  log_time = publish_time = round(time_s * 1e9) ns; sequence = tick (so 0 <= tick < 2**32).
* Events -> `/events`, one `json` message each; sequence = index in `TrialLog.events`, so the list
  order survives even though messages are stored in time order.
* `/tf` (foxglove.FrameTransforms) and `/scene` (foxglove.SceneUpdate): 3D views, see
  `scooplab.log.foxglove`; never read back.
* Metadata "scooplab.trial" (each meta key -> json.dumps(value)), "scooplab.geometry"
  ({"bodies": JSON list}); one Attachment per `TrialLog.attachments` entry.

Speed: messages are built in bulk (`scooplab.log.mcap_bulk`). For a 3000-tick trial of 4 channels
x 30 fields (bench/bench_mcap.py, 2-core shared VM where the stock writer costs 7-13 us/message):
the 12000 Message records take ~1.2 ms, the whole file without compression ~8-10 ms (CRCs and the
/tf JSON are most of it), with zstd level 1 ~19-28 ms (compression is most of it), against
~90-165 ms for the stock `mcap.writer.Writer.add_message` loop. Safety: writes are atomic (temp file
+ fsync + os.replace), and every reader entry point turns any malformed input into `LogError`.
"""

from __future__ import annotations

import io
import json
import os
import re
import struct
import threading
import zlib
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    ChunkIndex,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
)
from mcap.summary import Summary

from . import foxglove
from . import mcap_bulk as mb
from .trial_log import Body, Event, TrialLog
from .trial_log import Channel as LogChannel

TRIAL_METADATA = "scooplab.trial"
GEOMETRY_METADATA = "scooplab.geometry"
# MCAP Metadata records carry no CRC, and read_meta reads nothing else that could vouch for them, so
# the trial map carries its own: CRC-32 of its other items, checked by every reader.
META_CRC_KEY = "scooplab.crc32"
EVENTS_TOPIC, TF_TOPIC, SCENE_TOPIC = "/events", "/tf", "/scene"
RESERVED_CHANNELS = frozenset({"events", "tf", "scene"})  # their topics are taken
TIME_FIELD = "time_s"
LIBRARY = "scooplab.log.mcap_io"
MAX_CHUNK_BYTES = 1 << 30  # refuse to inflate a (corrupt) chunk claiming more than this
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


# ----------------------------------------------------------------------------------------- writing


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


def _json_default(value: Any) -> Any:
    # numpy scalars and arrays turn up in meta and event details; store them as plain JSON.
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON-serialisable")


def _dumps(value: Any) -> str:
    return json.dumps(value, default=_json_default, ensure_ascii=False, separators=(",", ":"))


def _log_times(path: Path | str, what: str, time_s: np.ndarray) -> np.ndarray:
    """round(time_s * 1e9) as uint64 ns, after checking times are finite, >= 0 and non-decreasing."""
    if not np.isfinite(time_s).all() or (time_s < 0).any() or (time_s >= 1.8e10).any():
        raise LogError(path, f"{what}: time_s must be finite and in [0, 1.8e10) s")
    if time_s.shape[0] > 1 and (np.diff(time_s) < 0).any():
        raise LogError(path, f"{what}: time_s must be non-decreasing")
    return np.round(time_s * 1e9).astype(np.uint64)


def _channel_stream(path: Path | str, cid: int, name: str, ch: LogChannel) -> tuple[mb.Stream, np.ndarray]:
    """Check one channel and build its Message records in bulk; also returns its log times (ns)."""
    what = f"channel {name!r}"
    tick = np.asarray(ch.tick)
    time_s = np.asarray(ch.time_s, dtype=np.float64)
    values = np.asarray(ch.values, dtype=np.float64)
    n, nf = tick.shape[0], len(ch.fields)
    if tick.ndim != 1 or time_s.shape != (n,) or values.shape != (n, nf):
        raise LogError(
            path,
            f"{what}: tick (n,), time_s (n,), values (n, {nf}) expected, got "
            f"{tick.shape}, {time_s.shape}, {values.shape}",
        )
    if ch.units and len(ch.units) != nf:
        raise LogError(path, f"{what}: {len(ch.units)} units for {nf} fields")
    if n and (not np.issubdtype(tick.dtype, np.integer) or tick.min() < 0 or tick.max() >= 2**32):
        raise LogError(path, f"{what}: ticks must be integers in [0, 2**32)")
    log_time = _log_times(path, what, time_s)
    return mb.cdr_stream(cid, tick, log_time, time_s, values), log_time


def encode_trial(
    log: TrialLog,
    *,
    compression: str = "zstd",
    level: int = 1,
    chunk_bytes: int = 1 << 20,
    path: Path | str = "<memory>",
) -> list[mb.Buffer]:
    """Serialise `log` to the parts of a complete MCAP file (bytes or uint8 arrays, in order).

    `b"".join(parts)` is the file; `write_trial` writes the parts without joining them.

    Args:
        log: the trial.
        compression: "zstd" (default), "lz4" or "" for none.
        level: compressor level. zstd 1 (default) against 3: ~35% less time for 3-4% more bytes,
            measured on real and synthetic trials; -3 is ~35% faster again but +6-14% bytes.
        chunk_bytes: maximum uncompressed chunk size, bytes (a single instant may exceed it).
        path: only used in error messages.

    Raises:
        LogError: if the log cannot be represented (bad shapes, ticks, times, non-JSON meta).
    """
    if compression not in ("zstd", "lz4", ""):
        raise LogError(path, f"unknown compression {compression!r}")
    asm = mb.McapAssembler(library=LIBRARY)
    streams = []
    for name, ch in log.channels.items():
        if not name or name in RESERVED_CHANNELS:
            raise LogError(path, f"channel name {name!r} is empty or reserved")
        sname, text, meta = channel_layout(name, ch)
        cid = asm.add_channel("/" + name, "cdr", asm.add_schema(sname, "ros2msg", text), meta)
        streams.append(_channel_stream(path, cid, name, ch)[0])
    try:
        if log.events:
            cid = asm.add_channel(
                EVENTS_TOPIC,
                "json",
                asm.add_schema("scooplab.Event", "jsonschema", EVENT_SCHEMA),
                {"scooplab.role": "events"},
            )
            # Stored in time order (MCAP readers expect it); sequence keeps the list index.
            order = sorted(range(len(log.events)), key=lambda i: (float(log.events[i].time_s), i))
            evs = [log.events[i] for i in order]
            times = _log_times(path, "events", np.array([float(e.time_s) for e in evs]))
            payloads = [
                _dumps({"tick": int(e.tick), "time_s": float(e.time_s), "kind": str(e.kind), "detail": e.detail})
                for e in evs
            ]
            streams.append(mb.variable_stream(cid, order, times.tolist(), [p.encode() for p in payloads]))
        streams += _view_streams(asm, log)
        asm.add_streams(streams, compression=compression, level=level, chunk_bytes=chunk_bytes)
        for key in log.meta:
            if not isinstance(key, str) or key == META_CRC_KEY:
                raise LogError(path, f"meta key {key!r} is not a string, or is reserved")
        meta = {k: _dumps(v) for k, v in log.meta.items()}
        meta[META_CRC_KEY] = str(_map_crc(meta))
        asm.add_metadata(TRIAL_METADATA, meta)
        bodies = [{"name": b.name, "shape": b.shape, "size": list(b.size), "rgba": list(b.rgba)} for b in log.geometry]
        asm.add_metadata(GEOMETRY_METADATA, {"bodies": _dumps(bodies)})
        for name, data in log.attachments.items():
            media = "application/toml" if name.lower().endswith(".toml") else "application/octet-stream"
            asm.add_attachment(name, media, bytes(data))
    except (TypeError, ValueError) as e:
        raise LogError(path, f"cannot encode trial: {e}") from e
    return asm.finish()


def _view_streams(asm: mb.McapAssembler, log: TrialLog) -> list[mb.Stream]:
    """Register /tf and /scene and build their messages (nothing if no body can be posed)."""
    src = foxglove.pose_source(log)
    if src is None:
        return []
    ch, posed = src
    rows = foxglove.downsample(np.asarray(ch.time_s, dtype=np.float64))
    times = np.round(np.asarray(ch.time_s, dtype=np.float64)[rows] * 1e9).astype(np.uint64)
    view = {"scooplab.role": "view"}
    tf_id = asm.add_channel(
        TF_TOPIC,
        "json",
        asm.add_schema(foxglove.TF_SCHEMA_NAME, "jsonschema", foxglove.FRAME_TRANSFORMS_SCHEMA),
        view,
    )
    tf = foxglove.tf_payloads(ch, posed, rows, times)
    streams = [mb.variable_stream(tf_id, list(range(len(tf))), times.tolist(), tf)]
    scene_times, scene = foxglove.scene_payloads(posed, times)
    if scene:
        sc_id = asm.add_channel(
            SCENE_TOPIC,
            "json",
            asm.add_schema(foxglove.SCENE_SCHEMA_NAME, "jsonschema", foxglove.SCENE_UPDATE_SCHEMA),
            view,
        )
        streams.append(mb.variable_stream(sc_id, list(range(len(scene))), scene_times.tolist(), scene))
    return streams


def write_trial(path: Path | str, log: TrialLog, **options: Any) -> int:
    """Write `log` to `path` atomically: a crash or error never leaves a partial file at `path`.

    The bytes go to `.<name>.tmp-<pid>-<thread>` in the same directory, are flushed and fsynced,
    then `os.replace`d onto `path` (atomic on POSIX and Windows), and the directory is fsynced so
    the rename itself survives a power cut.

    Args:
        path: destination, conventionally `<trial_id>.mcap`.
        log: the trial.
        **options: passed to `encode_trial` (compression, level, chunk_bytes).

    Returns:
        The file size in bytes.

    Raises:
        LogError: if the log cannot be encoded or the file cannot be written.
    """
    path = Path(path)
    parts = encode_trial(log, path=path, **options)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}-{threading.get_ident()}")
    try:
        with open(tmp, "wb") as f:
            f.writelines(parts)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as e:
        with suppress(OSError):
            tmp.unlink(missing_ok=True)
        if isinstance(e, OSError):
            raise LogError(path, f"cannot write: {e.strerror or e}") from e
        raise
    _fsync_dir(path.parent)
    return sum(len(p) for p in parts)


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # e.g. Windows, where directories cannot be opened; the rename is still atomic
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


# ----------------------------------------------------------------------------------------- reading


@contextmanager
def _reading(path: Path | str) -> Iterator[None]:
    """The untrusted-input boundary: anything that goes wrong inside becomes one `LogError`.

    Catching broadly is deliberate here: a corrupt file can make struct, json, zstd, numpy or the
    mcap record classes fail in many ways, and callers (CLI, report, notebooks) want one clean error.
    """
    try:
        yield
    except LogError:
        raise
    except FileNotFoundError as e:
        raise LogError(path, "no such file") from e
    except OSError as e:
        raise LogError(path, f"cannot read: {e.strerror or e}") from e
    except (mb.McapFormatError, _Corrupt) as e:
        raise LogError(path, f"corrupt MCAP: {e}") from e
    except Exception as e:
        detail = f"{type(e).__name__}: {e}" if str(e) else type(e).__name__
        raise LogError(path, f"unreadable MCAP ({detail})") from e


class _Corrupt(Exception):
    """Internal: a structural or integrity problem, phrased for the user."""


def _parse(cls: type, buf: bytes | memoryview, start: int, end: int) -> Any:
    """Read one record body `buf[start:end]` with its mcap.records class."""
    return cls.read(ReadDataStream(io.BytesIO(bytes(buf[start:end]))))


def _footer(buf: bytes, size: int, base: int = 0) -> tuple[int, Footer]:
    """Check both magics and parse the footer; `buf` holds the file from byte `base` to `size`."""
    if size < 2 * len(mb.MAGIC) + mb.FOOTER_RECORD:
        raise _Corrupt(f"too short to be an MCAP file ({size} bytes)")
    if buf[size - base - 8 : size - base] != mb.MAGIC:
        raise _Corrupt("no MCAP magic at the end (truncated, or not an MCAP file)")
    pos = size - 8 - mb.FOOTER_RECORD
    op, length = struct.unpack_from("<BQ", buf, pos - base)
    if op != mb.OP_FOOTER or length != 20:
        raise _Corrupt("no footer record before the end magic")
    footer = _parse(Footer, buf, pos - base + 9, pos - base + 29)
    if footer.summary_start and not 8 <= footer.summary_start <= pos:
        raise _Corrupt(f"footer points to summary at byte {footer.summary_start}, outside the file")
    if footer.summary_offset_start and not footer.summary_start <= footer.summary_offset_start <= pos:
        raise _Corrupt("footer summary offset outside the summary")
    return pos, footer


def _summary(buf: bytes, footer_pos: int, footer: Footer, base: int = 0) -> Summary | None:
    """Parse and CRC-check the summary section; `buf` holds the file from byte `base`."""
    if footer.summary_start == 0:
        return None
    lo, hi = footer.summary_start - base, footer_pos - base
    if footer.summary_crc and zlib.crc32(buf[lo : hi + 25]) != footer.summary_crc:
        raise _Corrupt("summary CRC mismatch")
    summary = Summary()
    for op, a, b in mb.iter_records(buf, lo, hi):
        if op == mb.OP_SCHEMA:
            s = _parse(Schema, buf, a, b)
            summary.schemas[s.id] = s
        elif op == mb.OP_CHANNEL:
            c = _parse(Channel, buf, a, b)
            summary.channels[c.id] = c
        elif op == mb.OP_STATISTICS:
            summary.statistics = _parse(Statistics, buf, a, b)
        elif op == mb.OP_CHUNK_INDEX:
            summary.chunk_indexes.append(_parse(ChunkIndex, buf, a, b))
        elif op == mb.OP_METADATA_INDEX:
            summary.metadata_indexes.append(_parse(MetadataIndex, buf, a, b))
    return summary


@dataclass
class _ChannelInfo:
    role: str  # "channel" | "events" | "view" | "" (foreign: counted, not decoded)
    name: str = ""
    fields: tuple[str, ...] = ()
    units: tuple[str, ...] = ()
    seq: list[np.ndarray] = field(default_factory=list)
    floats: list[np.ndarray] = field(default_factory=list)
    events: list[tuple[int, bytes]] = field(default_factory=list)

    @classmethod
    def of(cls, channel: Channel) -> _ChannelInfo:
        meta = channel.metadata
        role = meta.get("scooplab.role", "")
        if role != "channel":
            return cls(role if role in ("events", "view") else "")
        if channel.message_encoding != "cdr":
            raise _Corrupt(f"channel {channel.topic} is not cdr-encoded")
        fields = tuple(str(f) for f in json.loads(meta["scooplab.fields"]))
        units = tuple(str(u) for u in json.loads(meta.get("scooplab.units", "[]")))
        return cls("channel", meta.get("scooplab.channel", channel.topic.lstrip("/")), fields, units)


@dataclass
class _Scan:
    """What a linear pass over the data section found."""

    channels: dict[int, Channel] = field(default_factory=dict)
    infos: dict[int, _ChannelInfo] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    chunks: dict[int, int] = field(default_factory=dict)  # offset -> record length
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    metadata_at: dict[int, str] = field(default_factory=dict)  # offset -> name
    attachments: dict[str, bytes] = field(default_factory=dict)

    def add_channel(self, channel: Channel) -> None:
        if channel.id not in self.channels:
            self.channels[channel.id] = channel
            self.infos[channel.id] = _ChannelInfo.of(channel)
            self.counts.setdefault(channel.id, 0)

    def add_run(self, run: mb.MessageRun, decode: bool) -> None:
        ids = run.channel_ids()
        groups = [(int(ids[0]), slice(None))] if (ids == ids[0]).all() else [(int(c), ids == c) for c in np.unique(ids)]
        for cid, sel in groups:
            info = self.infos.get(cid)
            if info is None:
                raise _Corrupt(f"message on unknown channel id {cid}")
            n = run.count if isinstance(sel, slice) else int(sel.sum())
            self.counts[cid] += n
            if not decode or info.role not in ("channel", "events"):
                continue
            if info.role == "channel":
                nf = 1 + len(info.fields)
                if run.record_size != mb.MESSAGE_HEADER + 4 + 8 * nf:
                    raise _Corrupt(f"message size does not match the schema of {self.channels[cid].topic}")
                rows = run.view(mb.run_dtype(run.record_size, nf))[sel]
                if not mb.is_cdr_le(rows["encap"]):
                    raise _Corrupt(f"message on {self.channels[cid].topic} is not little-endian CDR")
                info.seq.append(rows["sequence"].astype(np.int64))
                info.floats.append(rows["floats"].reshape(n, nf).copy())
            else:
                rows = run.view(mb.run_dtype(run.record_size, None))[sel]
                payloads = rows["payload"] if "payload" in rows.dtype.names else [b""] * n
                info.events += [(int(s), bytes(p)) for s, p in zip(rows["sequence"], payloads, strict=True)]


def _inflate(chunk: Chunk) -> bytes:
    """Decompress a chunk, bounded by its declared size, and check its CRC."""
    size = chunk.uncompressed_size
    if size > MAX_CHUNK_BYTES:
        raise _Corrupt(f"chunk claims {size} uncompressed bytes")
    if chunk.compression == "zstd":
        declared = zstandard.frame_content_size(chunk.data)
        if declared not in (-1, size):  # -1: size not in the frame header
            raise _Corrupt("zstd frame size does not match the chunk record")
        data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=size)
    elif chunk.compression == "lz4":
        import lz4.frame  # optional dependency: only files written with lz4 need it

        data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=size)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise _Corrupt(f"unsupported chunk compression {chunk.compression!r}")
    if len(data) != size:
        raise _Corrupt("chunk decompressed to the wrong size")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise _Corrupt("chunk CRC mismatch")
    return data


def _scan(buf: bytes, end: int, summary: Summary | None, decode: bool, crc_checked_at: int = -1) -> _Scan:
    """Walk the data section `buf[8:end]` to its DataEnd, checking every CRC on the way.

    Args:
        buf: the whole file.
        end: where the data section must end at the latest (summary start, or footer).
        summary: if given, its channels are known up front (files whose channel records are
            only in the summary stay readable).
        decode: decompress chunks and decode messages (False: only metadata and attachments).
        crc_checked_at: offset of a DataEnd record whose CRC `_check_data_crc` already verified.
    """
    scan = _Scan()
    for ch in summary.channels.values() if summary else ():
        scan.add_channel(ch)
    records = mb.iter_records(buf, 8, end)
    first = next(records, None)
    if first is None or first[0] != mb.OP_HEADER:
        raise _Corrupt("no header record after the magic")
    _parse(Header, buf, first[1], first[2])
    for op, a, b in records:
        if op == mb.OP_DATA_END:
            (crc,) = struct.unpack_from("<I", buf, a) if b - a >= 4 else (None,)
            if crc is None:
                raise _Corrupt("short DataEnd record")
            if crc and a - 9 != crc_checked_at and zlib.crc32(memoryview(buf)[: a - 9]) != crc:
                raise _Corrupt("data section CRC mismatch")
            return scan
        if op == mb.OP_CHANNEL:
            scan.add_channel(_parse(Channel, buf, a, b))
        elif op == mb.OP_MESSAGE:
            if b - a < mb.MESSAGE_HEADER - 9:
                raise _Corrupt(f"message record at byte {a - 9} too short")
            scan.add_run(mb.MessageRun(buf, a - 9, 1, b - a + 9), decode)
        elif op == mb.OP_CHUNK:
            scan.chunks[a - 9] = b - a + 9
            if decode:
                data = _inflate(_parse(Chunk, buf, a, b))
                for item in mb.split_chunk(data):
                    if isinstance(item, mb.MessageRun):
                        scan.add_run(item, decode)
                    elif item[0] == mb.OP_CHANNEL:
                        scan.add_channel(_parse(Channel, data, item[1], item[2]))
        elif op == mb.OP_METADATA:
            md = _parse(Metadata, buf, a, b)
            scan.metadata[md.name] = md.metadata
            scan.metadata_at[a - 9] = md.name
        elif op == mb.OP_ATTACHMENT:
            (crc,) = struct.unpack_from("<I", buf, b - 4)
            if crc and zlib.crc32(memoryview(buf)[a : b - 4]) != crc:
                raise _Corrupt("attachment CRC mismatch")
            att = _parse(Attachment, buf, a, b)
            scan.attachments[att.name] = att.data
    raise _Corrupt("no DataEnd record: the data section is incomplete")


def _map_crc(items: dict[str, str]) -> int:
    return zlib.crc32("\0".join(f"{k}\0{v}" for k, v in items.items()).encode())


def _decode_meta(path: Path | str, metadata: dict[str, dict[str, str]]) -> dict[str, Any]:
    if TRIAL_METADATA not in metadata:
        raise LogError(path, f"not a scooplab trial log (no {TRIAL_METADATA!r} metadata)")
    items = dict(metadata[TRIAL_METADATA])
    crc = items.pop(META_CRC_KEY, None)
    if crc is not None and crc != str(_map_crc(items)):
        raise _Corrupt("trial metadata CRC mismatch")
    return {k: json.loads(v) for k, v in items.items()}


def _check_data_crc(buf: bytes, end: int) -> None:
    """Verify the data section CRC up front, if the DataEnd record is where it should be.

    Done before parsing anything in the data section, so that corruption is reported as such
    rather than as whatever the damaged bytes happen to break first. (`_scan` checks it again if
    the DataEnd record is elsewhere.)
    """
    at = end - mb.RECORD_PREFIX - 4
    if at >= 8 and struct.unpack_from("<BQ", buf, at) == (mb.OP_DATA_END, 4):
        (crc,) = struct.unpack_from("<I", buf, at + mb.RECORD_PREFIX)
        if crc and zlib.crc32(memoryview(buf)[:at]) != crc:
            raise _Corrupt("data section CRC mismatch")


def _load(path: Path | str) -> tuple[bytes, _Scan, Summary | None]:
    buf = Path(path).read_bytes()
    if buf[:8] != mb.MAGIC:
        raise _Corrupt("no MCAP magic at the start (not an MCAP file)")
    footer_pos, footer = _footer(buf, len(buf))
    summary = _summary(buf, footer_pos, footer)
    end = footer.summary_start or footer_pos
    _check_data_crc(buf, end)
    return buf, _scan(buf, end, summary, decode=True, crc_checked_at=end - mb.RECORD_PREFIX - 4), summary


def _build(path: Path | str, scan: _Scan) -> TrialLog:
    meta = _decode_meta(path, scan.metadata)
    geometry = []
    if GEOMETRY_METADATA in scan.metadata:
        for b in json.loads(scan.metadata[GEOMETRY_METADATA].get("bodies", "[]")):
            geometry.append(Body(str(b["name"]), str(b["shape"]), tuple(b["size"]), tuple(b["rgba"])))
    channels: dict[str, LogChannel] = {}
    events: list[tuple[int, bytes]] = []
    for cid in sorted(scan.infos):
        info = scan.infos[cid]
        if info.role == "events":
            events += info.events
        if info.role != "channel":
            continue
        nf = 1 + len(info.fields)
        seq = np.concatenate(info.seq) if info.seq else np.zeros(0, dtype=np.int64)
        floats = np.concatenate(info.floats) if info.floats else np.zeros((0, nf))
        if seq.shape[0] > 1 and (np.diff(seq) <= 0).any():
            order = np.argsort(seq, kind="stable")
            seq, floats = seq[order], floats[order]
        channels[info.name] = LogChannel(
            fields=info.fields,
            tick=seq,
            time_s=np.ascontiguousarray(floats[:, 0]),
            values=np.ascontiguousarray(floats[:, 1:]),
            units=info.units,
        )
    evs = []
    for _, payload in sorted(events, key=lambda e: e[0]):
        d = json.loads(payload)
        evs.append(Event(tick=int(d["tick"]), time_s=float(d["time_s"]), kind=str(d["kind"]), detail=d["detail"]))
    return TrialLog(meta=meta, channels=channels, events=evs, geometry=geometry, attachments=scan.attachments)


def read_trial(path: Path | str) -> TrialLog:
    """Read a whole trial back, bit-exact for every float; all CRCs are checked.

    Raises:
        LogError: the file is missing, truncated, corrupt, or not a scooplab trial log.
    """
    with _reading(path):
        _, scan, _ = _load(path)
        return _build(path, scan)


def read_meta(path: Path | str) -> dict[str, Any]:
    """Only the trial metadata, from the footer, summary and metadata index (~3 reads, no chunks).

    Raises:
        LogError: as `read_trial`.
    """
    with _reading(path), open(path, "rb") as f:
        size = f.seek(0, os.SEEK_END)
        f.seek(0)
        if f.read(8) != mb.MAGIC:
            raise _Corrupt("no MCAP magic at the start (not an MCAP file)")
        tail_at = max(0, size - 8 - mb.FOOTER_RECORD)
        f.seek(tail_at)
        footer_pos, footer = _footer(f.read(), size, base=tail_at)
        if footer.summary_start == 0:  # unindexed file: fall back to a scan that skips chunks
            f.seek(0)
            buf = f.read()
            return _decode_meta(path, _scan(buf, footer_pos, None, decode=False).metadata)
        f.seek(footer.summary_start)
        summary = _summary(f.read(), footer_pos, footer, base=footer.summary_start)
        index = next((m for m in summary.metadata_indexes if m.name == TRIAL_METADATA), None)
        if index is None:
            raise LogError(path, f"not a scooplab trial log (no {TRIAL_METADATA!r} metadata)")
        if not (index.offset >= 8 and 9 <= index.length <= footer.summary_start - index.offset):
            raise _Corrupt("metadata index points outside the data section")
        f.seek(index.offset)
        rec = f.read(index.length)
        op, length = struct.unpack_from("<BQ", rec, 0)
        if op != mb.OP_METADATA or length != index.length - 9:
            raise _Corrupt("metadata index does not point to a metadata record")
        md = _parse(Metadata, rec, 9, len(rec))
        return _decode_meta(path, {md.name: md.metadata})


def check_trial(path: Path | str) -> tuple[bool, str]:
    """Integrity check: (True, "") or (False, one-line reason). Never raises for a bad file.

    Checks magics, footer, summary and its CRC, every chunk and the data section CRC, that each
    message decodes, that the statistics and chunk/metadata indexes agree with the data, and that
    the trial metadata has an "outcome".
    """
    try:
        with _reading(path):
            _, scan, summary = _load(path)
            if summary is None:
                return False, f"{path}: no summary section (file not finished by its writer)"
            problem = _summary_problem(summary, scan)
            if problem:
                return False, f"{path}: {problem}"
            meta = _build(path, scan).meta
            if "outcome" not in meta:
                return False, f"{path}: trial metadata has no 'outcome'"
    except LogError as e:
        return False, str(e)
    return True, ""


def _summary_problem(summary: Summary, scan: _Scan) -> str:
    """Disagreements between the summary section and what the data section holds ("" if none)."""
    st = summary.statistics
    if st is None:
        return "summary has no statistics"
    if set(summary.channels) != set(scan.channels):
        return "summary channels differ from the data section's"
    for cid, n in scan.counts.items():
        if st.channel_message_counts.get(cid, 0) != n:
            counted = st.channel_message_counts.get(cid, 0)
            return f"statistics count {counted} messages on channel {cid}, the file has {n}"
    if st.message_count != sum(scan.counts.values()) or st.chunk_count != len(scan.chunks):
        return "statistics message or chunk count does not match the data"
    if len(summary.chunk_indexes) != len(scan.chunks) or any(
        scan.chunks.get(ci.chunk_start_offset) != ci.chunk_length for ci in summary.chunk_indexes
    ):
        return "chunk index does not match the chunks"
    if any(scan.metadata_at.get(mi.offset) != mi.name for mi in summary.metadata_indexes):
        return "metadata index does not match the metadata records"
    return ""


def channel_frames(path: Path | str) -> dict[str, Any]:
    """The trial as pandas DataFrames, for notebooks.

    Returns:
        {channel name: DataFrame with columns tick, time_s (s), <fields...>} plus "events":
        DataFrame with columns tick, time_s (s), kind, detail (dict).

    Raises:
        LogError: as `read_trial`.
    """
    import pandas as pd  # heavy import, only needed here

    log = read_trial(path)
    with _reading(path):
        frames: dict[str, Any] = {}
        for name, ch in log.channels.items():
            df = pd.DataFrame(ch.values, columns=list(ch.fields))
            # allow_duplicates: a field may itself be called "tick" or "time_s"; keep both.
            df.insert(0, TIME_FIELD, ch.time_s, allow_duplicates=True)
            df.insert(0, "tick", ch.tick, allow_duplicates=True)
            frames[name] = df
        frames["events"] = pd.DataFrame(
            {
                "tick": np.array([e.tick for e in log.events], dtype=np.int64),
                "time_s": np.array([e.time_s for e in log.events], dtype=np.float64),
                "kind": [e.kind for e in log.events],
                "detail": [e.detail for e in log.events],
            }
        )
        return frames
