"""Stream each trial to a Rerun viewer as it runs (`scooplab run --rerun live`), looking as its recording built
from the MCAP file will (`scooplab.log.rerun_io`, `rerun_layout`, `rerun_plots`): the same entity paths, series
names, units, colours, decimation (`LIVE_RATE_HZ`) and default blueprint.

Two halves. In the run's process, `LiveStream.tee` puts a sink beside the trial's `Recorder` (`_Tee`); the sink
(`_RowSink`, itself a small Recorder) holds the rows since its last batch and every `SEND_PERIOD_S` of wall time
hands them to a sender process (`_serve`), which turns them into Rerun entities and streams them. A run without
live never builds a sink: its hot path is the plain recorder's.

Why a process: with rerun-sdk 0.41 an entity's batch of rows costs ~0.33 ms of Python to send (`Scalars.columns`
~0.13, `send_columns` ~0.2, whatever the rows), its statics (series names, the bodies' sizes) ~0.3 ms more; a
direct-drive hand's trial (21 plots, 2 shapes) ~8 ms a batch. Sent from the control loop, even one entity per tick,
that cost the emulated rig (500 Hz, a 2 ms tick) 2.8 ms a tick on average (measured on a busy 2-core machine); a
thread would hold the interpreter lock for up to its 5 ms switch interval. Handed over, it costs the loop 0.05 ms a
tick on average (0.2 ms at the 99th percentile): a pickle of numpy arrays in the queue's feeder thread. A batch the
sender has not taken yet is dropped (the viewer falls behind, the loop never waits) and counted in a note; the rest
of each trial still goes at its end, from the complete log. The MCAP files are the record; the viewer is a view.

Rates: the bodies' poses every batch (25 Hz, smooth motion), the plots every `PLOTS_EVERY` batches (5 Hz).

One recording per trial (named by the trial id; its recording id gets a random suffix, so a trial run again, or
a second run into the same viewer, does not merge into the first). The blueprint is the viewer's per
application: it is sent when a trial's layout first appears (built from its first `PLAN_ROWS` ticks: the plot
plan needs data to tell a clock field from a signal), then at the trial's end as `write_rrd` builds it from the
whole trial (the eye framing every pose, the legends' corners). That one becomes active only when the layout is
new; later trials of the same layout make theirs the default only, so a viewer the researcher has rearranged
stays as it is ("reset to default blueprint" gives the trial's own).
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import queue as queues
import signal
import socket
import tempfile
import time
import uuid
from dataclasses import replace
from pathlib import Path
from urllib.parse import urlsplit

import numpy as np

from scooplab.log.recorder import Recorder
from scooplab.log.trial_log import Body, TrialLog

__all__ = ["LiveError", "LiveStream", "kept_indices", "open_stream", "refusal", "viewer_url"]

LIVE_RATE_HZ = 100.0  # as the recording `scooplab view` builds from the MCAP file (write_rrd's default)
SEND_PERIOD_S = 0.04  # a batch of rows every 40 ms of wall time
PLOTS_EVERY = 5       # the plots' rows go with every 5th batch; the poses with each
PLAN_ROWS = 20        # the first batch waits for this many ticks: a field equal to sim time on them is a clock
BUFFER_ROWS = 4096    # rows held per channel at most; a full buffer goes at once
QUEUE_BATCHES = 50    # batches waiting for the sender at most (2 s); more are dropped
CONNECT_TIMEOUT_S = 2.0
END_TIMEOUT_S = 10.0  # the sender's last trial: its rest, its meta, its layout
START_TIMEOUT_S = 60.0
_READY = "ready"
_DEFAULT_PORT = 9876  # the Rerun viewer's and `rerun --serve-grpc`'s default
_POSES = "truth_poses"  # rerun_io.POSE_CHANNEL (not imported here: the run's process need not load rerun)


class LiveError(Exception):
    """No live stream can be opened (no display, no viewer, nothing listening, a bad target); one line."""


def refusal(workers: int | None, executor: str) -> str | None:
    """Why `--rerun live` cannot run with these options (one line), or None.

    Live streams one trial at a time from this process: the viewer shows one recording at a time, and N workers
    would interleave N trials in it; a Ray worker may not even reach the viewer.
    """
    if executor != "local":
        return f"--rerun live streams the trials from this process: not with --executor {executor}"
    if workers is not None and workers > 1:
        return (f"--rerun live streams one trial at a time, from this process, to one viewer: use -j 1 "
                f"(the default with live), not -j {workers}")
    return None


def viewer_url(target: str) -> str:
    """The gRPC URL of `--rerun live=TARGET`: a port, HOST:PORT, or a rerun://, rerun+http(s):// URL (/proxy)."""
    text = target.strip()
    if "://" not in text:
        host, _, port = text.rpartition(":") if ":" in text else ("", "", text)
        text = f"rerun+http://{host or '127.0.0.1'}:{port}/proxy"
    parts = urlsplit(text)
    try:
        port = parts.port
    except ValueError:
        port = None
    if parts.scheme not in ("rerun", "rerun+http", "rerun+https") or not parts.hostname or (
            port is None and ":" in parts.netloc) or parts.path.rstrip("/") not in ("", "/proxy"):
        raise LiveError(f"--rerun live={target}: give a port, HOST:PORT or a rerun+http://HOST:PORT/proxy URL")
    return f"{parts.scheme}://{parts.netloc}/proxy"


