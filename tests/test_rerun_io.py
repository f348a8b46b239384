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
    """A ball (sphere) and two boxes with poses, two scalar channels at 1 kHz (one with a set point of the
    other's gripper.width), three events."""
    n = int(DURATION_S * RATE_HZ)
    tick = np.arange(n, dtype=np.int64)
    time_s = tick / RATE_HZ
    obs = Channel(
        fields=("t", "ball.x", "ball.y", "ball.vx", "gripper.width"),
        tick=tick,
        time_s=time_s,
        values=np.stack([time_s, np.sin(time_s), 1 + np.cos(time_s), np.cos(time_s), 0.05 + 0.0 * time_s], axis=1),
        units=("s", "m", "m", "m/s", "m"),
    )
    cmd = Channel(
        fields=("u0", "u1", "gripper.width_target"),
        tick=tick,
        time_s=time_s,
        values=np.stack([2 * time_s, -time_s, 0.04 + 0.0 * time_s], axis=1),
    )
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


def series_names(by_entity: dict[str, list]) -> dict[str, list[str]]:
    """{plot entity: its series names} from the static SeriesLines of every entity under plots/."""
    out = {}
    for entity, chunks in by_entity.items():
        if entity.startswith("plots/"):
            (static,) = [c for c in chunks if c.is_static]
            out[entity] = static.to_record_batch().column("SeriesLines:names").flatten().to_pylist()
    return out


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


def blueprint_views(path: Path) -> tuple[dict[str, tuple[str, str, str, tuple[str, ...]]], dict[str, list[str]]]:
    """The default blueprint's views {view entity: (kind, origin, name, contents)} and named containers
    {name: [child entities]}."""
    reader = rr.chunk.RrdReader(path)
    (blueprint,) = reader.blueprints()
    views: dict[str, dict[str, object]] = defaultdict(dict)
    containers = {}
    for chunk in reader.stream(store=blueprint).collect().stream():
        batch = chunk.to_record_batch()
        names = batch.schema.names
        entity = chunk.entity_path.lstrip("/")
        if "ViewBlueprint:class_identifier" in names:
            view = views[entity]
            view["kind"] = batch.column("ViewBlueprint:class_identifier").flatten().to_pylist()[0]
            view["origin"] = batch.column("ViewBlueprint:space_origin").flatten().to_pylist()[0]
            view["name"] = batch.column("ViewBlueprint:display_name").flatten().to_pylist()[0]
        if "ViewContents:query" in names:  # logged under <view entity>/ViewContents
            queries = batch.column("ViewContents:query").flatten().to_pylist()
            views[entity.rsplit("/", 1)[0]]["contents"] = tuple(queries)
        if "ContainerBlueprint:display_name" in names:
            name = batch.column("ContainerBlueprint:display_name").flatten().to_pylist()[0]
            containers[name] = batch.column("ContainerBlueprint:contents").flatten().to_pylist()
    out = {e: (v["kind"], v["origin"], v["name"], v.get("contents", ())) for e, v in views.items()}
    return out, containers


def test_blueprint_views(written: tuple[Path, int, TrialLog]) -> None:
    """The embedded default blueprint: a 3D view of world, one time series per field group, events, meta.

    The set point (cmd gripper.width_target) is drawn in the view of what it sets (obs gripper.width).
    """
    views, containers = blueprint_views(written[0])
    assert sorted((kind, origin, name) for kind, origin, name, _ in views.values()) == sorted(
        [
            ("3D", "world", "scene"),
            ("TimeSeries", "plots/obs/ball", "ball [m]"),  # one unit in the view: in its title
            ("TimeSeries", "plots/obs/ball.v", "ball.v [m/s]"),
            ("TimeSeries", "plots", "gripper"),
            ("TimeSeries", "plots/cmd/u0", "u0"),
            ("TimeSeries", "plots/cmd/u1", "u1"),
            ("TextLog", "events", "events"),
            ("TextDocument", "meta", "meta"),
        ]
    )
    (paired,) = [v for v in views.values() if v[1] == "plots"]
    assert paired[3] == ("/plots/obs/gripper", "/plots/cmd/gripper")
    assert all(v[3] == ("$origin/**",) for v in views.values() if v[1] != "plots")
    # one tab (a grid of views) per channel; cmd shows its two own groups, its set point is in obs
    assert set(containers) == {"plots", "obs", "cmd"}
    assert len(containers["plots"]) == 2
    assert len(containers["obs"]) == 3 and len(containers["cmd"]) == 2


