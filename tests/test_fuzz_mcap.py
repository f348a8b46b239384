"""Fuzzing the MCAP reader (issue 5): mutated trial files give the reader's clean `LogError` (or, from
`check_trial`, a one-line reason) or a valid read, never another exception, a crash or a hang.

The inputs start from real trial logs: the committed golden files (zstd chunks), and re-encodings of one of
them with uncompressed and with lz4 chunks, small, so that mutations land among many records. Mutations are
bit flips, overwritten, inserted and deleted byte runs, truncations, and record-level edits (a length field
set to 0, off by one or huge; a record dropped, duplicated or moved; a length prefix inside a record made
huge). Half of them are then "resealed": every CRC that can still be located is recomputed, so that the
damage gets past the checksums to the parsers behind them.

Every public read entry point used by report, replay and resume runs on each input, each under a time limit:
`read_meta` (report index), `read_trial` (replay), `channel_frames` (`scooplab.load_channels`, figures),
`check_trial(deep=False)` (the run directory's resume check) and `check_trial()`. Beyond "no other
exception", their answers must agree: a file the deep check passes reads completely, one the shallow check
passes has readable metadata, and an unresealed mutation that still reads gives exactly the original data.
Examples are derandomized (CI reproduces them) and no hypothesis database is written.
"""

from __future__ import annotations

import io
import struct
import zlib
from contextlib import suppress
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from scooplab.log import mcap_format as fmt
from scooplab.log.mcap_io import LogError, channel_frames, check_trial, encode_trial, read_meta, read_trial
from scooplab.log.mcap_scan import iter_records
from scooplab.log.trial_log import Channel, TrialLog
from tests.fuzz_helpers import time_limit
from tests.mcap_samples import assert_same_log

LIMIT_S = 1.0  # per call; a good golden file reads in ~5 ms, a corrupt one is refused sooner
GOLDEN = sorted((Path(__file__).parent / "golden").glob("*.mcap"))


def fuzz(max_examples: int):
    return settings(max_examples=max_examples, derandomize=True, database=None, deadline=5000, print_blob=False,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])




# ------------------------------------------------------------------------------------------ the corpus


def _trimmed(log: TrialLog, ticks: int) -> TrialLog:
    """The first `ticks` control ticks of a trial (its events, geometry, metadata and attachments whole)."""
    channels = {}
    for name, ch in log.channels.items():
        keep = ch.tick < ticks
        channels[name] = Channel(ch.fields, ch.tick[keep], ch.time_s[keep], ch.values[keep], ch.units)
    return TrialLog(log.meta, channels, log.events, log.geometry, log.attachments)


def _records(data: bytes, start: int, end: int) -> list[tuple[int, int]]:
    """(start, end) of every record in data[start:end], its 9-byte prefix included."""
    return [(a - fmt.RECORD_PREFIX, b) for _, a, b in iter_records(data, start, end)]


class Base:
    """One intact trial file, where its records are, and what reading it must give."""

    def __init__(self, name: str, data: bytes, log: TrialLog):
        self.name, self.data, self.log = name, data, log
        index = make_reader(io.BytesIO(data)).get_summary().metadata_indexes
        trial = next(m for m in index if m.name == fmt.TRIAL_METADATA)
        self.trial_metadata = (trial.offset, trial.offset + trial.length)  # read_meta's only record
        footer_pos = len(data) - 8 - fmt.FOOTER_RECORD
        (summary_start,) = struct.unpack_from("<Q", data, footer_pos + fmt.RECORD_PREFIX)
        self.spans = _records(data, 8, summary_start) + _records(data, summary_start, len(data) - 8)
        for op, a, b in iter_records(data, 8, summary_start):  # records inside uncompressed chunks too
            if op == fmt.OP_CHUNK:
                (n,) = struct.unpack_from("<I", data, a + 28)
                if n == 0:
                    self.spans += _records(data, a + 40, b)

    def __repr__(self) -> str:  # hypothesis prints the falsifying base by name, not 300 kB of bytes
        return self.name


