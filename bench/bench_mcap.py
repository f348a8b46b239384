"""Encode time and size of the per-trial MCAP file: the bulk numpy writer against the stock mcap Writer.

Not a test: run ``python bench/bench_mcap.py [--reps N] [--ticks N]``. It builds a synthetic trial of
3000 ticks (6 s at 500 Hz) on 4 channels of 30 float64 fields each (obs, cmd, truth and truth_poses,
the last posing 4 bodies), 6 events and one attachment, and prints (best of N, milliseconds):

* `encode_trial` (bulk) with the default zstd level 1, and with zstd 3 / -3 / lz4 / no compression
  (no compression = record building, chunking, indexes, CRCs and the /tf + /scene JSON); and the
  numpy cost proper, building the 12000 per-tick Message records alone;
* the same file content through the stock ``mcap.writer.Writer`` (zstd, 1 MiB chunks) with one
  ``add_message`` per message, payloads prepared in advance so that only the writer is timed;
* `write_trial` (encode + write + fsync + rename), bytes per simulated second;
* `read_meta`, `read_trial`, `check_trial` (deep, the default) and `check_trial(deep=False)`.
"""

from __future__ import annotations

import argparse
import io
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from scooplab.log import foxglove
from scooplab.log import mcap_io as mio
from scooplab.log.mcap_messages import cdr_messages
from scooplab.log.mcap_write import dumps
from scooplab.log.trial_log import POSE_SUFFIXES, Body, Channel, Event, TrialLog

sys.path.insert(0, str(Path(__file__).resolve().parent))
from load_guard import add_force_option, check_idle  # noqa: E402

RATE_HZ = 500.0


def synthetic_trial(n_ticks: int = 3000, n_fields: int = 30, seed: int = 0) -> TrialLog:
    """3 scalar channels of `n_fields` and a truth_poses channel (4 bodies x 7 + 2 fields)."""
    rng = np.random.default_rng(seed)
    tick = np.arange(n_ticks, dtype=np.int64)
    time_s = tick / RATE_HZ

    def smooth(n_cols: int) -> np.ndarray:
        # Smooth signals plus 1 % noise, like sensor data: the noise defeats compression as real data does.
        phase = rng.uniform(0, 2 * np.pi, n_cols)
        freq = rng.uniform(0.2, 3.0, n_cols)
        return np.sin(2 * np.pi * freq * time_s[:, None] + phase) + 0.01 * rng.standard_normal((n_ticks, n_cols))

    channels = {
        name: Channel(
            fields=tuple(f"{name}{k // 3}.{'xyz'[k % 3]}" for k in range(n_fields)),
            tick=tick,
            time_s=time_s,
            values=smooth(n_fields),
            units=("m",) * n_fields,
        )
        for name in ("obs", "cmd", "truth")
    }
    shapes = {"sphere": (0.03,), "box": (0.1, 0.05, 0.02), "cylinder": (0.02, 0.2)}
    bodies = [Body(f"body{b}", s, shapes[s]) for b, s in enumerate(("sphere", "box", "cylinder", "box"))]
    fields, cols = [], []
    for b, body in enumerate(bodies):
        fields += [f"{body.name}.{s}" for s in POSE_SUFFIXES]
        half = 0.5 * time_s * (b + 1)
        pos = np.stack([0.1 * b + 0.05 * np.sin(time_s), 0.05 * np.cos(time_s), 0.5 - 0.03 * time_s**2], axis=1)
        quat = np.stack([np.zeros(n_ticks), np.zeros(n_ticks), np.sin(half), np.cos(half)], axis=1)
        cols += [pos, quat]
    extra = n_fields - len(fields)
    fields += [f"contact.f[{k}]" for k in range(extra)]
    cols.append(smooth(extra))
    channels["truth_poses"] = Channel(tuple(fields), tick, time_s, np.concatenate(cols, axis=1))
    events = [
        Event(int(t), t / RATE_HZ, k, {"i": i})
        for i, (t, k) in enumerate(
            [
                (0, "start"),
                (250, "phase"),
                (900, "contact"),
                (1200, "grasp"),
                (2400, "lift"),
                (n_ticks - 1, "outcome"),
            ]
        )
    ]
    meta = {
        "trial_id": "bench-0001",
        "outcome": "success",
        "seed": seed,
        "control_timestep_s": 1 / RATE_HZ,
        "condition": {"speed_mps": 0.5},
        "params": {"k": [1.0, 2.0]},
    }
    return TrialLog(meta, channels, events, bodies, {"protocol.toml": b"[protocol]\nname = 'bench'\n" * 20})


def best_ms(fns: dict[str, Callable[[], object]], reps: int) -> dict[str, float]:
    """Best wall time of each function over `reps` rounds, ms.

    Round-robin (every function once per round) and best-of, not mean: on a shared machine the load
    changes from second to second, and interleaving exposes every variant to the same conditions.
    """
    for fn in fns.values():
        fn()
    best = dict.fromkeys(fns, float("inf"))
    for _ in range(reps):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t0)
    return {name: t * 1e3 for name, t in best.items()}


def stock_inputs(log: TrialLog) -> tuple[list, list[tuple[int, int, int, bytes]]]:
    """Schemas/channels and every (channel index, sequence, log_time, payload) message of `log`.

    Built from the bulk writer's own output so that both paths write the same messages.
    """
    with io.BytesIO(b"".join(mio.encode_trial(log, compression=""))) as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = [(summary.schemas[c.schema_id], c) for c in summary.channels.values()]
        index = {c.id: i for i, (_, c) in enumerate(channels)}
        msgs = [(index[c.id], m.sequence, m.log_time, m.data) for _, c, m in reader.iter_messages()]
    return channels, msgs


