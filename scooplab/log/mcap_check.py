"""Integrity checks of a trial file: a shallow one (~1 ms, structure and metadata) and a deep one (every CRC).

`shallow_problem` reads only the start, the footer, the summary and the records the summary points at
(headers of chunks, message indexes and attachments; the metadata records in full): nothing is
decompressed, so its cost does not grow with the trial length. It catches a file that is truncated
at any point (the end magic and footer are gone), a corrupt footer or summary (summary CRC), an index
that points outside the data section or at the wrong kind of record, and corrupt or incomplete trial
metadata (its own CRC, the "outcome" key). It does not read the chunk contents, so a bit flip inside
a chunk passes it, as does one in the Header, Schema and Channel records at the start of the data
section, in an attachment's payload or in the geometry metadata (it reads none of them in full);
`deep_problem` catches those: it runs the shallow check, then reads the whole file, checks the data section CRC and
every chunk CRC, decodes every message and checks the summary against what the data holds.

Both return "" for a good file or a one-line reason, and raise `CorruptMcap`, `NotATrial` or OSError
for a file that cannot be parsed at all (`scooplab.log.mcap_io.check_trial` turns those into its answer).
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import BinaryIO

from mcap.records import ChunkIndex, Metadata
from mcap.summary import Summary

from .mcap_format import (
    DATA_END_RECORD,
    OP_ATTACHMENT,
    OP_CHUNK,
    OP_DATA_END,
    OP_HEADER,
    OP_MESSAGE_INDEX,
    OP_METADATA,
    PREFIX,
    RECORD_PREFIX,
    TRIAL_METADATA,
)
from .mcap_read import DataScan, build_log, decode_meta, load
from .mcap_scan import parse_record, read_record, read_tail

_CHUNK_FIXED = struct.Struct("<BQQQQ")  # prefix, message_start_time, message_end_time, uncompressed_size
_INDEX_HEAD = struct.Struct("<BQH")  # prefix, channel_id


def shallow_problem(path: Path | str) -> str:
    """Footer, summary and indexed records consistent, trial metadata intact with an outcome ("" if so)."""
    with open(path, "rb") as f:
        tail = read_tail(f)  # both magics, footer offsets inside the file, summary CRC
        summary, footer = tail.summary, tail.footer
        if summary is None:
            return "no summary section (file not finished by its writer)"
        if not footer.summary_crc:
            return "summary has no CRC (only check_trial(deep=True) can vouch for it)"
        f.seek(8)
        head = f.read(RECORD_PREFIX)
        if len(head) < RECORD_PREFIX or head[0] != OP_HEADER:
            return "no header record after the magic"
        data_start = 8 + RECORD_PREFIX + PREFIX.unpack(head)[1]
        data_end = footer.summary_start - DATA_END_RECORD  # offset of the DataEnd record
        f.seek(max(data_end, 0))
        if data_end < data_start or PREFIX.unpack(f.read(RECORD_PREFIX)) != (OP_DATA_END, 4):
            return "no DataEnd record right before the summary"
        problem = _statistics_problem(summary)
        if problem:
            return problem
        # Indexed records in file order: each inside the data section, none overlapping the previous.
        spans = sorted(
            [
                (ci.chunk_start_offset, ci.chunk_length + ci.message_index_length, "chunk")
                for ci in summary.chunk_indexes
            ]
            + [(mi.offset, mi.length, "metadata") for mi in summary.metadata_indexes]
            + [(ai.offset, ai.length, "attachment") for ai in summary.attachment_indexes]
        )
        pos = data_start
        for offset, length, what in spans:
            if offset < pos or length < RECORD_PREFIX or offset + length > data_end:
                return f"{what} index points outside the data section or into another record"
            pos = offset + length
        for ci in summary.chunk_indexes:
            problem = _chunk_problem(f, ci, summary)
            if problem:
                return problem
        for ai in summary.attachment_indexes:
            f.seek(ai.offset)
            if PREFIX.unpack(f.read(RECORD_PREFIX)) != (OP_ATTACHMENT, ai.length - RECORD_PREFIX):
                return "attachment index does not point to an attachment record"
        metadata = {}
        for mi in summary.metadata_indexes:
            rec = read_record(f, mi.offset, mi.length, OP_METADATA, data_end, "metadata")
            md = parse_record(Metadata, rec, RECORD_PREFIX, len(rec))
            if md.name != mi.name:
                return f"metadata index names {mi.name!r}, the record {md.name!r}"
            metadata[md.name] = md.metadata
    if TRIAL_METADATA not in metadata:
        return f"not a scooplab trial log (no {TRIAL_METADATA!r} metadata)"
    if "outcome" not in decode_meta(metadata, require_crc=True):
        return "trial metadata has no 'outcome'"
    return ""


def _statistics_problem(summary: Summary) -> str:
    """The summary's statistics disagree with its own indexes and channels ("" if not)."""
    st = summary.statistics
    if st is None:
        return "summary has no statistics"
    if st.chunk_count != len(summary.chunk_indexes) or st.metadata_count != len(summary.metadata_indexes):
        return "statistics chunk or metadata count does not match the summary indexes"
    if st.attachment_count != len(summary.attachment_indexes) or st.channel_count != len(summary.channels):
        return "statistics attachment or channel count does not match the summary"
    if not set(st.channel_message_counts) <= set(summary.channels):
        return "statistics count messages on channels the summary does not have"
    if st.message_count != sum(st.channel_message_counts.values()):
        return "statistics message count is not the sum of the channel counts"
    if any(c.schema_id and c.schema_id not in summary.schemas for c in summary.channels.values()):
        return "a channel refers to a schema the summary does not have"
    return ""


