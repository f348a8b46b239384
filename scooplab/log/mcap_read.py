"""MCAP file -> TrialLog: one CRC-checked pass over the data section, decoded in bulk, then the log rebuilt.

Also `read_meta_only`, which reads just the trial metadata through the footer, summary and metadata
index. The record-level parsing is in `scooplab.log.mcap_scan`; these functions raise `CorruptMcap`
or `NotATrial` (and OSError), which `scooplab.log.mcap_io` turns into `LogError`.
"""

from __future__ import annotations

import json
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.records import Attachment, Channel, Chunk, Header, Metadata
from mcap.summary import Summary

from .mcap_format import (
    DATA_END_RECORD,
    GEOMETRY_METADATA,
    MAGIC,
    MESSAGE_HEADER,
    META_CRC_KEY,
    OP_ATTACHMENT,
    OP_CHANNEL,
    OP_CHUNK,
    OP_DATA_END,
    OP_HEADER,
    OP_MESSAGE,
    OP_METADATA,
    TRIAL_METADATA,
    CorruptMcap,
    NotATrial,
    is_cdr_le,
    map_crc,
    run_dtype,
)
from .mcap_scan import (
    MessageRun,
    check_data_crc,
    inflate,
    iter_records,
    parse_footer,
    parse_record,
    parse_summary,
    read_record,
    read_tail,
    split_chunk,
)
from .trial_log import Body, Event, TrialLog
from .trial_log import Channel as LogChannel


@dataclass
class _ChannelInfo:
    role: str  # "channel" | "events" | "view" | "" (foreign: counted, not decoded)
    name: str = ""
    fields: tuple[str, ...] = ()
    units: tuple[str, ...] = ()
    labels: tuple[str, ...] = ()
    states: dict[str, dict[int, str]] = field(default_factory=dict)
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
            raise CorruptMcap(f"channel {channel.topic} is not cdr-encoded")
        fields = tuple(str(f) for f in json.loads(meta["scooplab.fields"]))
        units = _per_field(channel, meta, "scooplab.units", len(fields))
        labels = _per_field(channel, meta, "scooplab.labels", len(fields))
        states = json.loads(meta.get("scooplab.states", "{}"))
        if not isinstance(states, dict) or not set(states) <= set(fields) or not all(
                isinstance(v, dict) for v in states.values()):
            raise CorruptMcap(f"channel {channel.topic}: scooplab.states is not {{field: {{code: name}}}}")
        states = {f: {int(c): str(n) for c, n in codes.items()} for f, codes in states.items()}
        return cls("channel", meta.get("scooplab.channel", channel.topic.lstrip("/")), fields, units, labels, states)


def _per_field(channel: Channel, meta: dict[str, str], key: str, n: int) -> tuple[str, ...]:
    """A JSON list of one string per field in the channel metadata (`[]` or absent: none declared)."""
    values = json.loads(meta.get(key, "[]"))
    if not isinstance(values, list) or (values and len(values) != n):
        raise CorruptMcap(f"channel {channel.topic}: {key} is not a list of one string per field")
    return tuple(str(v) for v in values)


@dataclass
class DataScan:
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

    def add_run(self, run: MessageRun, decode: bool) -> None:
        ids = run.channel_ids()
        groups = [(int(ids[0]), slice(None))] if (ids == ids[0]).all() else [(int(c), ids == c) for c in np.unique(ids)]
        for cid, sel in groups:
            info = self.infos.get(cid)
            if info is None:
                raise CorruptMcap(f"message on unknown channel id {cid}")
            n = run.count if isinstance(sel, slice) else int(sel.sum())
            self.counts[cid] += n
            if not decode or info.role not in ("channel", "events"):
                continue
            if info.role == "channel":
                nf = 1 + len(info.fields)
                if run.record_size != MESSAGE_HEADER + 4 + 8 * nf:
                    raise CorruptMcap(f"message size does not match the schema of {self.channels[cid].topic}")
                rows = run.view(run_dtype(run.record_size, nf))[sel]
                if not is_cdr_le(rows["encap"]):
                    raise CorruptMcap(f"message on {self.channels[cid].topic} is not little-endian CDR")
                info.seq.append(rows["sequence"].astype(np.int64))
                info.floats.append(rows["floats"].reshape(n, nf).copy())
            else:
                rows = run.view(run_dtype(run.record_size, None))[sel]
                payloads = rows["payload"] if "payload" in rows.dtype.names else [b""] * n
                info.events += [(int(s), bytes(p)) for s, p in zip(rows["sequence"], payloads, strict=True)]