def test_entity_paths(written: tuple[Path, int, TrialLog]) -> None:
    by_entity, _ = read_rrd(written[0])
    expected = {
        "world",
        "world/spheres",
        "world/boxes",
        "plots/obs/ball",
        "plots/obs/ball.v",
        "plots/obs/gripper",
        "plots/cmd/u0",
        "plots/cmd/u1",
        "plots/cmd/gripper",
        "events",
        "meta",
    }
    assert expected <= set(by_entity)
    # The pose channel draws the scene; it is not plotted. Nor is obs "t", the sim_time timeline itself.
    assert not any(e.startswith("plots/truth_poses") for e in by_entity)
    assert "plots/obs/t" not in by_entity
    assert series_names(by_entity) == {
        "plots/obs/ball": ["ball.x", "ball.y"],
        "plots/obs/ball.v": ["ball.vx"],
        "plots/obs/gripper": ["gripper.width [m]"],  # its set point has no unit: the units go in the names
        "plots/cmd/u0": ["u0"],
        "plots/cmd/u1": ["u1"],
        "plots/cmd/gripper": ["gripper.width_target"],
    }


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
    chunks = by_entity["plots/cmd/u0"]
    ticks = column(chunks, "tick")
    assert ticks[0] == obs.tick[0] and ticks[-1] == obs.tick[-1]
    np.testing.assert_array_equal(np.diff(ticks)[:-1], 10)  # 1 kHz -> 100 Hz: every 10th tick
    np.testing.assert_allclose(column(chunks, "sim_time"), obs.time_s[ticks] * 1e9, atol=1.0)
    np.testing.assert_array_equal(column(chunks, "Scalars:scalars"), log.channels["cmd"].column("u0")[ticks])
    # a multi-series entity: one row of all its series per kept sample, in field order
    chunks = by_entity["plots/obs/ball"]  # ball.x, ball.y
    np.testing.assert_array_equal(column(chunks, "tick"), ticks)
    np.testing.assert_array_equal(column(chunks, "Scalars:scalars").reshape(-1, 2)[:, 1], obs.column("ball.y")[ticks])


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
    assert texts[0].startswith("phase") and 'name=approach' in texts[0]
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


# --- field groups, set points ---------------------------------------------------------------------------


def named_groups(fields: list[str]) -> dict[str, list[str]]:
    from scooplab.log.rerun_io import _field_groups

    return {g: [fields[j] for j in cols] for g, cols in _field_groups(fields).items()}


def test_field_groups_follow_the_name_structure() -> None:
    """Indexed fields, vector components by stem, per-record quantities across records, plain families."""
    fields = ["t", "q[0]", "q[1]", "ball.x", "ball.y", "ball.vx", "ball.vy", "obj.qx", "obj.qw", "gripper.width"]
    fields += ["L0.pos", "L0.vel", "L1.pos", "L1.vel", "arm.vx", "arm.acc", "obj_table", "obj_force", "broken"]
    fields += ["ball_est.x", "index.max", "tip.vel_x", "_x"]
    assert named_groups(fields) == {
        "t": ["t"],
        "q": ["q[0]", "q[1]"],
        "ball": ["ball.x", "ball.y"],
        "ball.v": ["ball.vx", "ball.vy"],
        "obj.q": ["obj.qx", "obj.qw"],
        "gripper": ["gripper.width"],
        "pos": ["L0.pos", "L1.pos"],  # the same quantities on two records: one plot per quantity
        "vel": ["L0.vel", "L1.vel"],
        "arm.v": ["arm.vx"],
        "arm": ["arm.acc"],
        "obj_*": ["obj_table", "obj_force"],
        "broken": ["broken"],
        "ball_est": ["ball_est.x"],
        "index": ["index.max"],  # "max" is not a component (at most one letter before the axis)
        "tip.vel": ["tip.vel_x"],
        "_x": ["_x"],
    }
    # records with different quantities stay by record; a lone plain word is not a family
    assert named_groups(["a.pos", "a.vel", "b.pos", "c_d", "e_f"]) == {
        "a": ["a.pos", "a.vel"],
        "b": ["b.pos"],
        "c_d": ["c_d"],
        "e_f": ["e_f"],
    }


def test_setpoint_names() -> None:
    from scooplab.log.rerun_io import _setpoint_of

    assert _setpoint_of("L0.input_pos") == "L0.pos"
    assert _setpoint_of("lift_z_target") == "lift_z"
    assert _setpoint_of("q_target[3]") == "q[3]"
    assert _setpoint_of("a.b.desired_c") == "a.b.c"
    for name in ("L0.pos_gain", "phase", "_target", "input_", "u0"):
        assert _setpoint_of(name) is None, name