def _chunk_problem(f: BinaryIO, ci: ChunkIndex, summary: Summary) -> str:
    """The chunk record's fixed fields, and its message index records' headers, match the index entry."""
    name = ci.compression.encode()
    f.seek(ci.chunk_start_offset)
    head = f.read(_CHUNK_FIXED.size + 4 + 4 + len(name) + 8)
    expect = _CHUNK_FIXED.pack(
        OP_CHUNK, ci.chunk_length - RECORD_PREFIX, ci.message_start_time, ci.message_end_time, ci.uncompressed_size
    )
    tail = struct.pack("<I", len(name)) + name + struct.pack("<Q", ci.compressed_size)
    sizes_agree = ci.chunk_length == len(head) + ci.compressed_size
    if head[: _CHUNK_FIXED.size] != expect or head[_CHUNK_FIXED.size + 4 :] != tail or not sizes_agree:
        return f"chunk at byte {ci.chunk_start_offset} does not match its index entry"
    lo = ci.chunk_start_offset + ci.chunk_length
    hi = lo + ci.message_index_length
    for cid, offset in ci.message_index_offsets.items():
        f.seek(offset)
        got = f.read(_INDEX_HEAD.size)
        ok = lo <= offset and offset + _INDEX_HEAD.size <= hi and len(got) == _INDEX_HEAD.size
        op, length, channel_id = _INDEX_HEAD.unpack(got) if ok else (0, 0, 0)
        if not ok or (op, channel_id) != (OP_MESSAGE_INDEX, cid) or offset + RECORD_PREFIX + length > hi:
            return f"message index of channel {cid} for the chunk at byte {ci.chunk_start_offset} is misplaced"
        if cid not in summary.channels:
            return f"chunk at byte {ci.chunk_start_offset} indexes messages on unknown channel {cid}"
    return ""


def deep_problem(path: Path | str) -> str:
    """`shallow_problem`, then the full CRC scan and decode, and the summary against the data ("" if good)."""
    problem = shallow_problem(path)
    if problem:
        return problem
    scan, summary = load(path)
    if summary is None:  # the file changed since the shallow check
        return "no summary section (file not finished by its writer)"
    problem = _summary_problem(summary, scan)
    if problem:
        return problem
    if "outcome" not in build_log(scan).meta:
        return "trial metadata has no 'outcome'"
    return ""


def _summary_problem(summary: Summary, scan: DataScan) -> str:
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