def scan_data(buf: bytes, end: int, summary: Summary | None, decode: bool, crc_checked_at: int = -1) -> DataScan:
    """Walk the data section `buf[8:end]` to its DataEnd, checking every CRC on the way.

    Args:
        buf: the whole file.
        end: where the data section must end at the latest (summary start, or footer).
        summary: if given, its channels are known up front (files whose channel records are
            only in the summary stay readable).
        decode: decompress chunks and decode messages (False: only metadata and attachments).
        crc_checked_at: offset of a DataEnd record whose CRC `check_data_crc` already verified.
    """
    scan = DataScan()
    for ch in summary.channels.values() if summary else ():
        scan.add_channel(ch)
    records = iter_records(buf, 8, end)
    first = next(records, None)
    if first is None or first[0] != OP_HEADER:
        raise CorruptMcap("no header record after the magic")
    parse_record(Header, buf, first[1], first[2])
    for op, a, b in records:
        if op == OP_DATA_END:
            (crc,) = struct.unpack_from("<I", buf, a) if b - a >= 4 else (None,)
            if crc is None:
                raise CorruptMcap("short DataEnd record")
            if crc and a - 9 != crc_checked_at and zlib.crc32(memoryview(buf)[: a - 9]) != crc:
                raise CorruptMcap("data section CRC mismatch")
            return scan
        if op == OP_CHANNEL:
            scan.add_channel(parse_record(Channel, buf, a, b))
        elif op == OP_MESSAGE:
            if b - a < MESSAGE_HEADER - 9:
                raise CorruptMcap(f"message record at byte {a - 9} too short")
            scan.add_run(MessageRun(buf, a - 9, 1, b - a + 9), decode)
        elif op == OP_CHUNK:
            scan.chunks[a - 9] = b - a + 9
            if decode:
                data = inflate(parse_record(Chunk, buf, a, b))
                for item in split_chunk(data):
                    if isinstance(item, MessageRun):
                        scan.add_run(item, decode)
                    elif item[0] == OP_CHANNEL:
                        scan.add_channel(parse_record(Channel, data, item[1], item[2]))
        elif op == OP_METADATA:
            md = parse_record(Metadata, buf, a, b)
            scan.metadata[md.name] = md.metadata
            scan.metadata_at[a - 9] = md.name
        elif op == OP_ATTACHMENT:
            (crc,) = struct.unpack_from("<I", buf, b - 4)
            if crc and zlib.crc32(memoryview(buf)[a : b - 4]) != crc:
                raise CorruptMcap("attachment CRC mismatch")
            att = parse_record(Attachment, buf, a, b)
            scan.attachments[att.name] = att.data
    raise CorruptMcap("no DataEnd record: the data section is incomplete")


def decode_meta(metadata: dict[str, dict[str, str]], require_crc: bool = False) -> dict[str, Any]:
    """The trial meta from the metadata records found, its CRC checked (required if `require_crc`)."""
    if TRIAL_METADATA not in metadata:
        raise NotATrial(f"no {TRIAL_METADATA!r} metadata")
    items = dict(metadata[TRIAL_METADATA])
    crc = items.pop(META_CRC_KEY, None)
    if crc is None and require_crc:
        raise CorruptMcap(f"trial metadata has no {META_CRC_KEY!r}")
    if crc is not None and crc != str(map_crc(items)):
        raise CorruptMcap("trial metadata CRC mismatch")
    return {k: json.loads(v) for k, v in items.items()}


def load(path: Path | str) -> tuple[DataScan, Summary | None]:
    """Read the whole file and scan it: magics, footer, summary CRC, data section CRC, every chunk."""
    buf = Path(path).read_bytes()
    if buf[:8] != MAGIC:
        raise CorruptMcap("no MCAP magic at the start (not an MCAP file)")
    footer_pos, footer = parse_footer(buf, len(buf))
    summary = parse_summary(buf, footer_pos, footer)
    end = footer.summary_start or footer_pos
    check_data_crc(buf, end)
    return scan_data(buf, end, summary, decode=True, crc_checked_at=end - DATA_END_RECORD), summary


def build_log(scan: DataScan) -> TrialLog:
    """The TrialLog from a decoding `scan_data` pass."""
    meta = decode_meta(scan.metadata)
    geometry, scenery = [], []
    if GEOMETRY_METADATA in scan.metadata:
        for b in json.loads(scan.metadata[GEOMETRY_METADATA].get("bodies", "[]")):
            geometry.append(Body(str(b["name"]), str(b["shape"]), tuple(b["size"]), tuple(b["rgba"])))
        for b in json.loads(scan.metadata[GEOMETRY_METADATA].get("scenery", "[]")):
            pose = tuple(float(v) for v in b["pose"])
            if len(pose) != 7:
                raise CorruptMcap(f"scenery body {b['name']!r}: a pose has 7 numbers")
            scenery.append(Body(str(b["name"]), str(b["shape"]), tuple(b["size"]), tuple(b["rgba"]), pose))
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
            labels=info.labels,
            states=info.states,
        )
    evs = []
    for _, payload in sorted(events, key=lambda e: e[0]):
        d = json.loads(payload)
        evs.append(Event(tick=int(d["tick"]), time_s=float(d["time_s"]), kind=str(d["kind"]), detail=d["detail"]))
    return TrialLog(meta=meta, channels=channels, events=evs, geometry=geometry, attachments=scan.attachments,
                    scenery=scenery)


def read_meta_only(path: Path | str) -> dict[str, Any]:
    """The trial meta through footer, summary and metadata index (~3 reads, no chunks); an unindexed
    file falls back to a scan of the data section that skips the chunks."""
    with open(path, "rb") as f:
        tail = read_tail(f)
        if tail.summary is None:
            f.seek(0)
            return decode_meta(scan_data(f.read(), tail.footer_pos, None, decode=False).metadata)
        index = next((m for m in tail.summary.metadata_indexes if m.name == TRIAL_METADATA), None)
        if index is None:
            raise NotATrial(f"no {TRIAL_METADATA!r} metadata")
        rec = read_record(f, index.offset, index.length, OP_METADATA, tail.footer.summary_start, "metadata")
    md = parse_record(Metadata, rec, 9, len(rec))
    # Nothing else read here vouches for the record (no data section CRC): without its own CRC a single bit
    # flip in the map's length or in the CRC key's name returned a map missing items, or with a stray one.
    return decode_meta({md.name: md.metadata}, require_crc=True)