def test_setpoint_groups_pair_only_whole_groups(tmp_path: Path) -> None:
    """A group goes into another's view only when all its fields set fields of that one group."""
    from scooplab.log.rerun_io import _plot_plan

    n = 10
    tick = np.arange(n, dtype=np.int64)

    def ch(*fields: str) -> Channel:
        return Channel(fields=fields, tick=tick, time_s=tick * 0.01, values=np.ones((n, len(fields))))

    plan = _plot_plan(
        {
            "obs": ch("A.pos", "B.pos", "lift_z", "carriage_y"),
            "cmd": ch("A.input_pos", "B.input_pos", "lift_z_target", "x.input_pos", "x.input_u", "carriage_y_target"),
        }
    )
    by = {(p.channel, p.group): p for p in plan}
    assert [(s.channel, s.group) for s in by[("obs", "pos")].setpoints] == [("cmd", "input_pos")]
    assert [(s.channel, s.group) for s in by[("obs", "lift_z")].setpoints] == [("cmd", "lift_z_target")]
    assert [(s.channel, s.group) for s in by[("obs", "carriage_y")].setpoints] == [("cmd", "carriage_y_target")]
    # record x (its own quantities, so its own group) sets nothing that exists: it stays on its own
    assert by[("cmd", "x")].setpoint_of is None
    # one group of set points for fields of two different groups is not paired
    plan = _plot_plan({"obs": ch("A.pos", "B.pos", "B.vel", "A.vel"), "cmd": ch("mix.target_pos", "mix.target_u")})
    assert all(p.setpoint_of is None and not p.setpoints for p in plan)


# --- a paper A (ddh_scoop) trial ---------------------------------------------------------------------------

DDH_PROTOCOL = """
[protocol]
name = "rerun-ddh"
paper = "A"
scene = "ddh_scoop"
seed = 7
description = "one scoop of a go stone (a lens: cylinders) against a wall, for the Rerun recording"

[physics]
timestep_s = 0.00025  # the hand's sampled velocity loop needs it (tests/test_ddh_scoop.py)
control_timestep_s = 0.002

[[conditions]]
controller = "scooping"
object = "go_stone"
object_length_mm = 23.0
object_thickness_mm = 6.0
finger_prescoop_position = 0.8
support_wall = "far"

[outcome]
criterion = "held_at_lift_end"
hold_s = 0.2
"""

DDH_PARTS = ("prox{}0", "prox{}1", "distal{}0", "distal{}1", "tip{}", "edge{}", "face{}", "body{}", "bevel{}")
DDH_LINKS = ["palm", *(part.format(s) for s in "LR" for part in DDH_PARTS)]

# plot entity -> series, for the scene's channels (scooplab/experiments/scooping/ddh_scoop.py, controllers/scooping.py)
DDH_PLOTS = {
    "plots/obs/pos": ["L0.pos", "L1.pos", "R0.pos", "R1.pos"],
    "plots/obs/vel": ["L0.vel", "L1.vel", "R0.vel", "R1.vel"],
    "plots/obs/tcp": ["tcp.x", "tcp.y", "tcp.z"],
    "plots/obs/tcp.v": ["tcp.vx", "tcp.vy", "tcp.vz"],
    "plots/cmd/input_pos": ["L0.input_pos", "L1.input_pos", "R0.input_pos", "R1.input_pos"],
    "plots/cmd/pos_gain": ["L0.pos_gain", "L1.pos_gain", "R0.pos_gain", "R1.pos_gain"],
    "plots/cmd/vel_gain": ["L0.vel_gain", "L1.vel_gain", "R0.vel_gain", "R1.vel_gain"],
    "plots/cmd/bandwidth": ["L0.bandwidth", "L1.bandwidth", "R0.bandwidth", "R1.bandwidth"],
    "plots/cmd/armed": ["L0.armed", "L1.armed", "R0.armed", "R1.armed"],
    "plots/cmd/arm.v": ["arm.vx", "arm.vy", "arm.vz"],
    "plots/cmd/arm": ["arm.acc"],
    "plots/cmd/phase": ["phase"],
    "plots/truth/obj": ["obj.x", "obj.y", "obj.z"],
    "plots/truth/obj.q": ["obj.qx", "obj.qy", "obj.qz", "obj.qw"],
    "plots/truth/obj.v": ["obj.vx", "obj.vy", "obj.vz"],
    "plots/truth/obj_\\*": ["obj_table", "obj_finger", "obj_thumb", "obj_between", "obj_pinched", "obj_force [N]"],
    "plots/truth/broken": ["broken"],
    "plots/truth/tipL": ["tipL.x", "tipL.z"],
    "plots/truth/tipR": ["tipR.x", "tipR.z"],
    "plots/truth/axis_errors": ["axis_errors"],
    "plots/truth/loop_err": ["loop_err"],
    "plots/truth/reach_gap": ["reach_gap"],
}


