"""Tests of `scooplab.log.mcap_io`: bit-exact round trip, atomic writes, validity for the stock `mcap`
reader, the Foxglove views, hostile input (truncated, bit-flipped, random, empty, foreign files), and
what the fast `check_trial(deep=False)` does and does not catch.

Every test works on a small synthetic trial (a few hundred ticks) so the module runs in a few seconds.
"""

from __future__ import annotations

import io
import json
import os
import struct
import zlib
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import zstandard
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Chunk, ChunkIndex, Footer, MessageIndex, SummaryOffset
from mcap.writer import CompressionType, Writer

from scooplab.log import mcap_check
from scooplab.log import mcap_format as fmt
from scooplab.log import mcap_io as mio
from scooplab.log.mcap_io import LogError, channel_frames, check_trial, read_meta, read_trial, write_trial
from scooplab.log.mcap_scan import iter_records
from scooplab.log.trial_log import POSE_SUFFIXES, Body, Channel, Event, TrialLog

RATE_HZ = 1000.0
N = 400
BODIES = [
    Body("ball", "sphere", (0.02,), (1.0, 0.5, 0.0, 1.0)),
    Body("paddle", "box", (0.1, 0.2, 0.01)),
    Body("cup", "cylinder", (0.03, 0.08), (0.1, 0.2, 0.9, 0.5)),
]


def make_log(n: int = N) -> TrialLog:
    """Channels with different ticks, awkward field names, special floats; events, geometry, files."""
    rng = np.random.default_rng(7)
    tick = np.arange(n, dtype=np.int64)
    time_s = tick / RATE_HZ  # not exactly representable: checks that time_s itself round-trips
    obs_fields = ("ball.x", "ball.vx", "pad_force[3]", "Ball.X", "time_s", "3d")
    obs = rng.standard_normal((n, len(obs_fields)))
    obs[:6, 0] = [-0.0, np.inf, -np.inf, 5e-324, 1.7976931348623157e308, 0.0]
    cmd_tick = tick[5::3]  # another rate and start
    cmd = Channel(
        ("grip.width", "grip.force"), cmd_tick, cmd_tick / RATE_HZ, rng.random((len(cmd_tick), 2)), ("m", "N")
    )
    pose_fields, pose_cols = [], []
    for k, body in enumerate(BODIES):
        pose_fields += [f"{body.name}.{s}" for s in POSE_SUFFIXES]
        half = 0.5 * time_s * (k + 1)
        pos = np.stack([0.1 * k + 0.05 * np.sin(time_s), 0.05 * np.cos(time_s), 0.5 - 0.3 * time_s], axis=1)
        quat = np.stack([np.zeros(n), np.zeros(n), np.sin(half), np.cos(half)], axis=1)
        pose_cols += [pos, quat]
    poses = np.concatenate(pose_cols, axis=1)
    poses[:10, :7] = np.nan  # the ball appears late: /tf leaves it out until then
    channels = {
        "obs": Channel(obs_fields, tick, time_s, obs, ("m", "m/s", "N", "", "s", "")),
        "cmd": cmd,
        "truth_poses": Channel(tuple(pose_fields), tick, time_s, poses),
        "empty": Channel(("a", "b"), np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros((0, 2))),
        "bare": Channel((), tick[::50], time_s[::50], np.zeros((len(tick[::50]), 0))),
    }
    events = [
        Event(120, 0.12, "contact", {"force_N": 3.25, "pads": [1, 2]}),
        Event(0, 0.0, "start"),
        Event(300, 0.3, "outcome", {"outcome": "success", "note": "Griff geschlossen ✓"}),
        Event(120, 0.12, "contact", {"second": True}),
    ]
    meta = {
        "trial_id": "unit-0042",
        "protocol_name": "tactile/quick",
        "outcome": "success",
        "reason": "held 0.2 s — ok",
        "condition": {"controller": "predictive", "lead_time_s": 0.17, "offset_mm": [0.0, 46.0]},
        "seed": 12345678901,
        "rep": 0,
        "control_timestep_s": 1 / RATE_HZ,
        "none": None,
        "flag": True,
        "ünïcødé": "日本語",
    }
    attachments = {"protocol.toml": b"[protocol]\nname = 'quick'\n", "raw.bin": bytes(range(256)) * 3}
    return TrialLog(meta, channels, events, BODIES, attachments)