def open_stream(option: str, *, workers: int | None = None, executor: str = "local") -> LiveStream:
    """The live stream `--rerun OPTION` asks for ("live": a new viewer of its own; "live=TARGET": a running one).

    Raises LiveError (one line) before anything runs: options live cannot serve, no viewer to start, nothing
    answering at TARGET.
    """
    why = refusal(workers, executor)
    if why:
        raise LiveError(why)
    if option == "live":
        return LiveStream(_spawn_viewer())
    url = viewer_url(option.partition("=")[2])
    problem = _unreachable(url)
    if problem:
        raise LiveError(f"--rerun {option}: nothing answers at {problem}; start a viewer there first "
                        f"(rerun --port PORT, or rerun --serve-grpc --port PORT), or give --rerun live to open one")
    return LiveStream(url)


def _spawn_viewer() -> str:
    """Start a viewer of its own (detached: it stays open after the run) and return its URL.

    Not `rr.spawn`: without a display it returns after ~6 s as if all were well, the viewer having died, and
    the viewer's log lands on this terminal. `scooplab view`'s start checks the viewer answers, logs to a file.
    """
    from scooplab.view import ViewerError, _free_port, _start_viewer, viewer_unavailable

    why = viewer_unavailable()
    if why:
        raise LiveError(f"--rerun live: cannot open a viewer: {why}; stream to a running viewer or server with "
                        "--rerun live=HOST:PORT")
    from rerun.experimental import ViewerClient

    port = _free_port()
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    try:
        _start_viewer(ViewerClient, url, port, Path(tempfile.mkdtemp(prefix="scooplab-live-")))
    except ViewerError as e:
        raise LiveError(f"--rerun live: cannot open a viewer: {e}") from None
    return url


