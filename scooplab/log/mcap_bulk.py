"""Bulk MCAP record building and parsing with numpy: the fast path under `scooplab.log.mcap_io`.

Writing. The stock `mcap.writer.Writer.add_message` costs ~8 us per message (a dataclass, several
`struct.pack` calls and BytesIO writes each). A trial has 1000-3000 ticks on each of ~4 channels,
and all messages of a per-tick channel have the same size, so here the Message records of a channel
are rows of one numpy structured array (`cdr_messages`), written straight into the chunk buffer,
and the MessageIndex entries of a chunk are a second structured array. Chunks are time slices
across all channels (`plan_chunks`), each channel's messages contiguous and in log-time order
inside a chunk, which MCAP allows. Chunks are CRC'd and compressed in a thread pool (zstd, lz4
and zlib.crc32 release the GIL), and the data section CRC is combined from the per-part CRCs
(`crc32_combine`) instead of re-reading megabytes. `McapAssembler` lays out the whole file with
its summary, indexes and statistics; small records go through `mcap.records` classes.

Parsing. Inside a decompressed chunk, consecutive Message records of equal length are recognised
as a run and viewed as a structured array (`split_chunk`), so reading is bulk too. Everything that
walks bytes checks bounds first and raises `McapFormatError`, so corrupt input cannot index out of
range or loop forever (every step advances by at least one 9-byte record prefix).

Layout reference: https://mcap.dev/spec (all integers little-endian).
"""

from __future__ import annotations

import os
import struct
import threading
import zlib
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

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

RECORD_PREFIX = 9  # opcode u1 + record length u8
MESSAGE_HEADER = RECORD_PREFIX + 2 + 4 + 8 + 8  # + channel_id, sequence, log_time, publish_time
FOOTER_RECORD = RECORD_PREFIX + 8 + 8 + 4
CDR_LE_HEADER = b"\x00\x01\x00\x00"  # CDR encapsulation: plain CDR, little-endian, options 0
_CDR_LE_U4 = int.from_bytes(CDR_LE_HEADER, "little")
_PREFIX = struct.Struct("<BQ")
_MESSAGE_PREFIX = struct.Struct("<BQHIQQ")
_INDEX_PREFIX = struct.Struct("<BQHI")
_INDEX_ENTRY = np.dtype([("log_time", "<u8"), ("offset", "<u8")])


Buffer = bytes | np.ndarray  # a part of the output file: bytes, or a uint8 array (uncompressed chunk)


class McapFormatError(ValueError):
    """The bytes are not well-formed MCAP (bounds, opcodes, sizes); the message says where."""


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


