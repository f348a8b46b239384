"""Salvage what a damaged trial file still holds: every complete chunk before the damage, and the metadata if
it is intact. Public API: `salvage` (read), `write_salvaged` (read and write the result to a new file).

A trial file is written in one piece (temporary name, then a rename), so a damaged one comes from outside the
writer: a copy cut short, a failing disk, a file taken from a quarantine. Its layout (`scooplab.log.mcap_io`):
magic, Header, Schema and Channel records, chunks (time slices across all channels, each followed by its
message indexes), then the Metadata records, the attachments, DataEnd and the summary. `salvage` walks the
records from the start and keeps every chunk that is complete and passes its CRC, stopping at the first
record that is cut short or damaged. So each channel comes back as a prefix of the original, whole chunks
only (a chunk holds up to ~1 MiB of messages: a short trial may be a single chunk, all or nothing); the trial
metadata, the geometry and the attachments come back only if the damage lies after them, and the trial
metadata only if its own CRC holds.

The salvaged log is marked as such and is never a finished trial: its meta has a "salvaged" item (source
file, chunks recovered, where and why the walk stopped) and no "outcome" (an outcome read from the damaged
file is kept as "outcome_before_salvage"). `check_trial`, resuming (`scooplab.runner.run_dir.pending`) and
the run index all require an outcome, so they refuse a salvaged file even under a trial's final name.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.records import Attachment, Channel, Chunk, Header, Metadata

from .mcap_format import (
    GEOMETRY_METADATA,
    MAGIC,
    MESSAGE_HEADER,
    OP_ATTACHMENT,
    OP_CHANNEL,
    OP_CHUNK,
    OP_DATA_END,
    OP_HEADER,
    OP_MESSAGE,
    OP_METADATA,
    PREFIX,
    RECORD_PREFIX,
    TRIAL_METADATA,
    CorruptMcap,
    LogError,
    NotATrial,
)
from .mcap_read import DataScan, build_log, decode_meta
from .mcap_scan import MessageRun, inflate, parse_record, split_chunk
from .mcap_write import write_trial
from .trial_log import TrialLog

SALVAGED_KEY = "salvaged"  # the meta item that marks a salvaged log
OUTCOME_BEFORE = "outcome_before_salvage"


@dataclass
class Salvaged:
    """What `salvage` recovered.

    Attributes:
        log: the salvaged trial (meta marked, see the module docstring).
        chunks: complete chunks recovered.
        complete: the walk reached the DataEnd record: the data section was whole (only the summary, if
            anything, was lost).
        stopped: where and why the walk stopped ("" if `complete`).
        metadata: the trial metadata was recovered, its CRC intact.
    """

    log: TrialLog
    chunks: int
    complete: bool
    stopped: str
    metadata: bool

    def describe(self) -> str:
        """One line: what was recovered and what was lost."""
        ticks = ", ".join(f"{name} {len(ch)}" for name, ch in self.log.channels.items()) or "no channel rows"
        meta = "trial metadata intact" if self.metadata else "no trial metadata"
        end = "data section complete" if self.complete else f"stopped: {self.stopped}"
        return f"{self.chunks} complete chunk(s) ({ticks} rows, {len(self.log.events)} events), {meta}; {end}"


def _walk(buf: bytes, scan: DataScan) -> tuple[int, str, bool]:
    """Feed `scan` every complete, intact record of the data section of `buf`, in file order.

    Returns:
        (chunks decoded, where and why the walk stopped or "", whether it reached DataEnd).
    """
    pos, chunks, end = 8, 0, len(buf)
    while pos < end:
        if end - pos < RECORD_PREFIX:
            return chunks, f"file ends inside a record prefix at byte {pos}", False
        op, length = PREFIX.unpack_from(buf, pos)
        a, b = pos + RECORD_PREFIX, pos + RECORD_PREFIX + length
        if length > end - a:
            return chunks, f"record 0x{op:02x} at byte {pos} is cut short ({end - a} of {length} bytes)", False
        try:
            if pos == 8:
                if op != OP_HEADER:
                    return chunks, "no header record after the magic", False
                parse_record(Header, buf, a, b)
            elif op == OP_DATA_END:
                return chunks, "", True
            elif op == OP_CHANNEL:
                scan.add_channel(parse_record(Channel, buf, a, b))
            elif op == OP_MESSAGE:  # a message outside any chunk (other writers)
                if length < MESSAGE_HEADER - RECORD_PREFIX:
                    raise CorruptMcap("message record too short")
                scan.add_run(MessageRun(buf, pos, 1, RECORD_PREFIX + length), decode=True)
            elif op == OP_CHUNK:
                _add_chunk(scan, inflate(parse_record(Chunk, buf, a, b)))
                chunks += 1
            elif op == OP_METADATA:
                md = parse_record(Metadata, buf, a, b)
                scan.metadata[md.name] = md.metadata
            elif op == OP_ATTACHMENT:
                (crc,) = struct.unpack_from("<I", buf, b - 4)
                if crc and zlib.crc32(memoryview(buf)[a : b - 4]) != crc:
                    raise CorruptMcap("attachment CRC mismatch")
                att = parse_record(Attachment, buf, a, b)
                scan.attachments[att.name] = att.data
        except (CorruptMcap, ValueError, KeyError, TypeError, struct.error, zlib.error) as e:
            return chunks, f"record 0x{op:02x} at byte {pos} is damaged ({e})", False
        pos = b
    return chunks, f"file ends at byte {end}, before the DataEnd record", False


def _add_chunk(scan: DataScan, data: bytes) -> None:
    """Decode one inflated chunk into `scan`, all or nothing (a failure leaves `scan` as it was)."""
    before = {cid: (len(i.seq), len(i.floats), len(i.events), scan.counts.get(cid, 0)) for cid, i in scan.infos.items()}
    try:
        for item in split_chunk(data):
            if isinstance(item, MessageRun):
                scan.add_run(item, decode=True)
            elif item[0] == OP_CHANNEL:
                scan.add_channel(parse_record(Channel, data, item[1], item[2]))
    except Exception:
        for cid, info in scan.infos.items():
            n_seq, n_floats, n_events, count = before.get(cid, (0, 0, 0, 0))
            del info.seq[n_seq:], info.floats[n_floats:], info.events[n_events:]
            scan.counts[cid] = count
        raise


def salvage(path: Path | str) -> Salvaged:
    """Recover the complete chunks (and the metadata, if intact) of a damaged or truncated trial file.

    Raises:
        LogError: the file cannot be read, is not an MCAP file, or holds nothing of a trial to recover.
    """
    try:
        buf = Path(path).read_bytes()
    except OSError as e:
        raise LogError(path, f"cannot read: {e.strerror or e}") from e
    if buf[:8] != MAGIC:
        raise LogError(path, "no MCAP magic at the start: nothing to salvage")
    scan = DataScan()
    chunks, stopped, complete = _walk(buf, scan)
    original: dict[str, Any] = {}
    metadata = False
    if TRIAL_METADATA in scan.metadata:
        try:
            original = decode_meta(scan.metadata, require_crc=True)
            metadata = True
        except (CorruptMcap, NotATrial, ValueError) as e:
            stopped = f"{stopped}; " if stopped else ""
            stopped += f"trial metadata not recovered ({e})"
    scan.metadata[TRIAL_METADATA] = {}  # build_log wants one; the salvaged meta replaces it below
    try:
        log = build_log(scan)
    except (ValueError, KeyError, TypeError):  # a damaged geometry record: drop it, keep the rest
        scan.metadata.pop(GEOMETRY_METADATA, None)
        log = build_log(scan)
    if not any(len(ch) for ch in log.channels.values()) and not log.events and not metadata:
        raise LogError(path, f"nothing of a trial to salvage ({stopped or 'no scooplab channels'})")
    meta = {k: v for k, v in original.items() if k not in ("outcome", SALVAGED_KEY)}
    if "outcome" in original:
        meta[OUTCOME_BEFORE] = original["outcome"]
    meta[SALVAGED_KEY] = {"from": str(path), "chunks": chunks, "complete": complete, "stopped": stopped,
                          "metadata": metadata, "rows": {name: len(ch) for name, ch in log.channels.items()}}
    log.meta = meta
    return Salvaged(log, chunks, complete, stopped, metadata)


def write_salvaged(path: Path | str, out: Path | str) -> Salvaged:
    """`salvage(path)` and write the result to `out` (atomically). `out` must not be `path`.

    Raises:
        LogError: as `salvage`, or `out` is `path` or cannot be written.
    """
    src, dst = Path(path), Path(out)
    if dst.exists() and src.exists() and dst.samefile(src):
        raise LogError(out, "the salvaged log must go to a new file, not over the damaged one")
    result = salvage(src)
    write_trial(dst, result.log)
    return result


def is_salvaged(meta: dict[str, Any]) -> bool:
    """True for the meta of a salvaged log."""
    return SALVAGED_KEY in meta
