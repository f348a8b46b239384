"""Tests of `scooplab.log.rerun_io`: write a synthetic trial, read the .rrd back and check its content.

Reading back uses `rerun.chunk.RrdReader` (rerun-sdk 0.41; the older `rerun.recording.load_recording` and
`rerun.dataframe` are gone), which yields the recording's chunks with their entity path, timelines and
Arrow columns.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import threading
from collections import defaultdict
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from scooplab.log.rerun_io import downsample_indices, write_rrd
from scooplab.log.trial_log import Body, Channel, Event, TrialLog

RATE_HZ = 1000.0
DURATION_S = 1.0
TRIAL_ID = "unit-0007"


def _pose_fields(name: str) -> list[str]:
    return [f"{name}.{s}" for s in ("px", "py", "pz", "qx", "qy", "qz", "qw")]


def make_log(*, with_poses: bool = True) -> TrialLog:
    """A ball (sphere) and two boxes with poses, two scalar channels at 1 kHz, three events."""
    n = int(DURATION_S * RATE_HZ)
    tick = np.arange(n, dtype=np.int64)
    time_s = tick / RATE_HZ
    obs = Channel(
        fields=("ball.x", "ball.vx", "gripper.width"),
        tick=tick,
        time_s=time_s,
        values=np.stack([np.sin(time_s), np.cos(time_s), 0.05 + 0.0 * time_s], axis=1),
        units=("m", "m/s", "m"),
    )
    cmd = Channel(fields=("u0", "u1"), tick=tick, time_s=time_s, values=np.stack([time_s, -time_s], axis=1))
    channels = {"obs": obs, "cmd": cmd}
    if with_poses:
        cols = []
        fields: list[str] = []
        for k, body in enumerate(("ball", "box_a", "box_b")):
            fields += _pose_fields(body)
            half = 0.5 * time_s * (k + 1)
            cols.append(
                np.stack(
                    [
                        time_s,
                        k + 0.0 * time_s,
                        1.0 - time_s,
                        0 * time_s,
                        0 * time_s,
                        np.sin(half),
                        np.cos(half),
                    ],
                    axis=1,
                )
            )
        channels["truth_poses"] = Channel(
            fields=tuple(fields), tick=tick, time_s=time_s, values=np.concatenate(cols, axis=1)
        )
    return TrialLog(
        meta={
            "trial_id": TRIAL_ID,
            "outcome": "success",
            "reason": "caught at t=0.8 s",
            "params": {"gain": 2.0, "mode": "a|b"},
            "seed": 7,
        },
        channels=channels,
        events=[
            Event(tick=0, time_s=0.0, kind="phase", detail={"name": "approach"}),
            Event(tick=500, time_s=0.5, kind="contact", detail={"body": "ball", "force_n": 1.25}),
            Event(tick=800, time_s=0.8, kind="outcome", detail={}),
        ],
        geometry=[
            Body("ball", "sphere", (0.03,), (1.0, 0.2, 0.2, 1.0)),
            Body("box_a", "box", (0.1, 0.2, 0.3)),
            Body("box_b", "box", (0.4, 0.4, 0.02)),
        ],
    )


def read_rrd(path: Path) -> tuple[dict[str, list], rr.chunk.RrdReader]:
    """Chunks of the first recording in `path`, grouped by entity path (without the leading '/')."""
    reader = rr.chunk.RrdReader(path)
    by_entity: dict[str, list] = defaultdict(list)
    for chunk in reader.stream().collect().stream():
        by_entity[chunk.entity_path.lstrip("/")].append(chunk)
    return by_entity, reader


def temporal_rows(chunks: list) -> int:
    return sum(c.num_rows for c in chunks if not c.is_static)


def column(chunks: list, name: str) -> np.ndarray:
    """A column of the temporal chunks of one entity, flattened (list components are unwrapped)."""
    parts = []
    for c in chunks:
        if c.is_static:
            continue
        arr = c.to_record_batch().column(name)
        if pa.types.is_duration(arr.type):
            arr = arr.cast(pa.int64())
        while pa.types.is_list(arr.type) or pa.types.is_fixed_size_list(arr.type):
            arr = arr.flatten()
        parts.append(arr.to_numpy(zero_copy_only=False))
    return np.concatenate(parts)


def static_columns(chunks: list) -> set[str]:
    return {f.name for c in chunks if c.is_static for f in c.to_record_batch().schema}


def max_rows(rate_hz: float, duration_s: float) -> float:
    return rate_hz * duration_s + 2


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int, TrialLog]:
    path = tmp_path_factory.mktemp("rrd") / "trial.rrd"
    log = make_log()
    return path, write_rrd(path, log, max_rate_hz=100.0), log


def test_file_written_completely(written: tuple[Path, int, TrialLog]) -> None:
    path, nbytes, _ = written
    assert path.is_file()
    assert nbytes == path.stat().st_size > 0
    assert nbytes < 1_000_000
    assert path.read_bytes()[:4] == b"RRF2"  # the rrd stream magic
    # No temporary left behind by the atomic write.
    assert sorted(p.name for p in path.parent.iterdir()) == ["trial.rrd"]
    # LazyStore needs the footer (chunk manifest), which only a properly closed stream writes.
    reader = rr.chunk.RrdReader(path)
    assert len(reader.store()) > 0


def test_recording_identity_and_blueprint(written: tuple[Path, int, TrialLog]) -> None:
    path, _, _ = written
    reader = rr.chunk.RrdReader(path)
    (recording,) = reader.recordings()
    assert recording.application_id == "scooplab"
    assert recording.recording_id == TRIAL_ID
    assert len(reader.blueprints()) == 1


def test_blueprint_views(written: tuple[Path, int, TrialLog]) -> None:
    """The embedded default blueprint: a 3D view of world, one time series per channel, events, meta."""
    reader = rr.chunk.RrdReader(written[0])
    (blueprint,) = reader.blueprints()
    views = set()
    for chunk in reader.stream(store=blueprint).collect().stream():
        batch = chunk.to_record_batch()
        if "ViewBlueprint:class_identifier" in batch.schema.names:
            kind = batch.column("ViewBlueprint:class_identifier").flatten().to_pylist()[0]
            origin = batch.column("ViewBlueprint:space_origin").flatten().to_pylist()[0]
            views.add((kind, origin))
    assert views == {
        ("3D", "world"),
        ("TimeSeries", "plots/obs"),
        ("TimeSeries", "plots/cmd"),
        ("TextLog", "events"),
        ("TextDocument", "meta"),
    }


def test_entity_paths(written: tuple[Path, int, TrialLog]) -> None:
    by_entity, _ = read_rrd(written[0])
    expected = {
        "world",
        "world/spheres",
        "world/boxes",
        "plots/obs/ball",
        "plots/obs/gripper",
        "plots/cmd/u0",
        "plots/cmd/u1",
        "events",
        "meta",
    }
    assert expected <= set(by_entity)
    # The pose channel draws the scene; it is not plotted.
    assert not any(e.startswith("plots/truth_poses") for e in by_entity)


def test_timelines_and_downsampled_rows(written: tuple[Path, int, TrialLog]) -> None:
    path, _, log = written
    by_entity, _ = read_rrd(path)
    for entity in ("plots/obs/ball", "plots/cmd/u1", "world/spheres", "world/boxes"):
        chunks = by_entity[entity]
        for c in chunks:
            if not c.is_static:
                assert {"sim_time", "tick"} <= set(c.timeline_names)
        rows = temporal_rows(chunks)
        duration = float(log.channels["obs"].time_s[-1] - log.channels["obs"].time_s[0])
        assert 2 < rows <= max_rows(100.0, duration)

    # Kept samples are the original ones: first and last included, values and both timelines exact.
    obs = log.channels["obs"]
    chunks = by_entity["plots/obs/ball"]  # one entity, two series: ball.x, ball.vx
    ticks = column(chunks, "tick")
    assert ticks[0] == obs.tick[0] and ticks[-1] == obs.tick[-1]
    np.testing.assert_array_equal(np.diff(ticks)[:-1], 10)  # 1 kHz -> 100 Hz: every 10th tick
    np.testing.assert_allclose(column(chunks, "sim_time"), obs.time_s[ticks] * 1e9, atol=1.0)
    np.testing.assert_array_equal(column(chunks, "Scalars:scalars").reshape(-1, 2)[:, 1], obs.column("ball.vx")[ticks])


def test_scene(written: tuple[Path, int, TrialLog]) -> None:
    path, _, log = written
    by_entity, _ = read_rrd(path)
    assert "ViewCoordinates:xyz" in static_columns(by_entity["world"])
    assert "Ellipsoids3D:half_sizes" in static_columns(by_entity["world/spheres"])
    assert "Boxes3D:half_sizes" in static_columns(by_entity["world/boxes"])
    (static,) = [c for c in by_entity["world/boxes"] if c.is_static]
    labels = static.to_record_batch().column("Boxes3D:labels").flatten().to_pylist()
    assert labels == ["box_a", "box_b"]  # one instance per body, in geometry order

    poses = log.channels["truth_poses"]
    chunks = by_entity["world/boxes"]
    ticks = column(chunks, "tick")
    cols = [poses.fields.index(f) for f in _pose_fields("box_a")]
    expected = poses.values[np.ix_(ticks, cols)]
    centers = column(chunks, "Boxes3D:centers").reshape(len(ticks), 2, 3)[:, 0]
    quaternion = column(chunks, "Boxes3D:quaternions").reshape(len(ticks), 2, 4)[:, 0]
    # Rerun stores centres and quaternions as float32.
    np.testing.assert_allclose(centers, expected[:, :3], atol=1e-6)
    np.testing.assert_allclose(quaternion, expected[:, 3:], atol=1e-6)


def test_events_and_meta(written: tuple[Path, int, TrialLog]) -> None:
    by_entity, _ = read_rrd(written[0])
    events = by_entity["events"]
    assert temporal_rows(events) == 3
    texts = [t for c in events for t in c.to_record_batch().column("TextLog:text").flatten().to_pylist()]
    assert texts[0].startswith("phase") and '"name":"approach"' in texts[0]
    assert texts[2] == "outcome"
    np.testing.assert_array_equal(column(events, "tick"), [0, 500, 800])

    (meta,) = by_entity["meta"]
    assert meta.is_static
    text = meta.to_record_batch().column("TextDocument:text").flatten().to_pylist()[0]
    assert TRIAL_ID in text and "success" in text and "caught at t=0.8 s" in text and "gain" in text


def test_max_rate_limits_samples(tmp_path: Path) -> None:
    log = make_log()
    duration = DURATION_S - 1 / RATE_HZ
    rows = {}
    for rate in (10.0, 100.0, 333.0, math.inf):
        path = tmp_path / f"r{rate}.rrd"
        write_rrd(path, log, max_rate_hz=rate)
        by_entity, _ = read_rrd(path)
        rows[rate] = temporal_rows(by_entity["plots/obs/ball"])
        assert temporal_rows(by_entity["world/spheres"]) == rows[rate]
    assert rows[10.0] <= max_rows(10.0, duration)
    assert rows[100.0] <= max_rows(100.0, duration)
    assert rows[333.0] <= max_rows(333.0, duration)
    assert rows[10.0] < rows[100.0] < rows[333.0] < rows[math.inf] == len(log.channels["obs"])
    with pytest.raises(ValueError):
        write_rrd(tmp_path / "bad.rrd", log, max_rate_hz=0.0)
    assert not (tmp_path / "bad.rrd").exists()


def test_no_pose_channel_no_scene(tmp_path: Path) -> None:
    path = tmp_path / "noscene.rrd"
    write_rrd(path, make_log(with_poses=False))
    by_entity, _ = read_rrd(path)
    assert not any(e == "world" or e.startswith("world/") for e in by_entity)
    assert "plots/obs/ball" in by_entity


def test_overwrite_replaces_file(tmp_path: Path) -> None:
    path = tmp_path / "t.rrd"
    path.write_bytes(b"old")
    nbytes = write_rrd(str(path), make_log(), max_rate_hz=20.0)
    assert path.stat().st_size == nbytes > 3
    assert [p.name for p in tmp_path.iterdir()] == ["t.rrd"]


def test_downsample_indices() -> None:
    t = np.arange(1000) / 1000.0
    idx = downsample_indices(t, 100.0)
    assert idx[0] == 0 and idx[-1] == 999
    np.testing.assert_array_equal(idx[:-1], np.arange(0, 1000, 10))
    # Irregular sampling: at most one sample per 1/rate window, plus the last one.
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0.0, 2.0, 5000))
    idx = downsample_indices(t, 50.0)
    assert len(idx) <= 50.0 * (t[-1] - t[0]) + 2
    assert idx[0] == 0 and idx[-1] == len(t) - 1
    assert np.all(np.diff(np.floor((t[idx[:-1]] - t[0]) * 50.0 + 1e-6)) >= 1)
    # Short series and no limit are kept whole.
    np.testing.assert_array_equal(downsample_indices(np.array([0.0, 0.0001]), 1.0), [0, 1])
    np.testing.assert_array_equal(downsample_indices(t, math.inf), np.arange(len(t)))


def test_no_native_leak_across_trials(tmp_path: Path) -> None:
    """Each call frees its streams: a worker writing many trials must not pile up threads."""
    log = make_log()
    path = tmp_path / "t.rrd"
    write_rrd(path, log, max_rate_hz=20.0)
    threads = threading.active_count()
    native = len(os.listdir("/proc/self/task")) if os.path.isdir("/proc/self/task") else None
    for _ in range(10):
        write_rrd(path, log, max_rate_hz=20.0)
    assert threading.active_count() == threads
    if native is not None:
        # rerun-sdk 0.41 without the cleanup in write_rrd: +4 OS threads per call.
        assert len(os.listdir("/proc/self/task")) <= native + 1


def _write_in_child(path: str) -> int:
    return write_rrd(path, make_log(), max_rate_hz=50.0)


@pytest.mark.slow
def test_write_in_spawned_worker(tmp_path: Path) -> None:
    """Workers are started with spawn/forkserver: the explicit stream must work there too."""
    path = tmp_path / "child.rrd"
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        nbytes = pool.apply(_write_in_child, (str(path),))
    assert path.stat().st_size == nbytes > 0
    by_entity, _ = read_rrd(path)
    assert temporal_rows(by_entity["plots/cmd/u0"]) <= max_rows(50.0, DURATION_S)


def test_failure_leaves_no_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import scooplab.log.rerun_io as rerun_io

    def boom(meta: dict) -> str:
        raise RuntimeError("boom")

    monkeypatch.setattr(rerun_io, "_meta_markdown", boom)
    with pytest.raises(RuntimeError, match="boom"):
        write_rrd(tmp_path / "t.rrd", make_log())
    assert list(tmp_path.iterdir()) == []


def test_awkward_names(tmp_path: Path) -> None:
    """Names with spaces, slashes and dots become escaped entity paths; body names are never split."""
    n = 50
    tick = np.arange(n, dtype=np.int64)
    time_s = tick / 100.0
    poses = Channel(
        fields=tuple(_pose_fields("arm.link 1")),
        tick=tick,
        time_s=time_s,
        values=np.tile([0.0, 0, 0, 0, 0, 0, 1], (n, 1)),
    )
    ch = Channel(fields=("f x", "a/b.c"), tick=tick, time_s=time_s, values=np.zeros((n, 2)))
    log = TrialLog(
        meta={"trial_id": "odd"},
        channels={"my chan": ch, "truth_poses": poses},
        geometry=[Body("arm.link 1", "cylinder", (0.02, 0.3))],
    )
    path = tmp_path / "odd.rrd"
    write_rrd(path, log)
    by_entity, _ = read_rrd(path)
    assert {"world/cylinders", "plots/my\\ chan/f\\ x", "plots/my\\ chan/a\\/b"} <= set(by_entity)
    assert "Cylinders3D:radii" in static_columns(by_entity["world/cylinders"])
    assert temporal_rows(by_entity["world/cylinders"]) == n
