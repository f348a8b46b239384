"""`scooplab run --rerun live[=HOST:PORT]`: each trial streams to a Rerun viewer as it runs, with the entity paths,
row counts and layout of the recording `scooplab view` builds from the trial's MCAP file.

The end-to-end test needs no display: it starts a Rerun gRPC server that saves what it receives (`rerun --port P
--save FILE`, the viewer executable rerun-sdk ships), streams a tiny run to it with `--rerun live=127.0.0.1:P`, and
reads the saved recordings back with `rerun.chunk.RrdReader`.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from collections import Counter
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from scooplab.cli import main
from scooplab.log.rerun_io import downsample_indices
from scooplab.log.rerun_live import kept_indices
from scooplab.view import _free_port, _viewer_executable

TINY = textwrap.dedent("""\
    [protocol]
    name = "tactile-live-tiny"
    paper = "B"
    scene = "tactile_ball"
    seed = 2021

    [physics]
    timestep_s = 0.001
    control_timestep_s = 0.002

    [[conditions]]
    controller = "reactive"
    ball_speed_m_s = 0.8955
    offset_mm = [0.0, 46.0]

    [outcome]
    criterion = "held_after_lift"
    hold_s = 0.3
    """)


def _run(*args: str, env: dict | None = None):
    return CliRunner(env=env).invoke(main, ["run", *args], catch_exceptions=False)


def _one_error_line(result) -> str:
    """The stderr of a refused run: one line starting with "Error: " and no traceback."""
    err = result.stderr.strip()
    assert result.exit_code == 2, result.output
    assert err.startswith("Error: ") and "\n" not in err and "Traceback" not in result.output, err
    return err


# ------------------------------------------------------------------------------------ refused before any trial
def test_live_with_parallel_workers_is_one_error_line_and_writes_nothing(tmp_path):
    proto = tmp_path / "tiny.toml"
    proto.write_text(TINY)
    r = _run(str(proto), "-o", str(tmp_path / "run"), "-j", "2", "--rerun", "live=127.0.0.1:9")
    assert "one trial at a time" in _one_error_line(r) and "-j 2" in r.stderr
    assert not (tmp_path / "run").exists()


def test_live_to_nothing_listening_is_one_error_line_and_writes_nothing(tmp_path):
    proto = tmp_path / "tiny.toml"
    proto.write_text(TINY)
    port = _free_port()
    r = _run(str(proto), "-o", str(tmp_path / "run"), "--rerun", f"live=127.0.0.1:{port}")
    err = _one_error_line(r)
    assert f"nothing answers at 127.0.0.1:{port}" in err and "rerun --port PORT" in err
    assert not (tmp_path / "run").exists()


def test_live_without_a_display_is_one_error_line_and_writes_nothing(tmp_path):
    proto = tmp_path / "tiny.toml"
    proto.write_text(TINY)
    r = _run(str(proto), "-o", str(tmp_path / "run"), "--rerun", "live", env={"DISPLAY": None, "WAYLAND_DISPLAY": None})
    err = _one_error_line(r)
    assert "cannot open a viewer: no display" in err and "--rerun live=HOST:PORT" in err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(("value", "said"), [("sometimes", "Invalid value for '--rerun'"),
                                             ("live=host:", "give a port, HOST:PORT"),
                                             ("live=http://h:1/x", "give a port, HOST:PORT")])
def test_bad_rerun_values_are_one_error_line(tmp_path, value, said):
    proto = tmp_path / "tiny.toml"
    proto.write_text(TINY)
    r = _run(str(proto), "-o", str(tmp_path / "run"), "--rerun", value)
    last = r.stderr.strip().splitlines()[-1]  # click's usage errors put its usage lines first, as for any option
    assert r.exit_code == 2 and last.startswith("Error: ") and said in last and "Traceback" not in r.output, r.output
    assert not (tmp_path / "run").exists()


def test_help_names_live_and_why_one_worker():
    r = CliRunner().invoke(main, ["run", "--help"], terminal_width=200)
    text = " ".join(r.output.split())
    assert "all|failures|none|live[=HOST:PORT]" in text and "-j > 1 is refused" in text


# ----------------------------------------------------------------------------------------------- decimation
def test_batches_keep_the_samples_the_whole_channel_keeps():
    """Decimated batch by batch (any cut), plus the channel's last sample, is `downsample_indices` of it all."""
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.choice([0.002, 0.002, 0.004, 0.0021], size=3000))  # 500 Hz, with late ticks
    for _ in range(5):
        cuts = np.sort(rng.choice(np.arange(1, len(t)), size=40, replace=False))
        kept, t0, prev = [], None, None
        for a, b in zip([0, *cuts], [*cuts, len(t)], strict=True):
            kept += list(a + kept_indices(t[a:b], t0, prev, 100.0))
            t0, prev = (t[0] if t0 is None else t0), t[b - 1]
        if kept[-1] != len(t) - 1:
            kept.append(len(t) - 1)
        assert kept == list(downsample_indices(t, 100.0))


