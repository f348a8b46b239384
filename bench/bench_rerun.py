"""Time and size of the per-trial Rerun recording, `send_columns` against a per-step `log` loop.

Not a test: run ``python bench/bench_rerun.py [--reps N] [--max-rate-hz HZ]``. It builds a realistic
synthetic trial (2 s at a 1 kHz control rate; channels obs 30 fields, cmd 10, truth 20, truth_poses
15 bodies x 7) and prints, per trial:

* the fixed cost of a RecordingStream with a file sink and nothing logged (create + save + close);
* `scooplab.log.rerun_io.write_rrd` (bulk, column-wise);
* the same recording content written with one ``set_time`` + ``log`` per entity and kept sample,
  the naive way, as a baseline (same downsampled rows, same entity paths).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import rerun as rr

from scooplab.log import rerun_layout
from scooplab.log.rerun_io import (
    POSE_CHANNEL,
    _drop_orphaned_streams,
    _meta_markdown,
    _plot_plan,
    _primitives,
    _save_with_blueprint,
    downsample_indices,
    write_rrd,
)
from scooplab.log.trial_log import Body, Channel, Event, TrialLog

sys.path.insert(0, str(Path(__file__).resolve().parent))
from load_guard import add_force_option, check_idle  # noqa: E402


def synthetic_trial(
    duration_s: float = 2.0, rate_hz: float = 1000.0, n_bodies: int = 15, seed: int = 0
) -> TrialLog:
    """A trial shaped like a real one: obs 30, cmd 10, truth 20 fields and 15 posed bodies."""
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * rate_hz))
    tick = np.arange(n, dtype=np.int64)
    time_s = tick / rate_hz

    def channel(prefix: str, n_fields: int) -> Channel:
        fields = tuple(f"{prefix}{k // 3}.{'xyz'[k % 3]}" for k in range(n_fields))
        # Smooth signals plus noise, like sensor data (noise defeats any compression, as real data does).
        phase = rng.uniform(0, 2 * np.pi, n_fields)
        values = np.sin(2 * np.pi * 1.5 * time_s[:, None] + phase) + 0.01 * rng.standard_normal((n, n_fields))
        return Channel(fields=fields, tick=tick, time_s=time_s, values=values)

    bodies = []
    pose_fields: list[str] = []
    pose_cols = []
    shapes = ("sphere", "box", "cylinder")
    for b in range(n_bodies):
        shape = shapes[b % 3]
        size = {"sphere": (0.03,), "box": (0.1, 0.05, 0.02), "cylinder": (0.02, 0.2)}[shape]
        name = f"body{b}"
        bodies.append(Body(name=name, shape=shape, size=size, rgba=(0.2, 0.4, 0.8, 1.0)))
        pose_fields += [f"{name}.{s}" for s in ("px", "py", "pz", "qx", "qy", "qz", "qw")]
        pos = np.stack(
            [0.1 * b + 0.05 * np.sin(time_s), 0.05 * np.cos(time_s), 0.5 - 0.3 * time_s**2], axis=1
        )
        half = 0.5 * time_s * (b + 1)
        quat = np.stack([np.zeros(n), np.zeros(n), np.sin(half), np.cos(half)], axis=1)
        pose_cols.append(np.concatenate([pos, quat], axis=1))
    poses = Channel(fields=tuple(pose_fields), tick=tick, time_s=time_s, values=np.concatenate(pose_cols, 1))

    events = [
        Event(tick=0, time_s=0.0, kind="phase", detail={"name": "approach"}),
        Event(tick=n // 2, time_s=float(time_s[n // 2]), kind="contact", detail={"body": "body0", "f": 3.2}),
        Event(tick=n - 1, time_s=float(time_s[-1]), kind="outcome", detail={"outcome": "success"}),
    ]
    meta = {
        "trial_id": "bench-0001",
        "protocol_name": "bench",
        "paper": "none",
        "outcome": "success",
        "reason": "caught",
        "params": {"gain": 1.5, "delay_s": 0.02},
        "condition": {"speed": "fast"},
        "control_timestep_s": 1.0 / rate_hz,
    }
    return TrialLog(
        meta=meta,
        channels={
            "obs": channel("o", 30),
            "cmd": channel("c", 10),
            "truth": channel("t", 20),
            POSE_CHANNEL: poses,
        },
        events=events,
        geometry=bodies,
    )


def fixed_cost(path: Path, *, blueprint: bool = False) -> None:
    """A stream with a file sink and nothing logged: the floor under any per-trial recording.

    With `blueprint`, the default blueprint of the synthetic trial is embedded, as `write_rrd` does.
    """
    rec = rr.RecordingStream(application_id="scooplab", recording_id="empty")
    if blueprint:
        channels = {k: c for k, c in synthetic_trial().channels.items() if k != POSE_CHANNEL}
        _save_with_blueprint(rec, path, rerun_layout.blueprint(True, _plot_plan(channels), channels))
    else:
        rec.save(path)
    rec.flush()
    rec.disconnect()
    del rec
    _drop_orphaned_streams()  # as write_rrd does, so that repeated calls measure the same thing


def write_rrd_per_step(path: Path, log: TrialLog, max_rate_hz: float) -> int:
    """Baseline: the same content as `write_rrd` (no blueprint), one `log` call per entity and kept row."""
    rec = rr.RecordingStream(application_id="scooplab", recording_id=log.trial_id)
    rec.set_log_time_enabled(False)
    rec.save(path)
    poses = log.channels[POSE_CHANNEL]
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    col = {f: j for j, f in enumerate(poses.fields)}
    for body in log.geometry:
        rec.log(f"world/{body.name}", _primitives(body.shape, [body]), static=True)
    idx = downsample_indices(poses.time_s, max_rate_hz)
    for i in idx:
        rec.set_time("sim_time", duration=float(poses.time_s[i]))
        rec.set_time("tick", sequence=int(poses.tick[i]))
        for body in log.geometry:
            p = [poses.values[i, col[f"{body.name}.{s}"]] for s in ("px", "py", "pz", "qx", "qy", "qz", "qw")]
            rec.log(f"world/{body.name}", rr.Transform3D(translation=p[:3], quaternion=p[3:]))
    for name, ch in log.channels.items():
        if name == POSE_CHANNEL:
            continue
        paths = [f"plots/{name}/{f.replace('.', '/')}" for f in ch.fields]
        for i in downsample_indices(ch.time_s, max_rate_hz):
            rec.set_time("sim_time", duration=float(ch.time_s[i]))
            rec.set_time("tick", sequence=int(ch.tick[i]))
            for j, p in enumerate(paths):
                rec.log(p, rr.Scalars(ch.values[i, j]))
    for e in log.events:
        rec.set_time("sim_time", duration=e.time_s)
        rec.set_time("tick", sequence=e.tick)
        rec.log("events", rr.TextLog(e.kind))
    rec.log("meta", rr.TextDocument(_meta_markdown(log.meta), media_type=rr.MediaType.MARKDOWN), static=True)
    rec.flush()
    rec.disconnect()
    del rec
    _drop_orphaned_streams()
    return path.stat().st_size


def _timed(fn, reps: int) -> tuple[float, object]:
    """Median wall time of `reps` calls (after one warm-up) and the last result."""
    result = fn()
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=20)
    ap.add_argument("--max-rate-hz", type=float, default=100.0)
    add_force_option(ap)
    args = ap.parse_args()
    check_idle(args.force)

    t0 = time.perf_counter()
    log = synthetic_trial()
    build_s = time.perf_counter() - t0
    n_fields = sum(len(c.fields) for c in log.channels.values())
    print(
        f"trial: 2 s at 1 kHz, {n_fields} float fields in {len(log.channels)} channels, "
        f"{len(log.geometry)} bodies, max_rate_hz={args.max_rate_hz:g} (built in {build_s * 1e3:.0f} ms)"
    )

    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        # The first stream of a process starts rerun's runtime threads; report it apart.
        t0 = time.perf_counter()
        fixed_cost(d / "first.rrd")
        first_s = time.perf_counter() - t0
        fixed_s, _ = _timed(lambda: fixed_cost(d / "empty.rrd"), args.reps)
        empty_bytes = os.path.getsize(d / "empty.rrd")
        fixed_bp_s, _ = _timed(lambda: fixed_cost(d / "bp.rrd", blueprint=True), args.reps)
        bp_bytes = os.path.getsize(d / "bp.rrd")
        threads = len(os.listdir("/proc/self/task")) if os.path.isdir("/proc/self/task") else -1
        bulk_s, bulk_bytes = _timed(
            lambda: write_rrd(d / "bulk.rrd", log, max_rate_hz=args.max_rate_hz), args.reps
        )
        threads_after = len(os.listdir("/proc/self/task")) if os.path.isdir("/proc/self/task") else -1
        step_reps = max(1, args.reps // 10)
        step_s, step_bytes = _timed(
            lambda: write_rrd_per_step(d / "step.rrd", log, args.max_rate_hz), step_reps
        )
        full_s, full_bytes = _timed(lambda: write_rrd(d / "full.rrd", log, max_rate_hz=math.inf), step_reps)

    rows = [
        ("first stream in process", first_s, None, "one-off runtime start-up"),
        ("fixed: stream + save + close", fixed_s, empty_bytes, "nothing logged"),
        ("fixed, with blueprint", fixed_bp_s, bp_bytes, "nothing logged"),
        ("write_rrd (send_columns)", bulk_s, bulk_bytes, f"OS threads {threads} -> {threads_after}"),
        ("per-step rr.log loop", step_s, step_bytes, "same rows, no blueprint"),
        ("write_rrd, no downsampling", full_s, full_bytes, "all 1 kHz samples, for reference"),
    ]
    for label, secs, nbytes, note in rows:
        size = f"{nbytes:9d} B" if nbytes is not None else " " * 11
        print(f"{label:30s} {secs * 1e3:9.2f} ms/trial {size}  {note}")
    ratio = f"{step_s / bulk_s:9.1f} x time  {step_bytes / bulk_bytes:.2f} x bytes"
    print(f"{'ratio per-step / send_columns':30s} {ratio}")


if __name__ == "__main__":
    main()
