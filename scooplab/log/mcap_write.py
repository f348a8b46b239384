"""TrialLog -> MCAP file: check the log, turn it into schemas, channels, streams and metadata, write atomically.

The layout of what is written is documented in `scooplab.log.mcap_io`; the MCAP mechanics are in
`scooplab.log.mcap_assembler` (file layout) and `scooplab.log.mcap_messages` (bulk Message records).
"""

from __future__ import annotations

import json
import os
import threading
from contextlib import suppress
from pathlib import Path
from typing import Any

import numpy as np

from . import foxglove
from .mcap_assembler import Buffer, McapAssembler
from .mcap_format import (
    EVENT_SCHEMA,
    EVENTS_TOPIC,
    GEOMETRY_METADATA,
    LIBRARY,
    LOG_TIME_ORIGIN_KEY,
    META_CRC_KEY,
    PROFILE,
    RESERVED_CHANNELS,
    SCENE_TOPIC,
    TF_TOPIC,
    TRIAL_METADATA,
    LogError,
    channel_layout,
    map_crc,
)
from .mcap_messages import Stream, cdr_stream, variable_stream
from .trial_log import Channel as LogChannel
from .trial_log import TrialLog


def _json_default(value: Any) -> Any:
    # numpy scalars and arrays turn up in meta and event details; store them as plain JSON.
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON-serialisable")


def dumps(value: Any) -> str:
    """Compact JSON as stored in the file (metadata values, event payloads); numpy values allowed."""
    return json.dumps(value, default=_json_default, ensure_ascii=False, separators=(",", ":"))


def _log_times(path: Path | str, what: str, time_s: np.ndarray, origin_ns: int = 0) -> np.ndarray:
    """origin_ns + round(time_s * 1e9) as uint64 ns, after checking times are finite, >= 0, non-decreasing and
    that the sum fits."""
    if not np.isfinite(time_s).all() or (time_s < 0).any() or (time_s >= 1.8e10).any():
        raise LogError(path, f"{what}: time_s must be finite and in [0, 1.8e10) s")
    if time_s.shape[0] > 1 and (np.diff(time_s) < 0).any():
        raise LogError(path, f"{what}: time_s must be non-decreasing")
    ns = np.round(time_s * 1e9).astype(np.uint64)
    if origin_ns and ns.shape[0]:
        if int(ns.max()) > 2**64 - 1 - origin_ns:
            raise LogError(path, f"{what}: {LOG_TIME_ORIGIN_KEY} + time_s overflows the 64-bit log time")
        ns += np.uint64(origin_ns)
    return ns


def log_time_origin(path: Path | str, meta: dict[str, Any]) -> int:
    """The ns every MCAP log time of the trial is offset by: `meta[LOG_TIME_ORIGIN_KEY]`, 0 if absent."""
    origin = meta.get(LOG_TIME_ORIGIN_KEY, 0)
    if isinstance(origin, bool) or not isinstance(origin, (int, np.integer)) or not 0 <= int(origin) < 2**63:
        raise LogError(path, f"meta {LOG_TIME_ORIGIN_KEY!r} must be an integer in [0, 2**63) ns, got {origin!r}")
    return int(origin)


def _channel_stream(path: Path | str, cid: int, name: str, ch: LogChannel, origin_ns: int) -> Stream:
    """Check one channel and build its Message records in bulk."""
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
    for kind, seq in (("units", ch.units), ("labels", ch.labels)):
        if seq and (len(seq) != nf or not all(isinstance(u, str) for u in seq)):
            raise LogError(path, f"{what}: {len(seq)} {kind} for {nf} fields (one string each expected)")
    if set(ch.states) - set(ch.fields):
        raise LogError(path, f"{what}: states for fields it does not have: {sorted(set(ch.states) - set(ch.fields))}")
    if n and (not np.issubdtype(tick.dtype, np.integer) or tick.min() < 0 or tick.max() >= 2**32):
        raise LogError(path, f"{what}: ticks must be integers in [0, 2**32)")
    return cdr_stream(cid, tick, _log_times(path, what, time_s, origin_ns), time_s, values)


def _event_stream(asm: McapAssembler, path: Path | str, log: TrialLog, origin_ns: int) -> Stream:
    """Register /events and build its messages: stored in time order (MCAP readers expect it),
    sequence = index in `log.events` so that the list order survives."""
    cid = asm.add_channel(
        EVENTS_TOPIC,
        "json",
        asm.add_schema("scooplab.Event", "jsonschema", EVENT_SCHEMA),
        {"scooplab.role": "events"},
    )
    order = sorted(range(len(log.events)), key=lambda i: (float(log.events[i].time_s), i))
    evs = [log.events[i] for i in order]
    times = _log_times(path, "events", np.array([float(e.time_s) for e in evs]), origin_ns)
    payloads = [
        dumps({"tick": int(e.tick), "time_s": float(e.time_s), "kind": str(e.kind), "detail": e.detail}) for e in evs
    ]
    return variable_stream(cid, order, times.tolist(), [p.encode() for p in payloads])


