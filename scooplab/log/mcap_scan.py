"""Defensive MCAP parsing: walk records, find the footer and summary, inflate chunks, all CRC- and bounds-checked.

Everything here reads untrusted bytes. Every walk checks bounds before it indexes and advances by at
least one 9-byte record prefix, so corrupt input cannot index out of range or loop forever; every
problem is raised as `CorruptMcap` with a message saying where. Inside a decompressed chunk,
consecutive Message records of equal length are recognised as a run and viewed as a structured
array (`split_chunk`), so decoding is bulk too. Nothing here knows about trials.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, BinaryIO

import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.records import AttachmentIndex, Channel, Chunk, ChunkIndex, Footer, MetadataIndex, Schema, Statistics
from mcap.summary import Summary

from .mcap_format import (
    DATA_END_RECORD,
    FOOTER_RECORD,
    MAGIC,
    MESSAGE_HEADER,
    OP_ATTACHMENT_INDEX,
    OP_CHANNEL,
    OP_CHUNK_INDEX,
    OP_DATA_END,
    OP_FOOTER,
    OP_MESSAGE,
    OP_METADATA_INDEX,
    OP_SCHEMA,
    OP_STATISTICS,
    PREFIX,
    RECORD_PREFIX,
    CorruptMcap,
)

MAX_CHUNK_BYTES = 1 << 26  # refuse to inflate a (corrupt) chunk claiming more than this: 64x the writer's 1 MiB
# chunks; at 1 GiB an 8 kB zstd bomb inflated to 256 MB in 0.16 s (the fuzz tests)


def iter_records(buf: bytes | memoryview, start: int, end: int) -> Iterator[tuple[int, int, int]]:
    """Walk the records in `buf[start:end]`.

    Yields:
        (opcode, body_start, body_end) per record; the body excludes the 9-byte prefix.

    Raises:
        CorruptMcap: if a record prefix or body runs past `end`.
    """
    pos = start
    while pos < end:
        if end - pos < RECORD_PREFIX:
            raise CorruptMcap(f"truncated record prefix at byte {pos}")
        op, length = PREFIX.unpack_from(buf, pos)
        body = pos + RECORD_PREFIX
        if length > end - body:
            raise CorruptMcap(f"record 0x{op:02x} at byte {pos} claims {length} bytes, past the end")
        yield op, body, body + length
        pos = body + length


class _StrictStream(ReadDataStream):
    """mcap's ReadDataStream returns short reads at the end of a record (a string whose length field
    is corrupt then reads "whatever is left"); here a field running past the record end is an error."""

    def read(self, length: int) -> bytes:
        data = super().read(length)
        if len(data) != length:
            raise CorruptMcap(f"a field of {length} bytes runs past the end of its record")
        return data


def parse_record(cls: type, buf: bytes | memoryview, start: int, end: int) -> Any:
    """Read one record body `buf[start:end]` with its mcap.records class."""
    return cls.read(_StrictStream(io.BytesIO(bytes(buf[start:end]))))


def _run_length(buf: bytes, pos: int, end: int, length: int) -> int:
    """How many consecutive Message records of body `length` start at `pos` (at least 1).

    Probes windows of doubling size so that a chunk of alternating sizes stays linear overall.
    """
    rec = RECORD_PREFIX + length
    kmax = (end - pos) // rec
    # Variable-size messages (JSON) end a run at once: check the next prefix before any numpy.
    if kmax < 2 or PREFIX.unpack_from(buf, pos + rec) != (OP_MESSAGE, length):
        return 1
    head = np.dtype({"names": ["op", "length"], "formats": ["u1", "<u8"], "offsets": [0, 1], "itemsize": rec})
    view = np.frombuffer(buf, dtype=head, count=kmax, offset=pos)
    k, window = 1, 64
    while k < kmax:
        w = view[k : k + window]
        ok = (w["op"] == OP_MESSAGE) & (w["length"] == length)
        if not ok.all():
            return k + int(np.argmin(ok))
        k += w.shape[0]
        window *= 2
    return k


@dataclass
class MessageRun:
    """`count` consecutive Message records of identical size `record_size` at `buf[offset:]`."""

    buf: bytes
    offset: int
    count: int
    record_size: int

    def view(self, dtype: np.dtype) -> np.ndarray:
        """The run as a structured array of `dtype` (itemsize must be `record_size`); no copy."""
        return np.frombuffer(self.buf, dtype=dtype, count=self.count, offset=self.offset)

    def channel_ids(self) -> np.ndarray:
        """(count,) uint16 channel ids of the run's messages."""
        if self.count == 1:
            return np.array(struct.unpack_from("<H", self.buf, self.offset + RECORD_PREFIX), dtype=np.uint16)
        dt = np.dtype({"names": ["c"], "formats": ["<u2"], "offsets": [9], "itemsize": self.record_size})
        return self.view(dt)["c"]