def _corpus() -> list[Base]:
    bases = []
    for path in GOLDEN:
        bases.append(Base(path.name, path.read_bytes(), read_trial(path)))
    small = _trimmed(read_trial(GOLDEN[1]), 40)
    for compression in ("", "lz4"):
        data = b"".join(encode_trial(small, compression=compression, chunk_bytes=4096))
        bases.append(Base(f"small-{compression or 'raw'}", data, small))
    return bases


CORPUS = _corpus()


# ------------------------------------------------------------------------------------------ mutations


def reseal(buf: bytearray) -> None:
    """Recompute every CRC that can still be located: uncompressed chunks', attachments', the data section's
    and the summary's (a chunk's CRC over compressed data cannot be recomputed without inflating it)."""
    if len(buf) < 8 + fmt.FOOTER_RECORD + 8:
        return
    footer = len(buf) - 8 - fmt.FOOTER_RECORD
    footer_ok = fmt.PREFIX.unpack_from(buf, footer) == (fmt.OP_FOOTER, fmt.FOOTER_RECORD - fmt.RECORD_PREFIX)
    (summary_start,) = struct.unpack_from("<Q", buf, footer + fmt.RECORD_PREFIX) if footer_ok else (0,)
    end = summary_start if footer_ok and 8 <= summary_start <= footer else footer
    pos = 8
    while pos + fmt.RECORD_PREFIX <= end:
        op, length = fmt.PREFIX.unpack_from(buf, pos)
        body, stop = pos + fmt.RECORD_PREFIX, pos + fmt.RECORD_PREFIX + length
        if stop > end:
            break
        if op == fmt.OP_CHUNK and length >= 40:
            (name_len,) = struct.unpack_from("<I", buf, body + 28)
            if name_len == 0 and body + 40 <= stop:
                (size,) = struct.unpack_from("<Q", buf, body + 32)
                if body + 40 + size <= stop:
                    struct.pack_into("<I", buf, body + 24, zlib.crc32(buf[body + 40 : body + 40 + size]))
        elif op == fmt.OP_ATTACHMENT and length >= 4:
            struct.pack_into("<I", buf, stop - 4, zlib.crc32(buf[body : stop - 4]))
        elif op == fmt.OP_DATA_END and length >= 4:
            struct.pack_into("<I", buf, body, zlib.crc32(buf[:pos]))
        pos = stop
    if footer_ok and 8 <= summary_start <= footer:
        struct.pack_into("<I", buf, footer + 25, zlib.crc32(buf[summary_start : footer + 25]))


LENGTHS = st.sampled_from([0, 1, 8, 2**31, 2**32 - 1, 2**32, 2**62, 2**63, 2**64 - 1]) | st.integers(0, 2**64 - 1)
U32S = st.sampled_from([0, 1, 2**31, 2**32 - 1]) | st.integers(0, 2**32 - 1)
RUNS = st.binary(min_size=1, max_size=64) | st.sampled_from([b"\0" * 64, b"\xff" * 64, fmt.MAGIC, b"\x05" * 9])


