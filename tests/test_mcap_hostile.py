"""Tests of `scooplab.log.mcap_io` on hostile input (truncated, bit-flipped, random, empty, foreign files) and
of what the fast `check_trial(deep=False)` does and does not catch.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
import zstandard
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.reader import make_reader
from mcap.records import ChunkIndex, Footer
from mcap.writer import Writer

from scooplab.log import mcap_check
from scooplab.log import mcap_format as fmt
from scooplab.log.mcap_io import LogError, channel_frames, check_trial, read_meta, read_trial, write_trial
from scooplab.log.trial_log import TrialLog
from tests.mcap_samples import assert_same_log

# ------------------------------------------------------------------------------------- hostile input


def assert_rejected(path: Path, allow_meta: dict | None = None, shallow: bool = True) -> None:
    """Every reader raises LogError (read_meta may also return the intact meta); check_trial says no,
    and so does check_trial(deep=False) if `shallow` (else it may say either)."""
    with pytest.raises(LogError) as e:
        read_trial(path)
    assert str(path) in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(LogError):
        channel_frames(path)
    ok, reason = check_trial(path)
    assert not ok and str(path) in reason and "\n" not in reason
    ok, reason = check_trial(path, deep=False)
    assert not (shallow and ok) and (ok or str(path) in reason and "\n" not in reason)
    try:
        meta = read_meta(path)
    except LogError:
        return
    assert allow_meta is not None and meta == allow_meta


@pytest.mark.parametrize(
    "content",
    [
        b"",
        b"\0" * 4096,
        bytes(np.random.default_rng(1).integers(0, 256, 5000, dtype=np.uint8)),
        b"trial_id,outcome\nx,success\n" * 50,
        fmt.MAGIC,
        fmt.MAGIC * 10,
    ],
    ids=["empty", "zeros", "random", "csv", "magic", "magics"],
)
def test_garbage_is_rejected(tmp_path, content):
    path = tmp_path / "x.mcap"
    path.write_bytes(content)
    assert_rejected(path)


def test_missing_file_and_directory_are_rejected(tmp_path):
    assert_rejected(tmp_path / "nope.mcap")
    assert_rejected(tmp_path)


def test_truncated_files_are_rejected(tmp_path, good, log):
    data = good.read_bytes()
    cuts = set(np.linspace(0, len(data) - 1, 40).astype(int).tolist())
    cuts |= {1, 7, 8, 9, 16, len(data) - 1, len(data) - 8, len(data) - 9, len(data) - 37, len(data) - 38}
    for cut in sorted(cuts):
        path = tmp_path / f"cut{cut}.mcap"
        path.write_bytes(data[:cut])
        assert_rejected(path)


def test_bit_flips_are_detected(tmp_path, good, log):
    data = bytearray(good.read_bytes())
    rng = np.random.default_rng(11)
    positions = rng.integers(0, len(data), 40).tolist() + [0, 8, 20, len(data) - 1, len(data) - 20]
    for pos in positions:
        flipped = bytearray(data)
        flipped[pos] ^= 1 << int(rng.integers(0, 8))
        path = tmp_path / f"flip{pos}.mcap"
        path.write_bytes(flipped)
        # read_meta reads only footer, summary and the metadata record: a flip elsewhere is not its
        # business, but it must never return altered metadata. Nor is a flip inside a chunk the
        # shallow check's (see test_chunk_interior_bit_flip_needs_the_deep_check).
        assert_rejected(path, allow_meta=log.meta, shallow=False)


def test_forged_lengths_do_not_hang_or_explode(tmp_path, good):
    """A chunk that claims a huge uncompressed size, a record claiming more bytes than the file."""
    data = bytearray(good.read_bytes())
    with open(good, "rb") as f:
        chunk = make_reader(f).get_summary().chunk_indexes[0]
    forged = bytearray(data)
    struct.pack_into("<Q", forged, chunk.chunk_start_offset + 9 + 16, 2**62)  # uncompressed_size
    (tmp_path / "huge.mcap").write_bytes(forged)
    assert_rejected(tmp_path / "huge.mcap", allow_meta=read_meta(good))
    forged = bytearray(data)
    struct.pack_into("<Q", forged, chunk.chunk_start_offset + 1, 2**63)  # chunk record length
    (tmp_path / "long.mcap").write_bytes(forged)
    assert_rejected(tmp_path / "long.mcap", allow_meta=read_meta(good))


def _without_summary(data: bytes) -> bytes:
    """The same file with the summary section dropped (footer summary_start = 0), as if unindexed."""
    footer = Footer.read(ReadDataStream(io.BytesIO(data[-8 - 20 : -8])))
    builder = RecordBuilder()
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(builder)
    return data[: footer.summary_start] + builder.end() + fmt.MAGIC


def test_file_without_summary_fails_check_but_reads(tmp_path, good, log):
    path = tmp_path / "nosummary.mcap"
    path.write_bytes(_without_summary(good.read_bytes()))
    for deep in (True, False):
        ok, reason = check_trial(path, deep=deep)
        assert not ok and "summary" in reason
    assert read_meta(path) == log.meta  # falls back to a scan that skips the chunks
    assert_same_log(log, read_trial(path))


def test_missing_outcome_fails_check(tmp_path):
    path = tmp_path / "noout.mcap"
    write_trial(path, TrialLog({"trial_id": "x"}))
    for deep in (True, False):
        ok, reason = check_trial(path, deep=deep)
        assert not ok and "outcome" in reason


def test_foreign_mcap_is_not_a_trial(tmp_path):
    path = tmp_path / "foreign.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        cid = w.register_channel("/x", "json", w.register_schema("X", "jsonschema", b"{}"))
        w.add_message(cid, log_time=1, data=b"{}", publish_time=1)
        w.finish()
    assert_rejected(path)
    with pytest.raises(LogError, match="not a scooplab trial"):
        read_meta(path)


# --------------------------------------------------------------------- fast check (deep=False)


@pytest.fixture(scope="module")
def chunky(tmp_path_factory, log) -> Path:
    """The trial in many small chunks, so that cuts and flips land around many chunk boundaries."""
    path = tmp_path_factory.mktemp("mcap") / "chunky.mcap"
    write_trial(path, log, chunk_bytes=8192)
    return path


def _layout(data: bytes) -> tuple[int, list, list]:
    """(summary start, chunk indexes, metadata indexes) of a file, via the stock reader."""
    summary = make_reader(io.BytesIO(data)).get_summary()
    (summary_start,) = struct.unpack_from("<Q", data, len(data) - 8 - 20)
    return summary_start, summary.chunk_indexes, summary.metadata_indexes


@pytest.mark.parametrize("which", ["good", "chunky"])
def test_truncation_at_any_cut_point_fails_the_shallow_check(tmp_path, request, which):
    data = request.getfixturevalue(which).read_bytes()
    n = len(data)
    cuts = set(range(0, n, 53)) | set(range(64)) | set(range(n - 600, n))
    summary_start, chunks, metadata = _layout(data)
    for at in [summary_start, *(c.chunk_start_offset for c in chunks), *(m.offset for m in metadata)]:
        cuts |= set(range(at - 16, at + 16))  # around every record the summary points at
    path = tmp_path / "cut.mcap"
    path.write_bytes(data)
    for cut in sorted((c for c in cuts if 0 <= c < n), reverse=True):
        os.truncate(path, cut)  # longest first: each cut shortens the previous one
        ok, reason = check_trial(path, deep=False)
        assert not ok and str(path) in reason, cut
        assert not check_trial(path)[0], cut


def test_corrupt_footer_summary_or_metadata_fails_the_shallow_check(tmp_path, good):
    """Any one-bit flip in the footer, the summary, the start magic or the trial metadata record."""
    data = good.read_bytes()
    summary_start, _, metadata = _layout(data)
    trial = next(m for m in metadata if m.name == "scooplab.trial")
    rng = np.random.default_rng(5)
    positions = list(range(len(data) - 8 - 29, len(data)))  # footer record and end magic: every byte
    positions += list(range(trial.offset, trial.offset + trial.length))  # trial metadata: every byte
    positions += list(range(9))  # start magic, header opcode
    positions += rng.integers(summary_start, len(data) - 37, 400).tolist()
    path = tmp_path / "flip.mcap"
    path.write_bytes(data)
    with open(path, "r+b") as f:
        for pos in positions:
            f.seek(pos)
            f.write(bytes([data[pos] ^ 1 << int(rng.integers(0, 8))]))
            f.flush()
            ok, reason = check_trial(path, deep=False)
            assert not ok and str(path) in reason, pos
            assert not check_trial(path)[0], pos
            f.seek(pos)
            f.write(data[pos : pos + 1])
    assert check_trial(path, deep=False) == (True, "")


def test_chunk_interior_bit_flip_needs_the_deep_check(tmp_path, chunky, log):
    """A flip inside compressed chunk data is invisible without decompressing: deep=True only."""
    data = chunky.read_bytes()
    _, chunks, _ = _layout(data)
    rng = np.random.default_rng(9)
    path = tmp_path / "flip.mcap"
    for ci in chunks[:: max(1, len(chunks) // 10)]:
        payload_start = ci.chunk_start_offset + ci.chunk_length - ci.compressed_size
        for pos in rng.integers(payload_start, ci.chunk_start_offset + ci.chunk_length, 3).tolist():
            flipped = bytearray(data)
            flipped[pos] ^= 1 << int(rng.integers(0, 8))
            path.write_bytes(flipped)
            assert check_trial(path, deep=False) == (True, ""), pos
            ok, reason = check_trial(path)
            assert not ok and str(path) in reason, pos
            assert read_meta(path) == log.meta


def test_forged_index_fails_the_shallow_check(tmp_path, good):
    """A summary that is self-consistent (CRC recomputed) but points at the wrong bytes."""
    data = bytearray(good.read_bytes())
    summary_start, chunks, _ = _layout(bytes(data))
    ci = chunks[0]
    builder = RecordBuilder()
    ChunkIndex(**{**ci.__dict__, "chunk_start_offset": ci.chunk_start_offset - 1}).write(builder)
    forged_index = builder.end()
    builder = RecordBuilder()
    ci.write(builder)
    at = bytes(data).index(builder.end(), summary_start)
    data[at : at + len(forged_index)] = forged_index
    footer_at = len(data) - 8 - 29
    crc = zlib.crc32(bytes(data[summary_start : footer_at + 25]))
    struct.pack_into("<I", data, footer_at + 25, crc)
    path = tmp_path / "forged.mcap"
    path.write_bytes(data)
    ok, reason = check_trial(path, deep=False)
    assert not ok and "chunk" in reason
    assert not check_trial(path)[0]


def test_shallow_check_reads_little_and_inflates_nothing(good, monkeypatch):
    class NoInflate:
        def __init__(self, *a, **k):
            raise AssertionError("the shallow check decompressed a chunk")

    read = []
    real_open = open

    class Counting:
        def __init__(self, f):
            self.f = f

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()

        def __getattr__(self, name):
            return getattr(self.f, name)

        def read(self, n=-1):
            data = self.f.read(n)
            read.append(len(data))
            return data

    monkeypatch.setattr(zstandard, "ZstdDecompressor", NoInflate)
    monkeypatch.setattr(mcap_check, "open", lambda p, mode="r": Counting(real_open(p, mode)), raising=False)
    assert check_trial(good, deep=False) == (True, "")
    assert 0 < sum(read) < 0.2 * good.stat().st_size


