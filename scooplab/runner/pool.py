"""Run a protocol's pending trials: in-process (-j 1) or in a local process pool (forkserver), with a
progress bar, resume, and a clean stop on Ctrl-C.

Workers write each finished trial themselves (the optional .rrd, then the MCAP atomically) and return a
small summary; the driver only counts. Workers ignore SIGINT: on Ctrl-C the driver stops submitting, lets
the few trials in flight finish (each takes well under a second), and the CLI says how to resume.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path

from scooplab.log.mcap_io import LogError
from scooplab.protocol import Protocol, TrialSpec, loads
from scooplab.runner import run_dir as rd

RERUN_MODES = ("all", "failures", "none")
UNWRITTEN = "unwritten"  # a trial whose file could not be committed: not finished, re-run on resume
MAX_UNWRITTEN = 5        # this many in a row (a full disk, a vanished RUN_DIR) stops the run
REAL_TIME_SCENES = ("ddh_rig",)  # hardware (or its emulation): never in parallel
RERUN_RATE_HZ = 50.0  # viewing rate of the per-trial .rrd; the MCAP keeps the full control rate


@dataclass
class RunResult:
    run_dir: Path
    total: int
    already_done: int
    counts: dict[str, int] = field(default_factory=dict)
    interrupted: bool = False
    notes: list[str] = field(default_factory=list)


def execute_trial(protocol: Protocol, spec: TrialSpec, run_dir: Path, rerun: str) -> dict:
    """Run one trial and commit its files. Returns {"trial_id", "outcome", "reason", "wall_time_s"}."""
    from scooplab.log.mcap_io import write_trial
    from scooplab.runner.trial import run_trial

    log = run_trial(protocol, spec)
    if rerun == "all" or (rerun == "failures" and log.meta["outcome"] != "success"):
        try:
            from scooplab.log.rerun_io import write_rrd

            write_rrd(rd.trial_path(run_dir, spec.trial_id, ".rrd"), log, max_rate_hz=RERUN_RATE_HZ)
        except Exception as e:  # the viewer file is optional; the MCAP is the record
            log.meta["rerun_error"] = f"{type(e).__name__}: {e}"
    write_trial(rd.trial_path(run_dir, spec.trial_id), log)  # last: its presence means "finished"
    m = log.meta
    return {"trial_id": spec.trial_id, "outcome": m["outcome"], "reason": m["reason"],
            "wall_time_s": m["wall_time_s"]}


# -- worker processes ------------------------------------------------------------------------------
_WORKER: dict = {}


def _init_worker(text: bytes, path: str, run_dir: str, rerun: str) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver handles Ctrl-C
    _WORKER.update(protocol=loads(text, path), run_dir=Path(run_dir), rerun=rerun)


def _work(spec: TrialSpec) -> dict:
    return execute_trial(_WORKER["protocol"], spec, _WORKER["run_dir"], _WORKER["rerun"])


def _in_process(protocol: Protocol, todo: list[TrialSpec], run_dir: Path, rerun: str) -> Iterator[dict]:
    try:
        for spec in todo:
            try:
                yield execute_trial(protocol, spec, run_dir, rerun)
            except (OSError, LogError) as e:  # the trial ran but its file could not be committed
                yield {"trial_id": spec.trial_id, "outcome": UNWRITTEN, "reason": f"{type(e).__name__}: {e}"}
    finally:  # the run is over (or stopped): a rig's arm is stopped and its boards disarmed, its emulator ended
        from scooplab.runner.trial import close_plants

        close_plants()


def _pooled(protocol: Protocol, todo: list[TrialSpec], run_dir: Path, rerun: str, workers: int
            ) -> Iterator[dict]:
    method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    ctx = multiprocessing.get_context(method)
    with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker,
                             initargs=(protocol.text, str(protocol.path), str(run_dir), rerun)) as pool:
        queue = iter(todo)
        running: dict = {}

        def refill():
            # A few tasks per worker in flight: enough to hide the hand-off, few enough that Ctrl-C
            # leaves little to wait for.
            for spec in queue:
                running[pool.submit(_work, spec)] = spec
                if len(running) >= 3 * workers:
                    break

        refill()
        while running:
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in done:
                spec = running.pop(fut)
                try:
                    yield fut.result()
                except BrokenProcessPool:
                    raise
                except Exception as e:  # the trial ran but its file could not be committed (disk full ...)
                    yield {"trial_id": spec.trial_id, "outcome": UNWRITTEN, "reason": f"{type(e).__name__}: {e}"}
            refill()


def run(protocol: Protocol, run_dir: Path, *, workers: int | None = None, reps: int | None = None,
        rerun: str = "all", on_progress: Callable[[dict, RunResult], None] | None = None,
        on_start: Callable[[RunResult, int], None] | None = None) -> RunResult:
    """Run every pending trial of `protocol` into `run_dir` (resuming what is there).

    Args:
        workers: processes; None = one per core; 1 = in this process.
        reps: override every condition's repetitions.
        rerun: which trials get a Rerun recording: all | failures | none.
        on_progress: called after each finished trial with its summary and the running result.
        on_start: called once with the result so far and the number of trials to run.
    """
    if rerun not in RERUN_MODES:
        raise ValueError(f"rerun must be one of {RERUN_MODES}")
    rd.prepare(run_dir, protocol, reps)
    specs = protocol.trials(reps)
    todo, done, notes = rd.pending(run_dir, specs)
    result = RunResult(run_dir, len(specs), done, notes=notes)
    workers = workers or os.cpu_count() or 1
    workers = max(1, min(workers, len(todo) or 1))
    if protocol.scene in REAL_TIME_SCENES:  # one rig: its trials run one after another, in this process
        workers = 1
    if on_start:
        on_start(result, len(todo))
    results = (_in_process(protocol, todo, run_dir, rerun) if workers == 1
               else _pooled(protocol, todo, run_dir, rerun, workers))
    unwritten_in_a_row = 0
    try:
        for summary in results:
            result.counts[summary["outcome"]] = result.counts.get(summary["outcome"], 0) + 1
            if on_progress:
                on_progress(summary, result)
            if summary["outcome"] != UNWRITTEN:
                unwritten_in_a_row = 0
                continue
            result.notes.append(f"{summary['trial_id']}: not written ({summary['reason']})")
            unwritten_in_a_row += 1
            if unwritten_in_a_row >= MAX_UNWRITTEN:
                result.notes.append(f"stopped: {MAX_UNWRITTEN} trials in a row could not be written")
                result.interrupted = True
                results.close()
                break
    except KeyboardInterrupt:
        # Leaving the pool's context waits for the few trials in flight (their files are written by the
        # workers, so nothing finished is lost); an interrupted in-process trial leaves only a temp file.
        result.interrupted = True
        results.close()
    except BrokenProcessPool as e:
        result.interrupted = True
        result.notes.append(f"a worker process died ({e}); finished trials are kept: run again to resume")
    return result