def split_chunk(data: bytes) -> Iterator[tuple[int, int, int] | MessageRun]:
    """Walk decompressed chunk data: Message records come out in runs, other records one by one.

    Yields:
        `MessageRun` for each maximal run of equal-size Message records, else
        (opcode, body_start, body_end) as `iter_records` does.
    """
    pos, end = 0, len(data)
    while pos < end:
        if end - pos < RECORD_PREFIX:
            raise CorruptMcap(f"truncated record prefix at chunk byte {pos}")
        op, length = PREFIX.unpack_from(data, pos)
        if length > end - pos - RECORD_PREFIX:
            raise CorruptMcap(f"record 0x{op:02x} at chunk byte {pos} runs past the chunk end")
        if op == OP_MESSAGE:
            if length < MESSAGE_HEADER - RECORD_PREFIX:
                raise CorruptMcap(f"message record at chunk byte {pos} is too short ({length} bytes)")
            k = _run_length(data, pos, end, length)
            yield MessageRun(data, pos, k, RECORD_PREFIX + length)
            pos += k * (RECORD_PREFIX + length)
        else:
            yield op, pos + RECORD_PREFIX, pos + RECORD_PREFIX + length
            pos += RECORD_PREFIX + length


def inflate(chunk: Chunk) -> bytes:
    """Decompress a chunk, bounded by its declared size, and check its CRC."""
    size = chunk.uncompressed_size
    if size > MAX_CHUNK_BYTES:
        raise CorruptMcap(f"chunk claims {size} uncompressed bytes")
    if chunk.compression == "zstd":
        declared = zstandard.frame_content_size(chunk.data)
        if declared not in (-1, size):  # -1: size not in the frame header
            raise CorruptMcap("zstd frame size does not match the chunk record")
        data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=size)
    elif chunk.compression == "lz4":
        import lz4.frame  # optional dependency: only files written with lz4 need it

        data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=size)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise CorruptMcap(f"unsupported chunk compression {chunk.compression!r}")
    if len(data) != size:
        raise CorruptMcap("chunk decompressed to the wrong size")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise CorruptMcap("chunk CRC mismatch")
    return data


# ------------------------------------------------------------------------------ footer and summary


def parse_footer(buf: bytes, size: int, base: int = 0) -> tuple[int, Footer]:
    """Check both magics and parse the footer; `buf` holds the file from byte `base` to `size`.

    Returns:
        (offset of the Footer record, the footer), its offsets checked to lie inside the file.
    """
    if size < 2 * len(MAGIC) + FOOTER_RECORD:
        raise CorruptMcap(f"too short to be an MCAP file ({size} bytes)")
    if buf[size - base - 8 : size - base] != MAGIC:
        raise CorruptMcap("no MCAP magic at the end (truncated, or not an MCAP file)")
    pos = size - 8 - FOOTER_RECORD
    op, length = PREFIX.unpack_from(buf, pos - base)
    if op != OP_FOOTER or length != FOOTER_RECORD - RECORD_PREFIX:
        raise CorruptMcap("no footer record before the end magic")
    footer = parse_record(Footer, buf, pos - base + RECORD_PREFIX, pos - base + FOOTER_RECORD)
    if footer.summary_start and not 8 <= footer.summary_start <= pos:
        raise CorruptMcap(f"footer points to summary at byte {footer.summary_start}, outside the file")
    if footer.summary_offset_start and not footer.summary_start <= footer.summary_offset_start <= pos:
        raise CorruptMcap("footer summary offset outside the summary")
    return pos, footer