def _unreachable(url: str) -> str | None:
    """"HOST:PORT (reason)" when no TCP connection opens to the URL's server, else None."""
    parts = urlsplit(url)
    port = parts.port or (443 if parts.scheme == "rerun+https" else _DEFAULT_PORT)
    try:
        socket.create_connection((parts.hostname, port), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as e:
        return f"{parts.hostname}:{port} ({e.strerror or type(e).__name__})"
    return None


# ------------------------------------------------------------------------------------- the run's process
class LiveStream:
    """A run's live stream to the viewer (or server) at `url`: one recording per trial, one trial at a time.

    `tee` gives a trial's recorder with a sink beside it, `done` ends that trial's recording once its log is
    complete, `close` ends the stream (the viewer stays open) and returns the run's notes. The sender process
    starts here (spawn: it imports rerun, the run's process need not). A viewer that goes away, or a sender
    that dies, ends the live stream, never the run.
    """

    def __init__(self, url: str):
        self.url = url
        self.dropped = 0  # batches the sender had not taken in time
        self._notes: list[str] = []
        self._off = False
        ctx = multiprocessing.get_context("spawn")
        self._queue = ctx.Queue(QUEUE_BATCHES)
        self._errors = ctx.Queue()
        self._sender = ctx.Process(target=_serve, args=(self._queue, self._errors, url, os.getpid()),
                                   name="scooplab-live", daemon=True)
        self._sender.start()
        ready, deadline = None, time.monotonic() + START_TIMEOUT_S
        while ready is None:  # its imports take a second or two: not out of the first trial's batches
            try:
                ready = self._errors.get(timeout=0.2)
            except queues.Empty:
                if not self._sender.is_alive():
                    ready = f"it ended at its start (exit status {self._sender.exitcode})"
                elif time.monotonic() > deadline:
                    ready = f"no word from it within {START_TIMEOUT_S:g} s"
        if ready != _READY:
            self._sender.terminate()
            self._queue.cancel_join_thread()
            raise LiveError(f"--rerun live: the live sender did not start: {ready}")

    def tee(self, recorder: Recorder, trial_id: str, bodies: list[Body], scenery: list[Body]):
        """`recorder`, with this trial's live sink beside it (or `recorder` itself when live has ended)."""
        self._collect()
        if self._off:
            return recorder
        problem = _unreachable(self.url)
        if problem or not self._sender.is_alive() or not self._put(("begin", trial_id, list(bodies), list(scenery))):
            self._stop(f"the live viewer at {problem} stopped answering before {trial_id}" if problem else
                       f"the live sender ended before {trial_id} (exit status {self._sender.exitcode})")
            return recorder
        return _Tee(recorder, _RowSink(recorder, self))

    def done(self, log: TrialLog) -> None:
        """The trial is complete (its meta final): its rest, meta and layout go to the viewer, its recording ends."""
        if not self._off and not self._put(("end", replace(log, attachments={}))):
            self._stop(f"the live sender stopped taking rows at {log.meta.get('trial_id')}")
        self._collect()

    def close(self) -> list[str]:
        """End the stream: wait (at most END_TIMEOUT_S) for the sender to send what it has; the run's notes."""
        if self._sender.is_alive():
            self._put(("close",))
            self._sender.join(END_TIMEOUT_S)
        if self._sender.is_alive():
            self._sender.terminate()
            self._notes.append(f"the live sender did not finish within {END_TIMEOUT_S:g} s; stopped it")
        self._collect()
        self._queue.cancel_join_thread()  # what a dead sender never read must not hold this process at its exit
        self._queue.close()
        if self.dropped:
            self._notes.append(f"live: {self.dropped} batches of rows were not shown (the viewer fell behind)")
        return list(self._notes)

    def hand_over(self, chunk: TrialLog) -> None:
        """A batch of rows for the sender; dropped if it has not taken the earlier ones (never waits)."""
        try:
            self._queue.put_nowait(("rows", chunk))
        except queues.Full:
            self.dropped += 1

    def _put(self, message: tuple) -> bool:
        try:
            self._queue.put(message, timeout=END_TIMEOUT_S)
            return True
        except queues.Full:
            return False

    def _collect(self) -> None:
        """The sender's notes so far (a trial it could not stream; it goes on with the next)."""
        with contextlib.suppress(queues.Empty, OSError, EOFError):
            while True:
                self._notes.append(self._errors.get_nowait())

    def _stop(self, note: str) -> None:
        if not self._off:
            self._notes.append(f"{note}; the run went on without it")
        self._off = True


class _Tee:
    """A trial's recorder with the live sink beside it: every row and event goes to both."""

    __slots__ = ("_rec", "_sink", "fields", "dt")

    def __init__(self, recorder: Recorder, sink: _RowSink):
        self._rec, self._sink = recorder, sink
        self.fields, self.dt = recorder.fields, recorder.dt

    def record(self, channel: str, tick: int, row) -> None:
        self._rec.record(channel, tick, row)
        self._sink.record(channel, tick, row)

    def event(self, tick: int, kind: str, detail: dict) -> None:
        self._rec.event(tick, kind, detail)
        self._sink.event(tick, kind, detail)

    def finish(self, *args, **kwargs) -> TrialLog:
        return self._rec.finish(*args, **kwargs)


class _RowSink(Recorder):
    """The rows since the last batch (a Recorder of BUFFER_ROWS); a batch goes every SEND_PERIOD_S of wall time,
    checked when the first channel (recorded every tick) gets its row."""

    def __init__(self, recorder: Recorder, stream: LiveStream):
        super().__init__(recorder.fields, BUFFER_ROWS, recorder.dt)
        self._stream = stream
        self._clock = next(iter(recorder.fields), None)
        self._due = time.monotonic() + SEND_PERIOD_S
        self._batches = 0

    def record(self, channel: str, tick: int, row) -> None:
        super().record(channel, tick, row)
        if self._n[channel] >= BUFFER_ROWS or (channel == self._clock and time.monotonic() >= self._due):
            self._batch()

    def _batch(self) -> None:
        self._due = time.monotonic() + SEND_PERIOD_S
        full = max(self._n.values()) >= BUFFER_ROWS
        if not self._batches and not full and self._n[self._clock] < PLAN_ROWS:
            return
        everything = full or self._batches % PLOTS_EVERY == 0  # the first batch too: it plans the layout
        self._batches += 1
        chunk = self.finish({}, [], {})
        if not everything:  # the plots' rows wait for a later batch
            chunk.channels = {k: c for k, c in chunk.channels.items() if k == _POSES}
        for name in chunk.channels:
            self._n[name] = 0
        self.events = []
        self._stream.hand_over(chunk)


# ---------------------------------------------------------------------------------------- the sender process
def _serve(messages, errors, url: str, parent: int) -> None:
    """The sender: ("begin", trial_id, bodies, scenery), ("rows", chunk), ("end", log), ("close",) from `messages`,
    one trial at a time; a note per trial it could not stream into `errors`. Ends on "close" or when the run's
    process is gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the run handles Ctrl-C and then closes the stream
    try:
        import rerun  # noqa: F401

        from scooplab.log import rerun_io
    except Exception as e:  # noqa: BLE001 - said in the run's one line
        errors.put(f"{type(e).__name__}: {e}")
        return
    errors.put(_READY)

    view, trial_id, layouts = None, "", _Layouts(url)
    while True:
        try:
            message = messages.get(timeout=1.0)
        except queues.Empty:
            if os.getppid() != parent:
                break
            continue
        kind = message[0]
        if kind == "close":
            break
        try:
            if kind == "begin":
                if view is not None:  # its trial raised before it ended
                    view, abandoned = None, view
                    abandoned.end(None)
                trial_id = message[1]
                view = _TrialView(url, layouts, *message[1:])
            elif view is not None and kind == "rows":
                view.rows(message[1])
            elif view is not None and kind == "end":
                view, ended = None, view
                ended.end(message[1])
        except Exception as e:  # noqa: BLE001 - the next trial gets a recording of its own again
            errors.put(f"live: {trial_id} not streamed ({type(e).__name__}: {e})")
            view = None
    if view is not None:
        with contextlib.suppress(Exception):
            view.end(None)
    with contextlib.suppress(Exception):
        rerun_io._drop_orphaned_streams()


class _Layouts:
    """The blueprints sent to the viewer (see the module docstring for when, and which becomes active)."""

    def __init__(self, url: str):
        self.url = url
        self.shown: tuple | None = None  # the layout of the last blueprint sent
        self.final: tuple | None = None  # ... and of the last end-of-trial one

    def show(self, key: tuple, make, *, final: bool) -> None:
        import scooplab.log.rerun_io as rio

        if final:
            active = key != self.final
            self.final = self.shown = key
        elif key == self.shown:
            return
        else:
            active, self.shown = True, key
        make().connect_grpc(rio._APPLICATION_ID, url=self.url, make_active=active, make_default=True)


def kept_indices(time_s: np.ndarray, t0: float | None, previous: float | None, rate_hz: float) -> np.ndarray:
    """Indices of the samples of one batch that `rerun_io.downsample_indices` keeps of the whole channel.

    Args:
        time_s: the batch's sample times, s, after those already seen.
        t0: the channel's first sample time (its windows start there), None for the first batch.
        previous: the last sample time before this batch (None for the first batch).
        rate_hz: as `downsample_indices`.

    The channel's very last sample, which `downsample_indices` always keeps, is not known here: it is kept by
    whoever knows the batch is the last. Done by `downsample_indices` itself on the batch with the window's start
    and the previous sample before it and a sentinel after it, so both decimations are one rule.
    """
    from scooplab.log.rerun_io import downsample_indices

    n = len(time_s)
    if not n:
        return np.empty(0, dtype=np.int64)
    head = np.empty(0) if t0 is None else np.array([t0, previous])
    times = np.concatenate((head, time_s, [time_s[-1] + 1.0]))  # the sentinel takes the forced last place
    idx = downsample_indices(times, rate_hz)
    return idx[(idx >= len(head)) & (idx < len(head) + n)] - len(head)


class _TrialView:
    """One trial's recording, in the sender: a channel's first rows go through rerun_io's own senders (they bring
    the statics), later ones send only the columns."""

    def __init__(self, url: str, layouts: _Layouts, trial_id: str, bodies: list[Body], scenery: list[Body]):
        import rerun as rr

        import scooplab.log.rerun_io as rio

        self.rr, self.rio, self.layouts, self.trial_id = rr, rio, layouts, trial_id
        self.bodies, self.scenery = bodies, [b for b in scenery if b.pose is not None]
        self.windows: dict[str, tuple[float, float]] = {}  # channel -> (first, last) sample time seen
        self.last_sent: dict[str, bool] = {}  # channel -> whether its latest sample seen was sent
        self.events = 0  # events received
        self.plots: list | None = None
        self.shapes: list = []
        self.rec = rr.RecordingStream(rio._APPLICATION_ID, recording_id=f"{trial_id}-{uuid.uuid4().hex[:8]}")
        self.rec.set_log_time_enabled(False)  # as write_rrd: its recordings have sim_time and tick only
        self.rec.connect_grpc(url)
        self.rec.send_recording_name(trial_id)
        self._meta({"trial_id": trial_id, "outcome": "running"})
        rio._send_scenery(self.rec, self.scenery)

    def rows(self, chunk: TrialLog) -> None:
        if self.plots is None:
            self._plan(replace(chunk, geometry=self.bodies))
        for name, ch in chunk.channels.items():
            if not len(ch):
                continue
            t0, last = self.windows.get(name, (None, None))
            idx = kept_indices(ch.time_s, t0, last, LIVE_RATE_HZ)
            self.windows[name] = (ch.time_s[0] if t0 is None else t0, float(ch.time_s[-1]))
            self.last_sent[name] = bool(len(idx)) and int(idx[-1]) == len(ch) - 1
            self._send(name, ch, idx, statics=t0 is None)  # a channel's first rows bring its statics
        self.events += len(chunk.events)
        self.rio._send_events(self.rec, chunk.events)

    def end(self, log: TrialLog | None) -> None:
        """From the complete `log`: the rows after the last batch, each channel's last sample (write_rrd keeps it),
        a group the first rows planned otherwise (a field that was sim time on them, not after), the final meta
        and layout; then (also without `log`: its trial raised) the recording ends."""
        rio = self.rio
        try:
            if log is None:
                return
            tails = {}
            for name, ch in log.channels.items():
                start = int(np.searchsorted(ch.time_s, self.windows[name][1], side="right")) \
                    if name in self.windows else 0
                tails[name] = replace(ch, tick=ch.tick[start:], time_s=ch.time_s[start:], values=ch.values[start:])
            self.rows(replace(log, channels=tails, events=log.events[self.events:]))
            for name, sent in self.last_sent.items():
                ch = log.channels.get(name)
                if not sent and ch is not None and len(ch):
                    self._send(name, ch, np.array([len(ch) - 1]), statics=False)
            plots, channels, key, make = _layout(log, self.scenery)
            planned = {(p.entity, tuple(p.fields)) for p in self.plots or ()}
            for p in plots:
                if (p.entity, tuple(p.fields)) not in planned:
                    rio._send_channel(self.rec, log.channels[p.channel], [p], LIVE_RATE_HZ, channels)
            self._meta(log.meta)
            self.rec.flush()
            self.layouts.show(key, make, final=True)
        finally:
            self.rec.disconnect()
            del self.rec
            rio._drop_orphaned_streams()

    def _plan(self, log: TrialLog) -> None:
        """The plot plan from the first rows (rerun_plots' own), the pose columns of each shape, the first layout."""
        self.plots, self.channels, key, make = _layout(log, self.scenery)
        self.layouts.show(key, make, final=False)
        poses = log.channels.get(_POSES)
        column = {f: j for j, f in enumerate(poses.fields)} if poses is not None else {}
        by_shape: dict[str, list[Body]] = {}
        for body in self.bodies:
            if body.shape in self.rio._SHAPE_ENTITIES:
                by_shape.setdefault(body.shape, []).append(body)
        archetypes = {"box": self.rr.Boxes3D, "sphere": self.rr.Ellipsoids3D, "cylinder": self.rr.Cylinders3D}
        for shape, group in by_shape.items():
            cols = np.array([[column.get(f"{b.name}.{s}", -1) for s in ("px", "py", "pz", "qx", "qy", "qz", "qw")]
                             for b in group], dtype=np.int64)
            self.shapes.append((f"world/{self.rio._SHAPE_ENTITIES[shape]}", archetypes[shape], cols))

    def _send(self, name: str, ch, idx: np.ndarray, *, statics: bool) -> None:
        """Rows `idx` of channel `name`: through rerun_io's senders with `statics`, else only their columns."""
        if not len(idx):
            return
        rr, rio = self.rr, self.rio
        part = replace(ch, tick=ch.tick[idx], time_s=ch.time_s[idx], values=ch.values[idx])
        plots = [p for p in self.plots if p.channel == name]
        if statics:
            if name == _POSES:
                rio._send_scene(self.rec, self.bodies, part, math.inf)
            for p in plots:
                rio._send_channel(self.rec, part, [p], math.inf, self.channels)
            return
        indexes = rio._indexes(part, np.arange(len(part)))
        for p in plots:
            block = np.ascontiguousarray(part.values[:, p.columns], dtype=np.float64)
            self.rec.send_columns(p.entity, indexes=indexes, columns=rr.Scalars.columns(scalars=block))
        if name != _POSES:
            return
        for entity, archetype, cols in self.shapes:  # as rio._send_scene lays them out: no pose, no move
            pose = part.values[:, np.maximum(cols, 0)]  # (rows, bodies, 7)
            pose[:, (cols < 0).any(axis=1)] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
            columns = archetype.columns(centers=np.ascontiguousarray(pose[..., 0:3].reshape(-1, 3)),
                                        quaternions=np.ascontiguousarray(pose[..., 3:7].reshape(-1, 4)))
            self.rec.send_columns(entity, indexes=indexes, columns=columns.partition([len(cols)] * len(part)))

    def _meta(self, meta: dict) -> None:
        rr = self.rr
        self.rec.log("meta", rr.TextDocument(self.rio._meta_markdown(meta), media_type=rr.MediaType.MARKDOWN),
                     static=True)


def _layout(log: TrialLog, scenery: list[Body]):
    """(plots, plotted channels, layout key, blueprint maker) of `log`, as `rerun_io.write_rrd` plans them."""
    from scooplab.log import rerun_layout as layout
    from scooplab.log.rerun_plots import _plot_plan

    poses = log.channels.get(_POSES)
    poses = poses if poses is not None and len(poses) else None
    channels = {k: c for k, c in log.channels.items() if k != _POSES and len(c) and c.fields}
    plots = _plot_plan(channels)
    key = (poses is not None, tuple((p.entity, tuple(p.fields), p.setpoint_of is None) for p in plots))

    def make():
        eye = layout.eye(log.geometry, poses, scenery) if poses is not None else None
        return layout.blueprint(poses is not None, plots, channels, eye)
    return plots, channels, key, make