@st.composite
def byte_mutations(draw, base: Base) -> bytes:
    """1-4 byte-level edits anywhere: flips (some in the trial metadata record), overwrites, insertions,
    deletions, a truncation."""
    buf = bytearray(base.data)
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["flip", "flip", "flip_meta", "overwrite", "insert", "delete", "truncate"]))
        i = draw(st.integers(0, max(0, len(buf) - 1)))
        if op == "flip_meta" and base.trial_metadata[1] <= len(buf):
            buf[draw(st.integers(base.trial_metadata[0], base.trial_metadata[1] - 1))] ^= 1 << draw(st.integers(0, 7))
        elif op == "flip" and buf:
            buf[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "overwrite":
            run = draw(RUNS)
            buf[i : i + len(run)] = run
        elif op == "insert":
            buf[i:i] = draw(RUNS)
        elif op == "delete":
            del buf[i : i + draw(st.integers(1, 4096))]
        else:
            del buf[i:]
    return bytes(buf)


@st.composite
def record_mutations(draw, base: Base) -> bytes:
    """1-3 edits of whole records (the summary's records and those inside uncompressed chunks included)."""
    buf = bytearray(base.data)
    spans = list(base.spans)
    for _ in range(draw(st.integers(1, 3))):
        a, b = spans[draw(st.integers(0, len(spans) - 1))]
        if b > len(buf):
            continue
        op = draw(st.sampled_from(["length", "length", "off_by_one", "opcode", "field", "drop", "duplicate", "move"]))
        if op == "length":
            struct.pack_into("<Q", buf, a + 1, draw(LENGTHS))
        elif op == "off_by_one":
            (n,) = struct.unpack_from("<Q", buf, a + 1)
            struct.pack_into("<Q", buf, a + 1, max(0, n + draw(st.sampled_from([-1, 1]))))
        elif op == "opcode":
            buf[a] = draw(st.integers(0, 255))
        elif op == "field" and b - a >= fmt.RECORD_PREFIX + 4:  # a string, map or array length prefix
            at = draw(st.integers(a + fmt.RECORD_PREFIX, b - 4))
            struct.pack_into("<I", buf, at, draw(U32S))
        elif op == "drop":
            del buf[a:b]
        else:
            record = bytes(buf[a:b])
            if op == "move":
                del buf[a:b]
            c, _ = spans[draw(st.integers(0, len(spans) - 1))]
            buf[min(c, len(buf)) : min(c, len(buf))] = record
    return bytes(buf)


# ------------------------------------------------------------------------------------------ properties


def _outcome(fn, path):
    """fn(path) under `time_limit`: ("ok", value) or ("error", LogError); any other exception fails the test."""
    with time_limit(LIMIT_S):
        try:
            return "ok", fn(path)
        except LogError as e:
            text = str(e)
            assert text.startswith(f"{path}: ") and "\n" not in text and e.path == str(path), text
            return "error", e


def checksums_present(buf: bytes) -> bool:
    """The footer's summary CRC and the DataEnd CRC before the summary are there and not 0 ("not computed")."""
    if len(buf) < 8 + fmt.FOOTER_RECORD + 8:
        return False
    footer = len(buf) - 8 - fmt.FOOTER_RECORD
    summary_start, _, summary_crc = struct.unpack_from("<QQI", buf, footer + fmt.RECORD_PREFIX)
    at = summary_start - fmt.DATA_END_RECORD
    if not summary_crc or not 8 <= at <= footer - fmt.DATA_END_RECORD:
        return False
    return fmt.PREFIX.unpack_from(buf, at) == (fmt.OP_DATA_END, 4) and struct.unpack_from("<I", buf, at + 9)[0] != 0


def assert_reader_is_clean(path: Path, data: bytes, base: Base, resealed: bool) -> None:
    path.write_bytes(data)
    meta = _outcome(read_meta, path)
    trial = _outcome(read_trial, path)
    # channel_frames starts with read_trial: on a file that fails it, it can only fail the same way
    frames = _outcome(channel_frames, path) if trial[0] == "ok" else trial
    checks = {}
    for deep in (False, True):
        with time_limit(LIMIT_S):
            ok, reason = check_trial(path, deep=deep)
        assert isinstance(ok, bool) and (reason == "" if ok else reason.startswith(f"{path}: ")), reason
        assert "\n" not in reason
        checks[deep] = ok

    if trial[0] == "ok":
        log = trial[1]
        for name, ch in log.channels.items():
            n = len(ch.tick)
            assert ch.time_s.shape == (n,) and ch.values.shape == (n, len(ch.fields)), name
            assert ch.tick.dtype == np.int64 and ch.values.dtype == np.float64, name
        assert frames[0] == "ok", frames[1]  # the same file, read the same way
        assert set(frames[1]) == {*log.channels, "events"}
        assert all(len(frames[1][name]) == len(ch.tick) for name, ch in log.channels.items())
    if checks[True]:  # what the deep check vouches for reads completely
        assert trial[0] == "ok" and meta[0] == "ok", (trial[1], meta[1])
        assert meta[1] == trial[1].meta and "outcome" in meta[1]
    if checks[False]:  # what the resume check keeps, the report's index can read
        assert meta[0] == "ok", meta[1]
    if meta[0] == "ok" and trial[0] == "ok":
        assert meta[1] == trial[1].meta
    if not resealed and checksums_present(data):  # as written: whatever still reads is the original, bit for bit
        if meta[0] == "ok":
            assert meta[1] == base.log.meta
        if trial[0] == "ok":
            assert_same_log(base.log, trial[1])


@pytest.fixture(scope="module")
def trial_file(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz") / "trial.mcap"


BASES = st.sampled_from(CORPUS)


# ------------------------------------------------------------------------------------------ tests


def test_the_corpus_reads_back_intact(trial_file):
    assert len(CORPUS) == len(GOLDEN) + 2 >= 6
    for base in CORPUS:
        trial_file.write_bytes(base.data)
        assert check_trial(trial_file) == (True, "") and check_trial(trial_file, deep=False) == (True, "")
        assert_same_log(base.log, read_trial(trial_file))
        assert read_meta(trial_file) == base.log.meta
        assert len(base.spans) > 10


@fuzz(220)
@given(data=st.data(), base=BASES)
def test_byte_mutations(trial_file, data, base):
    assert_reader_is_clean(trial_file, data.draw(byte_mutations(base)), base, resealed=False)


@fuzz(200)
@given(data=st.data(), base=BASES)
def test_byte_mutations_resealed(trial_file, data, base):
    buf = bytearray(data.draw(byte_mutations(base)))
    reseal(buf)
    assert_reader_is_clean(trial_file, bytes(buf), base, resealed=True)


@fuzz(200)
@given(data=st.data(), base=BASES)
def test_record_mutations(trial_file, data, base):
    assert_reader_is_clean(trial_file, data.draw(record_mutations(base)), base, resealed=False)


@fuzz(220)
@given(data=st.data(), base=BASES)
def test_record_mutations_resealed(trial_file, data, base):
    buf = bytearray(data.draw(record_mutations(base)))
    reseal(buf)
    assert_reader_is_clean(trial_file, bytes(buf), base, resealed=True)


def test_read_meta_refuses_a_trial_map_a_bit_flip_has_cut_or_renamed(trial_file):
    """read_meta reads nothing but this record, and a flip in the map's length (the map then ends early,
    without its CRC item) or in the CRC key's name ("scooplab.crc32" becomes an ordinary item) made it return
    a map missing items, or with a stray one, as if intact: 100 of the 18,000 single-bit flips of a golden
    file's trial metadata record did (found by trying them all; the random flips above rarely hit these bytes)."""
    base = CORPUS[0]
    a, b = base.trial_metadata
    name_len = struct.unpack_from("<I", base.data, a + fmt.RECORD_PREFIX)[0]
    map_len_at = a + fmt.RECORD_PREFIX + 4 + name_len
    crc_item_at = base.data.rindex(fmt.META_CRC_KEY.encode(), a, b) - 4
    for pos in [*range(map_len_at, map_len_at + 4), *range(crc_item_at, crc_item_at + 4 + len(fmt.META_CRC_KEY))]:
        for bit in range(8):
            flipped = bytearray(base.data)
            flipped[pos] ^= 1 << bit
            trial_file.write_bytes(flipped)
            with suppress(LogError):
                assert read_meta(trial_file) == base.log.meta, (pos - a, bit)