def parse_summary(buf: bytes, footer_pos: int, footer: Footer, base: int = 0) -> Summary | None:
    """Parse and CRC-check the summary section; `buf` holds the file from byte `base`."""
    if footer.summary_start == 0:
        return None
    lo, hi = footer.summary_start - base, footer_pos - base
    if footer.summary_crc and zlib.crc32(buf[lo : hi + FOOTER_RECORD - 4]) != footer.summary_crc:
        raise CorruptMcap("summary CRC mismatch")
    summary = Summary()
    for op, a, b in iter_records(buf, lo, hi):
        if op == OP_SCHEMA:
            s = parse_record(Schema, buf, a, b)
            summary.schemas[s.id] = s
        elif op == OP_CHANNEL:
            c = parse_record(Channel, buf, a, b)
            summary.channels[c.id] = c
        elif op == OP_STATISTICS:
            summary.statistics = parse_record(Statistics, buf, a, b)
        elif op == OP_CHUNK_INDEX:
            summary.chunk_indexes.append(parse_record(ChunkIndex, buf, a, b))
        elif op == OP_METADATA_INDEX:
            summary.metadata_indexes.append(parse_record(MetadataIndex, buf, a, b))
        elif op == OP_ATTACHMENT_INDEX:
            summary.attachment_indexes.append(parse_record(AttachmentIndex, buf, a, b))
    return summary


def check_data_crc(buf: bytes, end: int) -> None:
    """Verify the data section CRC up front, if the DataEnd record sits right before `end`.

    Done before parsing anything in the data section, so that corruption is reported as such
    rather than as whatever the damaged bytes happen to break first.
    """
    at = end - DATA_END_RECORD
    if at >= 8 and PREFIX.unpack_from(buf, at) == (OP_DATA_END, 4):
        (crc,) = struct.unpack_from("<I", buf, at + RECORD_PREFIX)
        if crc and zlib.crc32(memoryview(buf)[:at]) != crc:
            raise CorruptMcap("data section CRC mismatch")


@dataclass
class Tail:
    """The end of a file, read without the data section: size, footer, and the checked summary."""

    size: int
    footer_pos: int
    footer: Footer
    summary: Summary | None  # None: the writer left no summary (unindexed file)


def read_tail(f: BinaryIO) -> Tail:
    """Check the start magic, then read footer and summary with a few seeks (no data section)."""
    size = f.seek(0, os.SEEK_END)
    f.seek(0)
    if f.read(8) != MAGIC:
        raise CorruptMcap("no MCAP magic at the start (not an MCAP file)")
    tail_at = max(0, size - 8 - FOOTER_RECORD)
    f.seek(tail_at)
    footer_pos, footer = parse_footer(f.read(), size, base=tail_at)
    summary = None
    if footer.summary_start:
        f.seek(footer.summary_start)
        data = f.read(footer_pos + FOOTER_RECORD - footer.summary_start)
        summary = parse_summary(data, footer_pos, footer, base=footer.summary_start)
    return Tail(size, footer_pos, footer, summary)


def read_record(f: BinaryIO, offset: int, length: int, opcode: int, end: int, what: str) -> bytes:
    """The whole record an index entry points at: `length` bytes at `offset`, checked to lie in
    [8, end) and to start with `opcode` and a matching length; `what` names the record in errors."""
    if not (offset >= 8 and RECORD_PREFIX <= length <= end - offset):
        raise CorruptMcap(f"{what} index points outside the data section")
    f.seek(offset)
    rec = f.read(length)
    if len(rec) != length or PREFIX.unpack_from(rec, 0) != (opcode, length - RECORD_PREFIX):
        raise CorruptMcap(f"{what} index does not point to a {what} record")
    return rec