# ------------------------------------------------------------------------------------------------ zero cost
@pytest.mark.slow
def test_a_run_without_live_never_loads_the_live_stream(tmp_path):
    proto = tmp_path / "tiny.toml"
    proto.write_text(TINY)
    code = ("import sys; from pathlib import Path; from scooplab.protocol import load;"
            "from scooplab.runner import pool;"
            f"r = pool.run(load({str(proto)!r}), Path({str(tmp_path / 'run')!r}), workers=1);"
            "print(sorted(r.counts.items()), 'rerun' in sys.modules, 'scooplab.log.rerun_live' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[('success', 2)] False False"


# ---------------------------------------------------------------------------------------------- end to end
@contextmanager
def _saving_server(path: Path):
    """A Rerun gRPC server on a free port that saves every stream it receives into `path`; yields the port."""
    exe = _viewer_executable()
    if exe is None:
        pytest.skip("no rerun executable (rerun-sdk ships it)")
    port = _free_port()
    proc = subprocess.Popen([exe, "--port", str(port), "--save", str(path)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)  # its own group: the wrapper and
    try:                                                                         # the binary end together
        import socket

        deadline = time.monotonic() + 30
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                assert proc.poll() is None and time.monotonic() < deadline, "the rerun server did not start"
                time.sleep(0.2)
        yield port
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(10)


def _contents(reader, store=None) -> tuple[Counter, set, dict]:
    """(temporal rows by entity, static entities, chunks by entity) of one recording."""
    rows, static, chunks = Counter(), set(), {}
    for c in reader.stream(store=store).collect().stream():
        entity = c.entity_path.lstrip("/")
        chunks.setdefault(entity, []).append(c)
        if c.is_static:
            static.add(entity)
        else:
            rows[entity] += c.num_rows
    return rows, static, chunks


def _scalars(chunks) -> np.ndarray:
    """The Scalars column of an entity's temporal chunks, in time order, as (rows, series)."""
    import pyarrow as pa

    parts = []
    for c in chunks:
        if c.is_static:
            continue
        batch = c.to_record_batch()
        name = next(n for n in batch.schema.names if n.endswith("scalars"))
        t = batch.column("sim_time").cast(pa.int64()).to_numpy()
        vals = np.array(batch.column(name).to_pylist(), dtype=np.float64)
        parts.append((t, vals))
    t = np.concatenate([p[0] for p in parts])
    return np.concatenate([p[1] for p in parts])[np.argsort(t, kind="stable")]


@pytest.mark.slow
def test_live_stream_is_the_recording_built_from_the_mcap(tmp_path):
    import rerun as rr

    from scooplab.log.mcap_io import read_trial
    from scooplab.log.rerun_io import write_rrd

    proto = tmp_path / "tiny.toml"
    proto.write_text(TINY)
    saved = tmp_path / "live.rrd"
    run_dir = tmp_path / "run"
    with _saving_server(saved) as port:
        r = _run(str(proto), "-o", str(run_dir), "--rerun", f"live=127.0.0.1:{port}", "--no-report")
        assert r.exit_code == 0, r.output
        assert f"live: each trial streams to the Rerun viewer at rerun+http://127.0.0.1:{port}/proxy" in r.output
        assert "note:" not in r.output  # nothing dropped, nothing stopped
        trials = sorted((run_dir / "trials").glob("*.mcap"))
        assert len(trials) == 2 and not list((run_dir / "trials").glob("*.rrd"))  # live writes no .rrd
        deadline = time.monotonic() + 20
        while True:  # the server writes what it received a moment later
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # a file still being written has no footer
                reader = rr.chunk.RrdReader(saved)
                stores = reader.recordings()
                done = [s for s in stores if "outcome**: success" in str(_meta_text(reader, s))]
            if len(done) == 2 or time.monotonic() > deadline:
                break
            time.sleep(0.5)
    assert len(stores) == 2 and len(done) == 2, stores
    assert reader.blueprints(), "no layout was sent"
    for mcap in trials:
        log = read_trial(mcap)
        built = tmp_path / f"{mcap.stem}.rrd"
        write_rrd(built, log)
        want_rows, want_static, want_chunks = _contents(rr.chunk.RrdReader(built))
        store = next(s for s in stores if str(s.recording_id).startswith(log.meta["trial_id"] + "-"))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            got_rows, got_static, got_chunks = _contents(reader, store)
        assert set(got_rows) | got_static == set(want_rows) | want_static  # the same entity paths
        assert any(e.startswith("world/") for e in got_rows) and any(e.startswith("plots/") for e in got_rows)
        assert got_rows == want_rows  # and the same samples of each (decimated alike, batch by batch)
        plot = next(e for e in want_rows if e.startswith("plots/obs/"))
        assert np.allclose(_scalars(got_chunks[plot]), _scalars(want_chunks[plot]), equal_nan=True)


def _meta_text(reader, store) -> str:
    for c in reader.stream(store=store).collect().stream():
        if c.entity_path.lstrip("/") == "meta":
            batch = c.to_record_batch()
            name = next(n for n in batch.schema.names if n.endswith("text"))
            return str(batch.column(name).to_pylist())
    return ""



@pytest.mark.slow
def test_a_viewer_gone_mid_run_ends_the_live_stream_not_the_run(tmp_path):
    from scooplab.log.rerun_live import open_stream
    from scooplab.protocol import load
    from scooplab.runner.trial import run_trial

    proto = tmp_path / "tiny.toml"
    proto.write_text(TINY)
    protocol = load(proto)
    first, second = protocol.trials(None)
    with _saving_server(tmp_path / "live.rrd") as port:
        live = open_stream(f"live=127.0.0.1:{port}")
        live.done(run_trial(protocol, first, live))
    log = run_trial(protocol, second, live)  # the viewer is gone: the trial runs, recorded as ever
    live.done(log)
    notes = live.close()
    assert log.meta["outcome"] == "success" and len(log.channels["obs"]) > 100
    gone = (f"the live viewer at 127.0.0.1:{port} (Connection refused) stopped answering before "
            f"{second.trial_id}; the run went on without it")
    # the sender may still have been sending the first trial's end when the server went (rerun-sdk 0.41: flush
    # raises "gRPC connection severed"): that trial is named, once
    others = [n for n in notes if n != gone]
    assert gone in notes and len(others) <= 1 and all(f"live: {first.trial_id} not streamed (" in n for n in others)
