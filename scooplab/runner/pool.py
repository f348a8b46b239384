"""Run a protocol's pending trials: in-process (-j 1), in a local process pool (forkserver) or as Ray tasks
(`executor="ray"`, scooplab/runner/ray_executor.py), with a progress bar, resume, and a clean stop on Ctrl-C.

Local workers write each finished trial themselves (the optional .rrd, then the MCAP atomically) and return
a small summary; the driver only counts. Ray workers share no file system with the driver: they return the
trial's encoded files and the driver commits them (`commit`). Either way `run` does the rest alike: resume,
progress, the stop after MAX_UNWRITTEN unwritten trials in a row, Ctrl-C. Workers ignore SIGINT: on Ctrl-C
the driver stops submitting, lets the few trials in flight finish (each takes well under a second), and the
CLI says how to resume.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import ExitStack
from pathlib import Path

from scooplab import registry
from scooplab.log.mcap_io import LogError
from scooplab.protocol import Protocol, TrialSpec, loads
from scooplab.runner import run_dir as rd
from scooplab.runner.execution import (  # noqa: F401 (the executors' shared pieces, re-exported for callers)
    EXECUTORS,
    LOG_TIME_MODES,
    MAX_UNWRITTEN,
    MAX_WORKER_DEATHS,
    RELATIVE,
    RERUN_MODES,
    RERUN_RATE_HZ,
    UNWRITTEN,
    ExecutorError,
    ExecutorLost,
    RunResult,
    _unwritten,
    anchor_log_time,
    commit,
    execute_trial,
    record_crash,
    run_and_record,
    summary,
)

FORKSERVER_PRELOAD = ["__main__", "scooplab.runner.preload"]
RECYCLE_EVERY = 500  # trials per worker process when the workers write Rerun recordings


# -- worker processes ------------------------------------------------------------------------------
_WORKER: dict = {}


def _init_worker(text: bytes, path: str, run_dir: str, rerun: str, driver_pid: int, log_time: str = RELATIVE) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver handles Ctrl-C
    _exit_with(driver_pid)
    _WORKER.update(protocol=loads(text, path), run_dir=Path(run_dir), rerun=rerun, log_time=log_time)


def _exit_with(driver_pid: int) -> None:
    """End this worker as soon as the driver process is gone (kill -9, the OOM killer).

    A forkserver worker's parent is the fork server, not the driver, so PR_SET_PDEATHSIG does not apply; and
    each worker holds the fork server's "alive" pipe, so without this the server, the workers and the resource
    tracker all wait, idle, for as long as the machine runs. A trial cut short leaves only a temp file, which
    resume sets aside. Linux: a pidfd becomes readable when the process exits; elsewhere, a poll every 0.5 s.
    """
    import select
    import threading

    try:
        fd = os.pidfd_open(driver_pid)
    except (AttributeError, OSError):
        fd = None
    if fd is None:
        def watch() -> None:
            while True:
                try:
                    os.kill(driver_pid, 0)
                except ProcessLookupError:
                    os._exit(70)
                except OSError:
                    pass
                threading.Event().wait(0.5)
    else:
        def watch() -> None:
            select.select([fd], [], [])
            os._exit(70)  # EX_SOFTWARE: no one is left to read this worker's results
    threading.Thread(target=watch, name="driver-watch", daemon=True).start()


def _work(spec: TrialSpec) -> dict:
    try:
        return execute_trial(_WORKER["protocol"], spec, _WORKER["run_dir"], _WORKER["rerun"],
                             _WORKER.get("log_time", RELATIVE))
    except (OSError, LogError) as e:  # the trial ran but its file could not be committed (disk full ...):
        return _unwritten(spec, e)    # told as text (an exception the driver fails to unpickle breaks the pool)


def _in_process(protocol: Protocol, todo: list[TrialSpec], run_dir: Path, rerun: str,
                log_time: str = RELATIVE, live=None) -> Iterator[dict]:
    try:
        for spec in todo:
            try:
                yield execute_trial(protocol, spec, run_dir, rerun, log_time, live)
            except (OSError, LogError) as e:  # the trial ran but its file could not be committed
                yield {"trial_id": spec.trial_id, "outcome": UNWRITTEN, "reason": f"{type(e).__name__}: {e}"}
    finally:  # the run is over (or stopped): a rig's arm is stopped and its boards disarmed, its emulator ended
        from scooplab.runner.trial import close_plants

        close_plants()


def _new_pool(ctx, workers: int, protocol: Protocol, run_dir: Path, rerun: str,
              log_time: str = RELATIVE) -> ProcessPoolExecutor:
    # a worker writing Rerun recordings grows by ~7 kB per recording (the SDK's own state; measured 0.5 % over
    # 150): it is replaced after RECYCLE_EVERY trials, ~0.2 s each time; without recordings a worker stays flat
    recycle = RECYCLE_EVERY if rerun != "none" else None
    return ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker, max_tasks_per_child=recycle,
                               initargs=(protocol.text, str(protocol.path), str(run_dir), rerun, os.getpid(),
                                         log_time))


def _pooled(protocol: Protocol, todo: list[TrialSpec], run_dir: Path, rerun: str, workers: int,
            log_time: str = RELATIVE) -> Iterator[dict]:
    """The local process pool. A worker that dies (a segfault, os._exit, the OOM killer) breaks the pool and
    fails every trial then in flight: those are run again one at a time (`_isolated`), which tells the trial
    that kills its worker from those that died with it, then a fresh pool takes the rest."""
    method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    ctx = multiprocessing.get_context(method)
    if method == "forkserver":  # workers fork with the trial's modules imported (once, in the fork server)
        ctx.set_forkserver_preload(FORKSERVER_PRELOAD)
    queue = iter(todo)
    deaths: list[str] = []
    while True:
        broken: list[TrialSpec] = []  # the trials in flight when a worker died
        with _new_pool(ctx, workers, protocol, run_dir, rerun, log_time) as pool:
            running: dict = {}

            def refill(pool=pool, running=running, broken=broken):
                # A few tasks per worker in flight: enough to hide the hand-off, few enough that Ctrl-C
                # leaves little to wait for.
                for spec in queue:
                    try:
                        running[pool.submit(_work, spec)] = spec
                    except BrokenProcessPool:  # a worker died since the last wait
                        broken.append(spec)
                        return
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
                        broken.append(spec)
                    except Exception as e:  # the trial ran but its file could not be committed (disk full ...)
                        yield _unwritten(spec, e)
                if broken:  # the pool is unusable: the others in flight finished before it broke, or fail with it
                    for fut, spec in running.items():
                        try:
                            yield fut.result()
                        except BrokenProcessPool:
                            broken.append(spec)
                        except Exception as e:
                            yield _unwritten(spec, e)
                    break
                refill()
        if not broken:
            return
        rd.clear_partials(run_dir)  # what the dead pool's workers were writing (none of them runs now)
        yield from _isolated(ctx, protocol, broken, run_dir, rerun, deaths, log_time)


def _isolated(ctx, protocol: Protocol, specs: list[TrialSpec], run_dir: Path, rerun: str, deaths: list[str],
              log_time: str = RELATIVE) -> Iterator[dict]:
    """Run `specs` one at a time in a one-worker pool. A trial whose worker dies again is recorded as an error
    (`_record_death`) and the worker replaced; MAX_WORKER_DEATHS such trials in one run stop it (ExecutorLost)."""
    specs = list(specs)
    while specs:
        died = None
        with _new_pool(ctx, 1, protocol, run_dir, rerun, log_time) as pool:
            try:
                pid = pool.submit(os.getpid).result()
            except BrokenProcessPool:
                raise ExecutorLost("the worker processes die as they start (see the messages above)") from None
            while specs:
                spec = specs.pop(0)
                try:
                    yield pool.submit(_work, spec).result()
                except BrokenProcessPool as e:
                    if e.__cause__ is not None:  # no worker died: the driver could not read what it sent back
                        cause = str(e.__cause__).strip().splitlines()[-1]
                        raise ExecutorLost(f"the process pool broke on {spec.trial_id} ({cause})") from None
                    died = spec, _exit_status(pool, pid)
                    break
                except Exception as e:
                    yield _unwritten(spec, e)
        if died is not None:
            deaths.append(died[0].trial_id)
            yield _record_death(protocol, died[0], run_dir, died[1], log_time)
            if len(deaths) >= MAX_WORKER_DEATHS:
                raise ExecutorLost(f"stopped: {len(deaths)} trial(s) killed their worker process "
                                   f"({', '.join(deaths)}; each recorded as an error)")


def _exit_status(pool: ProcessPoolExecutor, pid: int) -> str:
    """How worker `pid` of a broken pool ended: "killed by SIGSEGV", "exit code 3" (best effort: the
    executor's process table and thread are private)."""
    proc = (getattr(pool, "_processes", None) or {}).get(pid)
    manager = getattr(pool, "_executor_manager_thread", None)
    if manager is not None:  # it reaps the workers: reading an exit status beside it races (a forkserver
        manager.join(5.0)    # worker's status can be read once; the loser of the race sees 255)
    code = None
    if proc is not None:
        proc.join(1.0)
        code = proc.exitcode
    if code is None:
        return "how is unknown"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


def _record_death(protocol: Protocol, spec: TrialSpec, run_dir: Path, how: str, log_time: str = RELATIVE) -> dict:
    """Commit an error log for a trial that killed its worker twice (in the pool, then alone): the trial is
    finished, with outcome "error" and the reason, and the run goes on without it."""
    return record_crash(protocol, spec, run_dir,
                        f"the worker process died running this trial ({how}), in the pool and again alone",
                        log_time=log_time)


def run(protocol: Protocol, run_dir: Path, *, workers: int | None = None, reps: int | None = None,
        rerun: str = "none", executor: str = "local", address: str | None = None,
        on_progress: Callable[[dict, RunResult], None] | None = None,
        on_start: Callable[[RunResult, int], None] | None = None, log_time: str = RELATIVE,
        live=None) -> RunResult:
    """Run every pending trial of `protocol` into `run_dir` (resuming what is there).

    Args:
        workers: local: processes; None = one per core; 1 = in this process. ray: the CPUs of the local Ray
            instance it starts (None = all); not allowed with `address`.
        reps: override every condition's repetitions.
        rerun: which trials get a Rerun recording as they run: all | failures | none (default: a recording
            costs ~20 % of a short trial and people open a handful; `replay --rrd` builds one from the MCAP).
        executor: "local" (this machine's processes) or "ray" (Ray tasks; needs the ray extra).
        address: ray only: the cluster to join (`ray.init(address=...)`: "auto", "ray://HOST:10001");
            None starts a local Ray instance for the run.
        on_progress: called after each finished trial with its summary and the running result.
        on_start: called once with the result so far and the number of trials to run.
        log_time: the MCAP files' log times: "relative" (from 0, the trial's time_s) or "wall" (from the
            trial's start, Unix time; recorded in its meta as "log_time_origin_ns"). Each file keeps its own, so a
            run resumed with the other mode mixes both harmlessly; the trials' data is the same either way.
        live: a `scooplab.log.rerun_live.LiveStream` (`open_stream`): each trial streams to its viewer as it
            runs, one at a time in this process (`rerun_live.refusal` says which options it refuses).

    Raises:
        ExecutorError: the executor cannot run here (ray missing, a real-time scene on Ray, no cluster).
    """
    if rerun not in RERUN_MODES:
        raise ValueError(f"rerun must be one of {RERUN_MODES}")
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {EXECUTORS}")
    if log_time not in LOG_TIME_MODES:
        raise ValueError(f"log_time must be one of {LOG_TIME_MODES}")
    if executor == "ray":
        from scooplab.runner import ray_executor

        ray_executor.check(protocol, workers=workers, address=address)  # before anything is written
    elif address is not None:
        raise ExecutorError("--address applies to the Ray executor only (--executor ray)")
    if live is not None:
        from scooplab.log.rerun_live import refusal

        why = refusal(workers, executor)
        if why:
            raise ExecutorError(why)
        workers = 1
    rd.prepare(run_dir, protocol, reps)
    specs = protocol.trials(reps)
    todo, done, notes = rd.pending(run_dir, specs)
    result = RunResult(run_dir, len(specs), done, notes=notes)
    cpus = workers
    workers = workers or os.cpu_count() or 1
    workers = max(1, min(workers, len(todo) or 1))
    if registry.real_time(protocol.scene):  # one rig: its trials run one after another, in this process
        workers = 1
    with ExitStack() as stack:
        if executor == "ray" and todo:  # connect (or start a local Ray) first: the bar's clock starts with the trials
            try:
                session = stack.enter_context(ray_executor.session(address, cpus))
            except KeyboardInterrupt:
                result.interrupted = True
                return result
            results = session.results(protocol, todo, run_dir, rerun, log_time)
        elif workers == 1 or not todo:
            results = _in_process(protocol, todo, run_dir, rerun, log_time, live)
        else:
            results = _pooled(protocol, todo, run_dir, rerun, workers, log_time)
        if on_start:
            on_start(result, len(todo))
        _consume(results, result, on_progress)
    if live is not None:
        result.notes += live.close()
    return result


def _consume(results: Iterator[dict], result: RunResult, on_progress) -> None:
    """Count the executor's summaries into `result`: progress, the MAX_UNWRITTEN stop, Ctrl-C, a lost executor."""
    unwritten_in_a_row = 0
    try:
        for done in results:
            result.counts[done["outcome"]] = result.counts.get(done["outcome"], 0) + 1
            if on_progress:
                on_progress(done, result)
            if done.get("note"):
                result.notes.append(done["note"])
            if done["outcome"] != UNWRITTEN:
                unwritten_in_a_row = 0
                continue
            result.notes.append(f"{done['trial_id']}: not written ({done['reason']})")
            unwritten_in_a_row += 1
            if unwritten_in_a_row >= MAX_UNWRITTEN:
                result.notes.append(f"stopped: {MAX_UNWRITTEN} trials in a row could not be written")
                result.interrupted = True
                results.close()
                break
    except KeyboardInterrupt:
        # Closing the executor waits for the few trials in flight and commits them (local workers write their
        # own files; the Ray executor commits those that come back), so nothing finished is lost; an
        # interrupted in-process trial leaves only a temp file.
        result.interrupted = True
        results.close()
    except BrokenProcessPool as e:
        result.interrupted = True
        result.notes.append(f"a worker process died ({e}); finished trials are kept: run again to resume")
    except ExecutorLost as e:
        result.interrupted = True
        result.notes.append(f"{e}; finished trials are kept: run again to resume")