@pytest.fixture(scope="module")
def log() -> TrialLog:
    return make_log()


@pytest.fixture(scope="module")
def good(tmp_path_factory, log) -> Path:
    path = tmp_path_factory.mktemp("mcap") / "unit-0042.mcap"
    write_trial(path, log)
    return path


def assert_same_log(a: TrialLog, b: TrialLog) -> None:
    assert b.meta == a.meta
    assert list(b.channels) == list(a.channels)
    for name, ca in a.channels.items():
        cb = b.channels[name]
        assert cb.fields == ca.fields and cb.units == ca.units, name
        assert cb.tick.dtype == np.int64 and np.array_equal(cb.tick, ca.tick), name
        # Bit for bit: -0.0, inf, denormals and the float64 time stamps survive exactly.
        assert cb.time_s.tobytes() == np.asarray(ca.time_s, dtype=np.float64).tobytes(), name
        assert cb.values.shape == ca.values.shape, name
        assert cb.values.tobytes() == np.ascontiguousarray(ca.values).tobytes(), name
    assert b.events == a.events
    assert b.geometry == a.geometry
    assert b.attachments == a.attachments


# ------------------------------------------------------------------------------------------ round trip


def test_round_trip_is_bit_exact(good, log):
    back = read_trial(good)
    assert_same_log(log, back)
    assert np.signbit(back.channels["obs"].values[0, 0]) and back.channels["obs"].values[1, 0] == np.inf


@pytest.mark.parametrize("compression", ["zstd", "lz4", ""])
def test_round_trip_many_small_chunks(tmp_path, log, compression):
    if compression == "lz4":
        pytest.importorskip("lz4")
    path = tmp_path / "small.mcap"
    size = write_trial(path, log, compression=compression, chunk_bytes=4096)
    assert size == path.stat().st_size
    assert_same_log(log, read_trial(path))
    assert check_trial(path) == check_trial(path, deep=False) == (True, "")
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.statistics.chunk_count == len(summary.chunk_indexes) > 10
    # Chunks are time slices: their ranges never overlap and their sizes stay near the limit.
    ranges = sorted((c.message_start_time, c.message_end_time) for c in summary.chunk_indexes)
    assert all(a[1] < b[0] for a, b in zip(ranges, ranges[1:], strict=False))
    assert max(c.uncompressed_size for c in summary.chunk_indexes) <= 4096


def test_random_bit_patterns_round_trip(tmp_path):
    rng = np.random.default_rng(3)
    bits = rng.integers(0, 2**63, size=(300, 5), dtype=np.int64).view(np.float64)
    bits[np.isnan(bits)] = -0.0  # NaN payloads are not part of the contract
    tick = np.arange(300, dtype=np.int64) * 7
    log = TrialLog({"outcome": "failure"}, {"bits": Channel(tuple("abcde"), tick, tick * 0.001, bits)})
    write_trial(tmp_path / "bits.mcap", log)
    assert_same_log(log, read_trial(tmp_path / "bits.mcap"))


def test_read_meta_equals_meta_without_touching_chunks(good, log, monkeypatch):
    class NoInflate:
        def __init__(self, *a, **k):
            raise AssertionError("read_meta decompressed a chunk")

    monkeypatch.setattr(zstandard, "ZstdDecompressor", NoInflate)
    assert read_meta(good) == log.meta


def test_empty_trial_round_trips(tmp_path):
    log = TrialLog({"trial_id": "nothing", "outcome": "aborted"})
    write_trial(tmp_path / "e.mcap", log)
    assert_same_log(log, read_trial(tmp_path / "e.mcap"))
    assert check_trial(tmp_path / "e.mcap") == check_trial(tmp_path / "e.mcap", deep=False) == (True, "")


# ------------------------------------------------------------------------------------ file validity