def stock_encode(log: TrialLog, channels: list, msgs: list) -> bytes:
    """The same file through mcap.writer.Writer, one add_message per message."""
    out = io.BytesIO()
    w = Writer(out, chunk_size=1 << 20, compression=CompressionType.ZSTD)
    w.start(library="stock")
    ids = []
    for schema, ch in channels:
        sid = w.register_schema(schema.name, schema.encoding, schema.data)
        ids.append(w.register_channel(ch.topic, ch.message_encoding, sid, ch.metadata))
    add = w.add_message
    for ci, seq, t, data in msgs:
        add(ids[ci], log_time=t, data=data, publish_time=t, sequence=seq)
    w.add_metadata(mio.TRIAL_METADATA, {k: dumps(v) for k, v in log.meta.items()})
    for name, data in log.attachments.items():
        w.add_attachment(0, 0, name, "application/toml", data)
    w.finish()
    return out.getvalue()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=15)
    ap.add_argument("--ticks", type=int, default=3000)
    add_force_option(ap)
    args = ap.parse_args()
    check_idle(args.force)
    log = synthetic_trial(args.ticks)
    duration_s = args.ticks / RATE_HZ
    n_msgs = sum(len(c) for c in log.channels.values())
    print(
        f"trial: {args.ticks} ticks ({duration_s:.1f} s) x {len(log.channels)} channels x 30 fields, "
        f"{len(log.events)} events, {len(log.geometry)} bodies; {n_msgs} per-tick messages"
    )

    variants = {
        "zstd 1 (default)": {},
        "zstd 3": {"level": 3},
        "zstd -3": {"level": -3},
        "lz4": {"compression": "lz4", "level": 0},
        "none": {"compression": ""},
    }
    sizes = {label: sum(len(p) for p in mio.encode_trial(log, **opts)) for label, opts in variants.items()}
    src = foxglove.pose_source(log)
    assert src is not None
    ch, posed = src
    rows = foxglove.downsample(ch.time_s)
    times = np.round(ch.time_s[rows] * 1e9).astype(np.uint64)
    channels, msgs = stock_inputs(log)
    stock_size = len(stock_encode(log, channels, msgs))
    fns: dict[str, Callable[[], object]] = {
        label: (lambda opts=opts: mio.encode_trial(log, **opts)) for label, opts in variants.items()
    }
    fns["tf"] = lambda: foxglove.tf_payloads(ch, posed, rows, times)
    per_tick = [
        (k + 1, c.tick, np.round(c.time_s * 1e9).astype(np.uint64), c.time_s, c.values)
        for k, c in enumerate(log.channels.values())
    ]
    fns["records"] = lambda: [cdr_messages(*args) for args in per_tick]
    ms = best_ms(fns, args.reps)
    stock_ms = best_ms({"stock": lambda: stock_encode(log, channels, msgs)}, max(3, args.reps // 3))["stock"]

    print("\nencode (bytes in memory), best of", args.reps)
    for label in variants:
        rate = sizes[label] / duration_s / 1e3
        print(f"  bulk {label:<17} {ms[label]:7.2f} ms   {sizes[label] / 1e6:6.2f} MB   {rate:7.1f} kB/sim-s")
    print(f"    of which the per-tick Message records (numpy)  {ms['records']:5.2f} ms")
    print(f"    of which /tf JSON ({len(rows)} msgs)              {ms['tf']:5.2f} ms")
    per_msg_us = stock_ms / len(msgs) * 1e3
    print(
        f"  stock Writer zstd 3    {stock_ms:7.2f} ms   {stock_size / 1e6:6.2f} MB   "
        f"({len(msgs)} add_message calls, {per_msg_us:.1f} us each)"
    )
    print(
        f"  ratio stock / bulk: {stock_ms / ms['zstd 1 (default)']:.1f}x (default), "
        f"{stock_ms / ms['zstd 3']:.1f}x (same zstd level 3), "
        f"{stock_ms / ms['none']:.1f}x (vs no compression: record building alone)"
    )

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "bench-0001.mcap"
        size = mio.write_trial(path, log)
        io_ms = best_ms(
            {
                "write": lambda: mio.write_trial(path, log),
                "meta": lambda: mio.read_meta(path),
                "read": lambda: mio.read_trial(path),
                "check": lambda: mio.check_trial(path),
                "shallow": lambda: mio.check_trial(path, deep=False),
            },
            args.reps,
        )
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            counts = reader.get_summary().statistics.channel_message_counts
            assert sum(1 for _ in reader.iter_messages()) == sum(counts.values())
    print(
        f"\nwrite_trial (encode + write + fsync + rename) {io_ms['write']:7.2f} ms   {size} bytes = "
        f"{size / duration_s / 1e3:.1f} kB per simulated second"
    )
    print(f"read_meta   {io_ms['meta']:7.3f} ms")
    print(f"read_trial  {io_ms['read']:7.2f} ms")
    print(f"check_trial {io_ms['check']:7.2f} ms (deep)")
    print(f"check_trial {io_ms['shallow']:7.3f} ms (deep=False)")


if __name__ == "__main__":
    main()