@pytest.fixture(scope="module")
def ddh_files(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, TrialLog, Path]:
    """One short paper A trial run in-process (~0.6 s); its .rrd as the runner writes it (from the log, at the
    runner's rate) and as `scooplab replay --rrd` does (from the trial's MCAP file)."""
    from scooplab.log.mcap_io import read_trial, write_trial
    from scooplab.protocol import loads
    from scooplab.runner.pool import RERUN_RATE_HZ
    from scooplab.runner.trial import run_trial

    protocol = loads(DDH_PROTOCOL.encode())
    log = run_trial(protocol, protocol.trials()[0])
    assert log.meta["outcome"] in ("success", "failure"), log.meta["reason"]
    assert log.meta["scene"] == "ddh_scoop"
    out = tmp_path_factory.mktemp("ddh")
    write_rrd(out / "ddh.rrd", log, max_rate_hz=RERUN_RATE_HZ)
    write_trial(out / "ddh.mcap", log)
    write_rrd(out / "replayed.rrd", read_trial(out / "ddh.mcap"), max_rate_hz=RERUN_RATE_HZ)
    return out / "ddh.rrd", log, out / "replayed.rrd"


@pytest.fixture(scope="module")
def ddh_trial(ddh_files: tuple[Path, TrialLog, Path]) -> tuple[Path, TrialLog]:
    return ddh_files[0], ddh_files[1]