def _view_streams(asm: McapAssembler, log: TrialLog, origin_ns: int) -> list[Stream]:
    """Register /tf and /scene and build their messages (nothing if no body can be posed)."""
    src = foxglove.pose_source(log)
    if src is None:
        return []
    ch, posed = src
    rows = foxglove.downsample(np.asarray(ch.time_s, dtype=np.float64))
    times = np.round(np.asarray(ch.time_s, dtype=np.float64)[rows] * 1e9).astype(np.uint64) + np.uint64(origin_ns)
    view = {"scooplab.role": "view"}
    tf_id = asm.add_channel(
        TF_TOPIC,
        "json",
        asm.add_schema(foxglove.TF_SCHEMA_NAME, "jsonschema", foxglove.FRAME_TRANSFORMS_SCHEMA),
        view,
    )
    tf = foxglove.tf_payloads(ch, posed, rows, times)
    streams = [variable_stream(tf_id, list(range(len(tf))), times.tolist(), tf)]
    scene_times, scene = foxglove.scene_payloads(posed, times, log.scenery)
    if scene:
        sc_id = asm.add_channel(
            SCENE_TOPIC,
            "json",
            asm.add_schema(foxglove.SCENE_SCHEMA_NAME, "jsonschema", foxglove.SCENE_UPDATE_SCHEMA),
            view,
        )
        streams.append(variable_stream(sc_id, list(range(len(scene))), scene_times.tolist(), scene))
    return streams


def encode_trial(
    log: TrialLog,
    *,
    compression: str = "zstd",
    level: int = 1,
    chunk_bytes: int = 1 << 20,
    path: Path | str = "<memory>",
) -> list[Buffer]:
    """Serialise `log` to the parts of a complete MCAP file (bytes or uint8 arrays, in order).

    `b"".join(parts)` is the file; `write_trial` writes the parts without joining them.

    Args:
        log: the trial.
        compression: "zstd" (default), "lz4" or "" for none.
        level: compressor level. zstd 1 (default) against 3: ~35% less time for 3-4% more bytes,
            measured on real and synthetic trials; -3 is ~35% faster again but +6-14% bytes.
        chunk_bytes: maximum uncompressed chunk size, bytes (a single instant may exceed it).
        path: only used in error messages.

    Every MCAP log and publish time is `log.meta[LOG_TIME_ORIGIN_KEY]` (0 if absent) + round(time_s * 1e9) ns;
    the payloads, and so what `read_trial` returns, do not depend on it.

    Raises:
        LogError: if the log cannot be represented (bad shapes, ticks, times, units, non-JSON meta).
    """
    if compression not in ("zstd", "lz4", ""):
        raise LogError(path, f"unknown compression {compression!r}")
    origin = log_time_origin(path, log.meta)
    asm = McapAssembler(library=LIBRARY, profile=PROFILE)
    streams = []
    try:
        for name, ch in log.channels.items():
            if not name or name in RESERVED_CHANNELS:
                raise LogError(path, f"channel name {name!r} is empty or reserved")
            sname, text, meta = channel_layout(name, ch)
            cid = asm.add_channel("/" + name, "cdr", asm.add_schema(sname, "ros2msg", text), meta)
            streams.append(_channel_stream(path, cid, name, ch, origin))
        if log.events:
            streams.append(_event_stream(asm, path, log, origin))
        streams += _view_streams(asm, log, origin)
        asm.add_streams(streams, compression=compression, level=level, chunk_bytes=chunk_bytes)
        for key in log.meta:
            if not isinstance(key, str) or key == META_CRC_KEY:
                raise LogError(path, f"meta key {key!r} is not a string, or is reserved")
        meta = {k: dumps(v) for k, v in log.meta.items()}
        meta[META_CRC_KEY] = str(map_crc(meta))
        asm.add_metadata(TRIAL_METADATA, meta)
        asm.add_metadata(GEOMETRY_METADATA, _geometry_metadata(log))
        for name, data in log.attachments.items():
            media = "application/toml" if name.lower().endswith(".toml") else "application/octet-stream"
            asm.add_attachment(name, media, bytes(data), log_time=origin)
    except (TypeError, ValueError) as e:
        raise LogError(path, f"cannot encode trial: {e}") from e
    return asm.finish()


def _geometry_metadata(log: TrialLog) -> dict[str, str]:
    """{"bodies": [...]} and, if any, {"scenery": [...]} (each body with its fixed "pose")."""
    def body(b) -> dict[str, Any]:
        return {"name": b.name, "shape": b.shape, "size": list(b.size), "rgba": list(b.rgba)}

    out = {"bodies": dumps([body(b) for b in log.geometry])}
    if log.scenery:
        for b in log.scenery:
            if b.pose is None or len(b.pose) != 7:
                raise ValueError(f"scenery body {b.name!r} needs its pose (px, py, pz, qx, qy, qz, qw)")
        out["scenery"] = dumps([{**body(b), "pose": [float(v) for v in b.pose]} for b in log.scenery])
    return out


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
    try:
        write_atomic(path, parts)
    except OSError as e:
        raise LogError(path, f"cannot write: {e.strerror or e}") from e
    return sum(len(p) for p in parts)


def write_atomic(path: Path, parts) -> None:
    """Write the byte strings `parts` to `path` as one file, atomically: to `.<name>.tmp-<pid>-<thread>` beside
    it (the name a run directory's `pending` clears), flushed and fsynced, `os.replace`d onto `path`, the
    directory fsynced. A failure never leaves a partial file at `path`; it raises OSError."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}-{threading.get_ident()}")
    try:
        with open(tmp, "wb") as f:
            f.writelines(parts)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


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