def test_stock_reader_reads_every_message(good, log):
    expected = {"/" + name: len(ch) for name, ch in log.channels.items()}
    expected["/events"] = len(log.events)
    with open(good, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        topics = {c.id: c.topic for c in summary.channels.values()}
        counts = {topics[cid]: n for cid, n in summary.statistics.channel_message_counts.items()}
        seen = Counter(channel.topic for _, channel, _ in reader.iter_messages())
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = {a.name: (a.media_type, a.data) for a in reader.iter_attachments()}
    for topic, n in expected.items():
        assert counts[topic] == n and seen.get(topic, 0) == n, topic
    assert counts == dict(seen) | {"/empty": 0}
    assert summary.statistics.message_count == sum(seen.values())
    assert json.loads(metadata["scooplab.trial"]["outcome"]) == "success"
    assert [b["name"] for b in json.loads(metadata["scooplab.geometry"]["bodies"])] == ["ball", "paddle", "cup"]
    assert attachments["protocol.toml"] == ("application/toml", log.attachments["protocol.toml"])
    assert attachments["raw.bin"][0] == "application/octet-stream"
    # The streaming reader checks the data section CRC and every chunk CRC on the way.
    with open(good, "rb") as f:
        assert sum(1 for _ in NonSeekingReader(f, validate_crcs=True).iter_messages()) == sum(seen.values())


def test_indexes_point_at_the_right_records(tmp_path, log):
    """MessageIndex entries, ChunkIndex fields and SummaryOffsets, checked record by record."""
    path = tmp_path / "idx.mcap"
    write_trial(path, log, chunk_bytes=8192)
    data = path.read_bytes()
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    total = 0
    for ci in summary.chunk_indexes:
        assert data[ci.chunk_start_offset] == fmt.OP_CHUNK
        chunk = Chunk.read(
            ReadDataStream(io.BytesIO(data[ci.chunk_start_offset + 9 : ci.chunk_start_offset + ci.chunk_length]))
        )
        assert (chunk.message_start_time, chunk.message_end_time) == (ci.message_start_time, ci.message_end_time)
        assert len(chunk.data) == ci.compressed_size and chunk.uncompressed_size == ci.uncompressed_size
        raw = zstandard.ZstdDecompressor().decompress(chunk.data)
        times = []
        for cid, offset in ci.message_index_offsets.items():
            assert data[offset] == fmt.OP_MESSAGE_INDEX
            (length,) = struct.unpack_from("<Q", data, offset + 1)
            index = MessageIndex.read(ReadDataStream(io.BytesIO(data[offset + 9 : offset + 9 + length])))
            assert index.channel_id == cid
            assert [t for t, _ in index.records] == sorted(t for t, _ in index.records)
            for t, at in index.records:
                op, n, channel_id, _, log_time = struct.unpack_from("<BQHIQ", raw, at)
                assert (op, channel_id, log_time) == (fmt.OP_MESSAGE, cid, t)
                times.append(t)
            total += len(index.records)
        assert min(times) == ci.message_start_time and max(times) == ci.message_end_time
        end = max(ci.message_index_offsets.values())
        assert end < ci.chunk_start_offset + ci.chunk_length + ci.message_index_length
    assert total == summary.statistics.message_count
    # Summary offsets: each group starts with a record of its opcode and ends inside the summary.
    (summary_start, offsets_start) = struct.unpack_from("<QQ", data, len(data) - 8 - 20)
    footer_at = len(data) - 8 - fmt.FOOTER_RECORD
    groups = {}
    for op, a, b in iter_records(data, offsets_start, footer_at):
        group = SummaryOffset.read(ReadDataStream(io.BytesIO(data[a:b])))
        assert op == 0x0E and data[group.group_start] == group.group_opcode
        assert summary_start <= group.group_start and group.group_start + group.group_length <= offsets_start
        groups[group.group_opcode] = group
    assert set(groups) == {0x03, 0x04, 0x0B, 0x08, 0x0A, 0x0D}


def test_cdr_layout_and_times(good, log):
    obs = log.channels["obs"]
    with open(good, "rb") as f:
        reader = make_reader(f)
        msgs = [(s, c, m) for s, c, m in reader.iter_messages(topics=["/obs"])]
    schema, channel, _ = msgs[0]
    assert channel.message_encoding == "cdr" and schema.encoding == "ros2msg"
    assert schema.name == "scooplab/msg/Obs"
    names = [line.split()[1] for line in schema.data.decode().splitlines()]
    assert names == ["time_s", "ball_x", "ball_vx", "pad_force_3", "ball_x_2", "time_s_2", "f_3d"]
    assert json.loads(channel.metadata["scooplab.fields"]) == list(obs.fields)
    for i, (_, _, m) in enumerate(msgs):
        assert m.sequence == obs.tick[i]
        assert m.log_time == m.publish_time == round(obs.time_s[i] * 1e9)
        assert m.data[:4] == b"\x00\x01\x00\x00"
        floats = np.frombuffer(m.data, dtype="<f8", offset=4)
        assert floats.tobytes() == np.concatenate(([obs.time_s[i]], obs.values[i])).tobytes()


def test_foxglove_views(good, log):
    with open(good, "rb") as f:
        reader = make_reader(f)
        tf = [(s, m) for s, _, m in reader.iter_messages(topics=["/tf"])]
        scene = [(s, m) for s, _, m in reader.iter_messages(topics=["/scene"])]
    assert tf[0][0].name == "foxglove.FrameTransforms" and tf[0][0].encoding == "jsonschema"
    assert scene[0][0].name == "foxglove.SceneUpdate"
    duration_s = N / RATE_HZ
    assert 0 < len(tf) <= duration_s * 50 + 1
    gaps = np.diff([m.log_time for _, m in tf])
    assert gaps.min() >= 1e9 / 50 - 1
    poses = log.channels["truth_poses"]
    for _, m in tf:
        msg = json.loads(m.data)
        i = int(np.searchsorted(poses.time_s, m.log_time / 1e9 - 1e-12))
        children = [t["child_frame_id"] for t in msg["transforms"]]
        assert children == (["paddle", "cup"] if i < 10 else ["ball", "paddle", "cup"])
        for t in msg["transforms"]:
            assert t["parent_frame_id"] == "world"
            assert t["timestamp"]["sec"] * 10**9 + t["timestamp"]["nsec"] == m.log_time
            j = poses.fields.index(f"{t['child_frame_id']}.px")
            got = [t["translation"][a] for a in "xyz"] + [t["rotation"][a] for a in "xyzw"]
            np.testing.assert_allclose(got, poses.values[i, j : j + 7], atol=1e-6)
    entities = {e["id"]: e for e in json.loads(scene[0][1].data)["entities"]}
    assert entities["ball"]["spheres"][0]["size"] == {"x": 0.04, "y": 0.04, "z": 0.04}
    assert entities["paddle"]["cubes"][0]["size"] == {"x": 0.1, "y": 0.2, "z": 0.01}
    assert entities["cup"]["cylinders"][0]["size"] == {"x": 0.06, "y": 0.06, "z": 0.08}
    assert all(e["frame_locked"] and e["frame_id"] == e["id"] for e in entities.values())
    assert entities["cup"]["cylinders"][0]["color"] == {"r": 0.1, "g": 0.2, "b": 0.9, "a": 0.5}


def test_reads_a_file_written_by_the_stock_writer(tmp_path, log):
    """The reader does not depend on this writer's layout (channel records inside chunks, etc.)."""
    with io.BytesIO(b"".join(mio.encode_trial(log, compression=""))) as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        messages = list(reader.iter_messages(log_time_order=False))
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    path = tmp_path / "stock.mcap"
    with open(path, "wb") as out:
        w = Writer(out, chunk_size=2048, compression=CompressionType.ZSTD)
        w.start()
        ids = {}
        for c in summary.channels.values():
            s = summary.schemas[c.schema_id]
            ids[c.id] = w.register_channel(
                c.topic, c.message_encoding, w.register_schema(s.name, s.encoding, s.data), c.metadata
            )
        for _, c, m in messages:
            w.add_message(ids[c.id], log_time=m.log_time, data=m.data, publish_time=m.publish_time, sequence=m.sequence)
        for name, md in metadata.items():
            w.add_metadata(name, md)
        for name, data in log.attachments.items():
            w.add_attachment(0, 0, name, "application/octet-stream", data)
        w.finish()
    assert_same_log(log, read_trial(path))
    assert check_trial(path) == check_trial(path, deep=False) == (True, "")


# ------------------------------------------------------------------------------------------ atomicity


def test_failed_write_leaves_no_file_and_no_temp(tmp_path, log, monkeypatch):
    path = tmp_path / "t.mcap"

    def boom(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", boom)  # the data is written, the sync fails
    with pytest.raises(LogError, match="No space left"):
        write_trial(path, log)
    assert list(tmp_path.iterdir()) == []


def test_failed_write_keeps_the_previous_file(tmp_path, log, monkeypatch):
    path = tmp_path / "t.mcap"
    path.write_bytes(b"previous")

    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_trial(path, log)
    assert path.read_bytes() == b"previous"
    assert [p.name for p in tmp_path.iterdir()] == ["t.mcap"]


def test_write_replaces_and_leaves_no_temp(tmp_path, log):
    path = tmp_path / "t.mcap"
    path.write_bytes(b"old")
    write_trial(path, log)
    assert [p.name for p in tmp_path.iterdir()] == ["t.mcap"]
    assert read_meta(path) == log.meta


@pytest.mark.parametrize(
    "broken",
    [
        lambda lg: lg.channels.__setitem__("events", lg.channels["cmd"]),
        lambda lg: lg.channels["cmd"].__setattr__("values", np.zeros((3, 2))),
        lambda lg: lg.channels["cmd"].__setattr__("tick", -lg.channels["cmd"].tick - 1),
        lambda lg: lg.channels["cmd"].__setattr__("time_s", lg.channels["cmd"].time_s[::-1].copy()),
        lambda lg: lg.meta.__setitem__("bad", object()),
        lambda lg: lg.events.append(Event(1, float("nan"), "x")),
    ],
)
def test_unrepresentable_logs_raise_and_write_nothing(tmp_path, broken):
    lg = make_log(60)
    broken(lg)
    with pytest.raises(LogError) as e:
        write_trial(tmp_path / "bad.mcap", lg)
    assert "bad.mcap" in str(e.value) and "\n" not in str(e.value)
    assert list(tmp_path.iterdir()) == []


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


# -------------------------------------------------------------------------------------- frames, names


def test_channel_frames(good, log):
    frames = channel_frames(good)
    assert set(frames) == set(log.channels) | {"events"}
    for name, ch in log.channels.items():
        df = frames[name]
        assert list(df.columns) == ["tick", "time_s", *ch.fields]
        assert df.shape == (len(ch), 2 + len(ch.fields))
        assert np.array_equal(df["tick"].to_numpy(), ch.tick)
    obs = frames["obs"]
    np.testing.assert_array_equal(obs["ball.vx"].to_numpy(), log.channels["obs"].column("ball.vx"))
    ev = frames["events"]
    assert list(ev.columns) == ["tick", "time_s", "kind", "detail"] and len(ev) == len(log.events)
    assert ev["kind"].tolist() == [e.kind for e in log.events]


def test_ros_field_names():
    assert mio.ros_field_names(["ball.x", "pad_force[3]", "Ball.X", "time_s", "3d", "__", "a__b_"]) == [
        "ball_x",
        "pad_force_3",
        "ball_x_2",
        "time_s_2",
        "f_3d",
        "f",
        "a_b",
    ]
    assert mio.schema_name("truth_poses") == "scooplab/msg/TruthPoses"
    assert mio.schema_name("3d-cam") == "scooplab/msg/C3dCam"


def test_log_error_is_one_line():
    e = LogError(Path("/runs/a.mcap"), "bad\nthing  here")
    assert str(e) == "/runs/a.mcap: bad thing here" and e.path == "/runs/a.mcap"