def verify_rrd(*paths: Path) -> None:
    """The viewer's own check (as tests/test_e2e.py does for a run's recordings)."""
    import subprocess
    import sys

    r = subprocess.run(
        [sys.executable, "-m", "rerun", "rrd", "verify", *map(str, paths)], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "verified without error" in r.stdout + r.stderr


def test_ddh_rrd_verifies(ddh_files: tuple[Path, TrialLog, Path], tmp_path: Path) -> None:
    verify_rrd(ddh_files[0], ddh_files[2])
    # and the verifier does reject a broken file (a cut one has no footer), so the check above means something
    bad = tmp_path / "cut.rrd"
    bad.write_bytes(ddh_files[0].read_bytes()[:5000])
    with pytest.raises(AssertionError):
        verify_rrd(bad)


def test_ddh_scene(ddh_trial: tuple[Path, TrialLog]) -> None:
    """Table, object (a lens: a cylinder), wall and every drawn hand link, posed over time from truth_poses."""
    path, log = ddh_trial
    by_entity, _ = read_rrd(path)
    labels = {}
    for entity, prefix in (("world/boxes", "Boxes3D"), ("world/cylinders", "Cylinders3D")):
        (static,) = [c for c in by_entity[entity] if c.is_static]
        labels[entity] = static.to_record_batch().column(f"{prefix}:labels").flatten().to_pylist()
    assert labels["world/cylinders"] == ["object"]
    assert labels["world/boxes"] == ["table", "wall", *DDH_LINKS]
    assert not any(e == "world/spheres" for e in by_entity)

    poses = log.channels["truth_poses"]
    chunks = by_entity["world/boxes"]
    ticks = column(chunks, "tick")
    assert ticks[0] == 0 and ticks[-1] == poses.tick[-1] and len(ticks) > 50
    rows = np.searchsorted(poses.tick, ticks)
    n = len(labels["world/boxes"])
    centers = column(chunks, "Boxes3D:centers").reshape(len(ticks), n, 3)
    quats = column(chunks, "Boxes3D:quaternions").reshape(len(ticks), n, 4)
    for k, name in enumerate(labels["world/boxes"]):
        cols = [poses.fields.index(f) for f in _pose_fields(name)]
        np.testing.assert_allclose(centers[:, k], poses.values[np.ix_(rows, cols[:3])], atol=1e-6, err_msg=name)
        np.testing.assert_allclose(quats[:, k], poses.values[np.ix_(rows, cols[3:])], atol=1e-6, err_msg=name)
    # the hand moves (slam, scoop, lift); the table does not; the hand stays above the table top
    tip = labels["world/boxes"].index("tipL")
    assert np.ptp(centers[:, tip, 2]) > 0.05
    assert np.ptp(centers[:, 0], axis=0).max() == 0.0
    assert centers[:, 2:, 2].min() > 0.0
    obj = column(by_entity["world/cylinders"], "Cylinders3D:centers").reshape(len(ticks), 3)
    cols = [poses.fields.index(f"object.p{a}") for a in "xyz"]
    np.testing.assert_allclose(obj, poses.values[np.ix_(rows, cols)], atol=1e-6)


def test_ddh_plots(ddh_trial: tuple[Path, TrialLog]) -> None:
    """Every field but the plant's clock plotted once, grouped per quantity / record / family."""
    path, log = ddh_trial
    by_entity, _ = read_rrd(path)
    assert series_names(by_entity) == DDH_PLOTS
    plotted = sorted(f.split(" [")[0] for names in DDH_PLOTS.values() for f in names)
    assert plotted == sorted(f for c in ("obs", "cmd", "truth") for f in log.channels[c].fields if f != "t")
    # values: the object's height and the set points, at the kept ticks
    truth, cmd = log.channels["truth"], log.channels["cmd"]
    chunks = by_entity["plots/truth/obj"]
    ticks = column(chunks, "tick")
    np.testing.assert_array_equal(column(chunks, "Scalars:scalars").reshape(-1, 3)[:, 2], truth.column("obj.z")[ticks])
    chunks = by_entity["plots/cmd/input_pos"]
    np.testing.assert_array_equal(column(chunks, "tick"), ticks)
    np.testing.assert_array_equal(
        column(chunks, "Scalars:scalars").reshape(-1, 4),
        cmd.values[np.ix_(ticks, [cmd.fields.index(f"{a}.input_pos") for a in ("L0", "L1", "R0", "R1")])],
    )
    # the contact flags show the scoop: the stone lies on the table (from the first physics step on), and
    # when it is held at the end it is off the table, pinched, and higher up
    flags = column(by_entity["plots/truth/obj_\\*"], "Scalars:scalars").reshape(-1, 6)
    assert flags[1:10, 0].min() == 1.0
    if log.meta["outcome"] == "success":
        assert flags[-1, 0] == 0.0 and flags[-1, 4] == 1.0
        assert truth.column("obj.z")[-1] > truth.column("obj.z")[0] + 0.05


def test_ddh_blueprint(ddh_trial: tuple[Path, TrialLog]) -> None:
    """One view per plot group, the motor set points in the motor positions' view, one tab per channel."""
    views, containers = blueprint_views(ddh_trial[0])
    series = {v[1]: v for v in views.values() if v[0] == "TimeSeries"}
    (paired,) = [v for v in views.values() if v[1] == "plots"]
    assert paired[2] == "pos [turns]"
    assert paired[3] == ("/plots/obs/pos", "/plots/cmd/input_pos")
    assert set(series) == (set(DDH_PLOTS) - {"plots/obs/pos", "plots/cmd/input_pos"}) | {"plots"}
    assert {(v[0], v[1]) for v in views.values() if v[0] != "TimeSeries"} == {
        ("3D", "world"),
        ("TextLog", "events"),
        ("TextDocument", "meta"),
    }
    assert set(containers) == {"plots", "obs", "cmd", "truth"}
    # cmd: input_pos, pos_gain, vel_gain, bandwidth, armed, the arm, the phase
    # truth: obj, obj.q, obj.v, obj_*, broken, tipL, tipR, axis_errors, loop_err, reach_gap
    assert [len(containers[c]) for c in ("obs", "cmd", "truth")] == [4, 7, 10]


def test_ddh_rrd_from_the_mcap_is_the_same(ddh_files: tuple[Path, TrialLog, Path]) -> None:
    """`scooplab replay --rrd` draws the trial from its MCAP file: same entities, series and rows
    (verified in `test_ddh_rrd_verifies`)."""
    path, _, again = ddh_files
    first, _ = read_rrd(path)
    second, _ = read_rrd(again)
    assert set(first) == set(second)
    assert series_names(first) == series_names(second)
    for entity in ("world/boxes", "world/cylinders", "plots/obs/pos", "plots/truth/obj_\\*", "events"):
        assert temporal_rows(first[entity]) == temporal_rows(second[entity]) > 0
    assert blueprint_views(path)[1].keys() == blueprint_views(again)[1].keys()
