"""Message records in bulk: one numpy array per channel, cut into time-sliced chunks with their MessageIndex.

The stock `mcap.writer.Writer.add_message` costs ~8 us per message (a dataclass, several
`struct.pack` calls and BytesIO writes each). A trial has 1000-3000 ticks on each of ~4 channels,
and all messages of a per-tick channel have the same size, so here the Message records of a channel
are rows of one numpy structured array (`cdr_messages`), written straight into the chunk buffer, and
the MessageIndex entries of a chunk are a second structured array. Chunks are time slices across all
channels (`plan_chunks`), each channel's messages contiguous and in log-time order inside a chunk,
which MCAP allows. `scooplab.log.mcap_assembler` compresses the chunks and lays out the file.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .mcap_format import CDR_LE_U4, MESSAGE_HEADER, OP_MESSAGE, OP_MESSAGE_INDEX, RECORD_PREFIX, cdr_message_dtype

_MESSAGE_PREFIX = struct.Struct("<BQHIQQ")
_INDEX_PREFIX = struct.Struct("<BQHI")
_INDEX_ENTRY = np.dtype([("log_time", "<u8"), ("offset", "<u8")])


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
    arr["encap"] = CDR_LE_U4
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


def chunk_payload(plan: ChunkPlan) -> tuple[np.ndarray, list[tuple[int, bytes]]]:
    """The uncompressed chunk data and its MessageIndex records, one per channel present.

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
    data = np.empty(total, dtype=np.uint8)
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