def cdr_messages(
    channel_id: int,
    sequence: np.ndarray,
    log_time: np.ndarray,
    *blocks: np.ndarray,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """All Message records of one per-tick channel as one structured array (one row per record).

    Args:
        channel_id: MCAP channel id.
        sequence: (n,) sequence numbers (the control ticks), each 0 <= s < 2**32.
        log_time: (n,) uint64 log (= publish) times in nanoseconds.
        *blocks: float64 arrays of shape (n,) or (n, k), concatenated along the fields to form the
            CDR body; copied bit for bit (so -0.0, inf and NaN survive).
        out: optional contiguous uint8 buffer of exactly n records' bytes to fill in place.

    Returns:
        Array of `cdr_message_dtype(total k)`; `arr.view(np.uint8)` is the byte stream of the records.
    """
    n = sequence.shape[0]
    widths = [1 if b.ndim == 1 else b.shape[1] for b in blocks]
    dt = cdr_message_dtype(sum(widths))
    arr = np.empty(n, dtype=dt) if out is None else out.view(dt)
    arr["op"] = OP_MESSAGE
    arr["length"] = dt.itemsize - RECORD_PREFIX
    arr["channel_id"] = channel_id
    arr["sequence"] = sequence
    arr["log_time"] = log_time
    arr["publish_time"] = log_time
    arr["encap"] = _CDR_LE_U4
    j = 0
    for b, w in zip(blocks, widths, strict=True):
        if w:
            # Writing through the field view fills the records in place: one strided copy per block.
            arr["floats"][:, j : j + w] = b.reshape(n, w)
        j += w
    return arr


@dataclass
class Stream:
    """The Message records of one channel, in log-time order, serialised on demand.

    Attributes:
        channel_id: MCAP channel id.
        log_time: (n,) uint64 ns, non-decreasing.
        ends: (n,) int64, end offset of record i in the channel's byte stream (record i starts at
            ends[i-1], or 0).
        write: write(out, first, stop) serialises records [first, stop) into the uint8 buffer `out`
            of exactly their size; chunks are filled this way with no intermediate copy.
    """

    channel_id: int
    log_time: np.ndarray
    ends: np.ndarray
    write: Callable[[np.ndarray, int, int], None]


def cdr_stream(channel_id: int, sequence: np.ndarray, log_time: np.ndarray, *blocks: np.ndarray) -> Stream:
    """A `Stream` of fixed-size CDR records (see `cdr_messages`), built straight into chunk buffers."""
    n = sequence.shape[0]
    rec = cdr_message_dtype(sum(1 if b.ndim == 1 else b.shape[1] for b in blocks)).itemsize

    def write(out: np.ndarray, first: int, stop: int) -> None:
        cdr_messages(channel_id, sequence[first:stop], log_time[first:stop], *(b[first:stop] for b in blocks), out=out)

    return Stream(channel_id, log_time, np.arange(1, n + 1, dtype=np.int64) * rec, write)


def variable_stream(channel_id: int, sequence: list[int], log_time: list[int], payloads: list[bytes]) -> Stream:
    """A `Stream` of records with arbitrary payloads (JSON events, transforms): per-message Python.

    The caller gives the messages in log-time order; these channels hold a few hundred messages at
    most, so the ~1 us per message of `struct.pack` is fine here.
    """
    pack = _MESSAGE_PREFIX.pack
    parts = []
    for seq, t, data in zip(sequence, log_time, payloads, strict=True):
        parts.append(pack(OP_MESSAGE, MESSAGE_HEADER - RECORD_PREFIX + len(data), channel_id, seq, t, t))
        parts.append(data)
    sizes = np.fromiter((MESSAGE_HEADER + len(p) for p in payloads), dtype=np.int64, count=len(payloads))
    ends = np.cumsum(sizes)
    blob = np.frombuffer(b"".join(parts), dtype=np.uint8)

    def write(out: np.ndarray, first: int, stop: int) -> None:
        out[:] = blob[int(ends[first - 1]) if first else 0 : int(ends[stop - 1])]

    return Stream(channel_id, np.asarray(log_time, dtype=np.uint64), ends, write)


@dataclass
class ChunkPlan:
    """One chunk to build: (stream, first, stop) message ranges and the chunk's time range (ns)."""

    parts: list[tuple[Stream, int, int]]
    start_time: int
    end_time: int


def plan_chunks(streams: list[Stream], limit: int) -> list[ChunkPlan]:
    """Cut all streams into time slices of at most ~`limit` uncompressed bytes each.

    A chunk holds every message with log time in (t_prev, t_k], so chunk time ranges never overlap
    and a reader seeking in time touches one chunk. A single instant whose messages exceed `limit`
    still goes in one chunk (rather than splitting equal timestamps across chunks).

    Args:
        streams: the channels' message streams (each sorted by log time).
        limit: target maximum uncompressed chunk size in bytes.
    """
    streams = [s for s in streams if s.ends.shape[0]]
    if not streams:
        return []
    # Channels usually share one time base: deduplicate the arrays before the (sorting) union.
    distinct: list[np.ndarray] = []
    for s in streams:
        if not any(d is s.log_time or np.array_equal(d, s.log_time) for d in distinct):
            distinct.append(s.log_time)
    times = distinct[0] if len(distinct) == 1 else np.unique(np.concatenate(distinct))
    if len(distinct) == 1 and times.shape[0] > 1 and (np.diff(times) == 0).any():
        times = np.unique(times)
    # counts[s][j]: messages of stream s with log_time <= times[j]; cum[j]: their total bytes.
    counts = [np.searchsorted(s.log_time, times, side="right") for s in streams]
    cum = np.zeros(times.shape[0], dtype=np.int64)
    for s, c in zip(streams, counts, strict=True):
        cum += np.concatenate(([0], s.ends))[c]
    plans = []
    prev_j, prev_bytes = -1, 0
    last = times.shape[0] - 1
    while prev_j < last:
        j = int(np.searchsorted(cum, prev_bytes + limit, side="right")) - 1
        j = min(max(j, prev_j + 1), last)
        parts = []
        for s, c in zip(streams, counts, strict=True):
            first = int(c[prev_j]) if prev_j >= 0 else 0
            stop = int(c[j])
            if stop > first:
                parts.append((s, first, stop))
        plans.append(ChunkPlan(parts, int(times[prev_j + 1]), int(times[j])))
        prev_j, prev_bytes = j, int(cum[j])
    return plans


def chunk_size(plan: ChunkPlan) -> int:
    """Uncompressed size of the chunk's data in bytes."""
    return sum(int(s.ends[stop - 1]) - (int(s.ends[first - 1]) if first else 0) for s, first, stop in plan.parts)


def chunk_payload(plan: ChunkPlan, out: np.ndarray | None = None) -> tuple[np.ndarray, list[tuple[int, bytes]]]:
    """The uncompressed chunk data and its MessageIndex records, one per channel present.

    Args:
        plan: from `plan_chunks`.
        out: optional uint8 buffer of `chunk_size(plan)` bytes to build the data in.

    Returns:
        (data as a uint8 array, [(channel_id, message_index_record_bytes), ...]); MessageIndex
        offsets are relative to the start of `data`, as the spec requires.
    """
    spans = []
    total = 0
    for s, first, stop in plan.parts:
        a = int(s.ends[first - 1]) if first else 0
        b = int(s.ends[stop - 1])
        spans.append((a, b, total))
        total += b - a
    data = np.empty(total, dtype=np.uint8) if out is None else out
    indexes = []
    for (s, first, stop), (a, b, base) in zip(plan.parts, spans, strict=True):
        s.write(data[base : base + b - a], first, stop)
        m = stop - first
        entries = np.empty(m, dtype=_INDEX_ENTRY)
        entries["log_time"] = s.log_time[first:stop]
        entries["offset"][0] = base
        entries["offset"][1:] = s.ends[first : stop - 1] - a + base
        head = _INDEX_PREFIX.pack(OP_MESSAGE_INDEX, 2 + 4 + 16 * m, s.channel_id, 16 * m)
        indexes.append((s.channel_id, head + entries.tobytes()))
    return data, indexes


# ----------------------------------------------------------------------------------------- parsing


def iter_records(buf: bytes | memoryview, start: int, end: int) -> Iterator[tuple[int, int, int]]:
    """Walk the records in `buf[start:end]`.

    Yields:
        (opcode, body_start, body_end) per record; the body excludes the 9-byte prefix.

    Raises:
        McapFormatError: if a record prefix or body runs past `end`.
    """
    pos = start
    while pos < end:
        if end - pos < RECORD_PREFIX:
            raise McapFormatError(f"truncated record prefix at byte {pos}")
        op, length = _PREFIX.unpack_from(buf, pos)
        body = pos + RECORD_PREFIX
        if length > end - body:
            raise McapFormatError(f"record 0x{op:02x} at byte {pos} claims {length} bytes, past the end")
        yield op, body, body + length
        pos = body + length


def _run_length(buf: bytes, pos: int, end: int, length: int) -> int:
    """How many consecutive Message records of body `length` start at `pos` (at least 1).

    Probes windows of doubling size so that a chunk of alternating sizes stays linear overall.
    """
    rec = RECORD_PREFIX + length
    kmax = (end - pos) // rec
    # Variable-size messages (JSON) end a run at once: check the next prefix before any numpy.
    if kmax < 2 or _PREFIX.unpack_from(buf, pos + rec) != (OP_MESSAGE, length):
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
            raise McapFormatError(f"truncated record prefix at chunk byte {pos}")
        op, length = _PREFIX.unpack_from(data, pos)
        if length > end - pos - RECORD_PREFIX:
            raise McapFormatError(f"record 0x{op:02x} at chunk byte {pos} runs past the chunk end")
        if op == OP_MESSAGE:
            if length < MESSAGE_HEADER - RECORD_PREFIX:
                raise McapFormatError(f"message record at chunk byte {pos} is too short ({length} bytes)")
            k = _run_length(data, pos, end, length)
            yield MessageRun(data, pos, k, RECORD_PREFIX + length)
            pos += k * (RECORD_PREFIX + length)
        else:
            yield op, pos + RECORD_PREFIX, pos + RECORD_PREFIX + length
            pos += RECORD_PREFIX + length


def run_dtype(record_size: int, n_floats: int | None) -> np.dtype:
    """Dtype to view a `MessageRun`: header fields, plus either the CDR float64s or the raw payload."""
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
    return bool((encap == _CDR_LE_U4).all())


# -------------------------------------------------------------------------------------- assembling


_local = threading.local()
_CRC32_POLY = 0xEDB88320  # CRC-32 (zlib, MCAP) polynomial, reflected


def _multmodp(a: int, b: int) -> int:
    """a(x) * b(x) modulo the CRC-32 polynomial, reflected bit order (zlib's multmodp)."""
    if a == 0:
        return 0
    m, p = 1 << 31, 0
    while True:
        if a & m:
            p ^= b
            if a & (m - 1) == 0:
                return p
        m >>= 1
        b = (b >> 1) ^ _CRC32_POLY if b & 1 else b >> 1


_X2N = [1 << 30]  # x^(2^n) mod p for n = 0..31, starting from x^1
for _ in range(31):
    _X2N.append(_multmodp(_X2N[-1], _X2N[-1]))


def crc32_combine(crc1: int, crc2: int, len2: int) -> int:
    """CRC-32 of A + B from crc32(A), crc32(B) and len(B) in bytes, as zlib's crc32_combine.

    ~50 us in Python whatever the lengths, against ~1 ms per MB for running crc32 over B again:
    the data section CRC reuses the chunk CRCs computed (in parallel) with the compression.
    """
    p, k = 1 << 31, 3  # x^0; k = 3: len2 counts bytes, i.e. 2^3 bits
    while len2:
        if len2 & 1:
            p = _multmodp(_X2N[k & 31], p)
        len2 >>= 1
        k += 1
    return _multmodp(p, crc1) ^ crc2


def _compress_job(compression: str, level: int) -> Callable[[np.ndarray], tuple[int, Buffer, int]]:
    """A function chunk data -> (CRC-32 of data, compressed data, its CRC-32); runs in threads."""

    def job(data: np.ndarray) -> tuple[int, Buffer, int]:
        # zlib.crc32 and both compressors release the GIL on large buffers, so chunks overlap.
        crc = zlib.crc32(data)
        if compression == "zstd":
            # One compressor per thread and level: its context (MBs of tables) is reused, not rebuilt.
            cache = _local.__dict__.setdefault("zstd", {})
            if level not in cache:
                cache[level] = zstandard.ZstdCompressor(level=level)
            packed = cache[level].compress(data)
        elif compression == "lz4":
            import lz4.frame  # optional dependency: only needed if asked for

            packed = lz4.frame.compress(data, compression_level=level)
        else:
            return crc, data, crc
        return crc, packed, zlib.crc32(packed)

    return job


def _scratch(size: int) -> np.ndarray:
    """A uint8 buffer of at least `size` bytes private to the calling thread, reused across calls."""
    buf = getattr(_local, "scratch", None)
    if buf is None or buf.shape[0] < size:
        buf = _local.scratch = np.empty(max(size, 1 << 20), dtype=np.uint8)
    return buf


_pool: ThreadPoolExecutor | None = None
_pool_pid = -1


def _thread_pool() -> ThreadPoolExecutor | None:
    """A process-wide pool for chunk compression, or None on one core.

    Keyed on the pid: a pool inherited through fork has no threads behind it and would hang.
    """
    global _pool, _pool_pid
    workers = min(4, os.cpu_count() or 1)
    if workers < 2:
        return None
    if _pool is None or _pool_pid != os.getpid():
        _pool, _pool_pid = (
            ThreadPoolExecutor(max_workers=workers, thread_name_prefix="mcap-chunk"),
            os.getpid(),
        )
    return _pool


class McapAssembler:
    """Lays out a complete, indexed MCAP file from schemas, channels, message streams and the rest.

    Layout: magic, Header, Schema and Channel records, Chunks each followed by its MessageIndex
    records, Metadata, Attachments, DataEnd (data section CRC), then the summary: Schemas,
    Channels, Statistics, ChunkIndexes, AttachmentIndexes, MetadataIndexes, SummaryOffsets,
    Footer (summary CRC) and magic. The output is a list of buffers (bytes, or uint8 arrays for
    uncompressed chunks) so that nothing is joined into one big buffer.
    """

    def __init__(self, library: str, profile: str = "") -> None:
        self.parts: list[Buffer] = []
        self.offset = 0
        self._crc = 0
        self.schemas: list[Schema] = []
        self.channels: list[Channel] = []
        self.stats = Statistics(
            attachment_count=0,
            channel_count=0,
            channel_message_counts={},
            chunk_count=0,
            message_count=0,
            message_end_time=0,
            message_start_time=0,
            metadata_count=0,
            schema_count=0,
        )
        self.chunk_indexes: list[ChunkIndex] = []
        self.attachment_indexes: list[AttachmentIndex] = []
        self.metadata_indexes: list[MetadataIndex] = []
        self._put(MAGIC)
        self._record(Header(profile=profile, library=library))

    def _put(self, data: Buffer, crc: int | None = None) -> None:
        """Append a part; `crc` (its CRC-32, if already known) saves a pass over big parts."""
        n = memoryview(data).nbytes
        self.parts.append(data)
        self._crc = zlib.crc32(data, self._crc) if crc is None else crc32_combine(self._crc, crc, n)
        self.offset += n

    def _record(self, record: McapRecord) -> int:
        """Serialise one record with its mcap.records class; returns its length in bytes."""
        builder = RecordBuilder()
        record.write(builder)
        data = builder.end()
        self._put(data)
        return len(data)

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self.schemas) + 1, data=data, encoding=encoding, name=name)
        self.schemas.append(schema)
        self._record(schema)
        return schema.id

    def add_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]) -> int:
        channel = Channel(
            id=len(self.channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            metadata=metadata,
            schema_id=schema_id,
        )
        self.channels.append(channel)
        self.stats.channel_message_counts[channel.id] = 0
        self._record(channel)
        return channel.id

    def add_streams(
        self, streams: list[Stream], compression: str = "zstd", level: int = 1, chunk_bytes: int = 1 << 20
    ) -> None:
        """Write all messages as time-sliced chunks of at most ~`chunk_bytes` uncompressed.

        Args:
            streams: one per channel, from `cdr_stream` / `variable_stream`.
            compression: "zstd", "lz4" or "" (none).
            level: compressor level (see `scooplab.log.mcap_io.encode_trial`).
            chunk_bytes: target maximum uncompressed chunk size in bytes.
        """
        plans = plan_chunks(streams, chunk_bytes)
        sizes = [chunk_size(p) for p in plans]
        if compression:
            # Chunk data only lives until it is compressed: build it in a reused per-thread buffer.
            # Fresh multi-MB arrays cost a page fault per 4 KiB on first touch, which measured as
            # much as building the records themselves.
            scratch = _scratch(sum(sizes))
            cuts = np.cumsum([0, *sizes]).tolist()
            payloads = [chunk_payload(p, scratch[a:b]) for p, a, b in zip(plans, cuts, cuts[1:], strict=False)]
        else:
            payloads = [chunk_payload(p) for p in plans]
        job = _compress_job(compression, level)
        pool = _thread_pool() if len(payloads) > 1 and compression else None
        datas = [d for d, _ in payloads]
        done = list(pool.map(job, datas)) if pool else [job(d) for d in datas]
        for plan, (data, indexes), (crc, packed, packed_crc) in zip(plans, payloads, done, strict=True):
            start = self.offset
            length = self._chunk(plan, crc, len(data), compression, packed, packed_crc)
            index_offsets, index_start = {}, self.offset
            for channel_id, record in indexes:
                index_offsets[channel_id] = self.offset
                self._put(record)
            self.chunk_indexes.append(
                ChunkIndex(
                    chunk_length=length,
                    chunk_start_offset=start,
                    compression=compression,
                    compressed_size=len(packed),
                    message_end_time=plan.end_time,
                    message_index_length=self.offset - index_start,
                    message_index_offsets=index_offsets,
                    message_start_time=plan.start_time,
                    uncompressed_size=len(data),
                )
            )
            for s, first, stop in plan.parts:
                self.stats.channel_message_counts[s.channel_id] += stop - first
            self.stats.chunk_count += 1
        nonempty = [s for s in streams if s.ends.shape[0]]
        if nonempty:
            self.stats.message_count += sum(int(s.ends.shape[0]) for s in nonempty)
            self.stats.message_start_time = min(int(s.log_time[0]) for s in nonempty)
            self.stats.message_end_time = max(int(s.log_time[-1]) for s in nonempty)

    def _chunk(self, plan: ChunkPlan, crc: int, size: int, compression: str, packed: Buffer, packed_crc: int) -> int:
        """Write a Chunk record; returns its length in bytes.

        The fields are those of `mcap.records.Chunk.write`, but the prefix is packed here and the
        compressed data appended as its own part: going through RecordBuilder would copy
        megabytes twice for nothing.
        """
        name = compression.encode()
        n = len(packed) if isinstance(packed, bytes) else packed.nbytes
        body = 8 + 8 + 8 + 4 + 4 + len(name) + 8 + n
        head = struct.pack("<BQQQQII", OP_CHUNK, body, plan.start_time, plan.end_time, size, crc, len(name))
        self._put(head + name + struct.pack("<Q", n))
        self._put(packed, packed_crc)
        return RECORD_PREFIX + body

    def add_metadata(self, name: str, metadata: dict[str, str]) -> None:
        start = self.offset
        length = self._record(Metadata(name=name, metadata=metadata))
        self.metadata_indexes.append(MetadataIndex(offset=start, length=length, name=name))

    def add_attachment(self, name: str, media_type: str, data: bytes, log_time: int = 0) -> None:
        start = self.offset
        attachment = Attachment(create_time=log_time, log_time=log_time, name=name, media_type=media_type, data=data)
        length = self._record(attachment)
        self.attachment_indexes.append(
            AttachmentIndex(
                offset=start,
                length=length,
                log_time=log_time,
                create_time=log_time,
                data_size=len(data),
                name=name,
                media_type=media_type,
            )
        )

    def finish(self) -> list[Buffer]:
        """DataEnd, summary, footer and magic; returns all parts of the file in order."""
        self._record(DataEnd(self._crc))
        st = self.stats
        st.schema_count, st.channel_count = len(self.schemas), len(self.channels)
        st.attachment_count, st.metadata_count = len(self.attachment_indexes), len(self.metadata_indexes)
        summary_start = self.offset
        builder = RecordBuilder()
        offsets = []
        groups = [
            (OP_SCHEMA, self.schemas),
            (OP_CHANNEL, self.channels),
            (OP_STATISTICS, [st]),
            (OP_CHUNK_INDEX, self.chunk_indexes),
            (OP_ATTACHMENT_INDEX, self.attachment_indexes),
            (OP_METADATA_INDEX, self.metadata_indexes),
        ]
        for opcode, records in groups:
            if records:
                group_start = builder.count
                for r in records:
                    r.write(builder)
                offsets.append(SummaryOffset(opcode, summary_start + group_start, builder.count - group_start))
        summary_offset_start = summary_start + builder.count
        for o in offsets:
            o.write(builder)
        summary = builder.end()
        # The summary CRC covers the summary and the footer fields before the CRC itself.
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", OP_FOOTER, 20, summary_start, summary_offset_start), crc)
        self._put(summary)
        self._record(Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc))
        self._put(MAGIC)
        return self.parts
