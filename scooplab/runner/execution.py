"""What every executor shares (the local process pool, `scooplab.runner.pool`, and Ray, `ray_executor`): the
run's result, the executors' errors, running and recording one trial, committing its files, and recording a
trial that kills its worker. Neither executor imports the other for these."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from scooplab.log.mcap_io import LogError
from scooplab.protocol import Protocol, TrialSpec
from scooplab.runner import run_dir as rd

RERUN_MODES = ("all", "failures", "none")
# MCAP log times: "relative" (the trial's time_s from 0) or "wall" (anchored at the trial's start, Unix time, so
# viewers show the date). Only the files' log/publish times differ; the trial's data does not.
LOG_TIME_MODES = ("relative", "wall")
RELATIVE = "relative"
EXECUTORS = ("local", "ray")
UNWRITTEN = "unwritten"  # a trial whose file could not be committed: not finished, re-run on resume
MAX_UNWRITTEN = 5        # this many in a row (a full disk, a vanished RUN_DIR) stops the run
MAX_WORKER_DEATHS = 3    # this many trials that kill their worker process (each recorded as an error) stop it
RERUN_RATE_HZ = 50.0  # viewing rate of the per-trial .rrd; the MCAP keeps the full control rate
# imported by the fork server before it forks any worker ("__main__" as multiprocessing's default has it: a
# script's own functions); a preload that fails to import is skipped by the fork server, never fatal


@dataclass
class RunResult:
    run_dir: Path
    total: int
    already_done: int
    counts: dict[str, int] = field(default_factory=dict)
    interrupted: bool = False
    notes: list[str] = field(default_factory=list)


class ExecutorError(Exception):
    """The executor cannot run this protocol here (a missing extra, a real-time scene, no cluster); one line."""


class ExecutorLost(Exception):
    """The executor failed during the run (a worker process died, the cluster went away); one line."""


def run_and_record(protocol: Protocol, spec: TrialSpec, rerun: str, rrd_path: Path, log_time: str = RELATIVE,
                   live=None):
    """Run one trial, write its Rerun recording to `rrd_path` if `rerun` asks for one, return its TrialLog
    (with "rerun_error" in its meta if the recording failed: the viewer file is optional, the MCAP the record).
    With `log_time` "wall" its meta gets the trial's start (`anchor_log_time`). With `live` (a
    `scooplab.log.rerun_live.LiveStream`) the trial streams to its viewer as it runs."""
    from scooplab.runner.trial import run_trial

    started_ns = time.time_ns()
    log = run_trial(protocol, spec, live)
    anchor_log_time(log, log_time, started_ns)
    if live is not None:
        live.done(log)  # its meta is complete now
    if rerun == "all" or (rerun == "failures" and log.meta["outcome"] != "success"):
        try:
            from scooplab.log.rerun_io import write_rrd

            write_rrd(rrd_path, log, max_rate_hz=RERUN_RATE_HZ)
        except Exception as e:
            log.meta["rerun_error"] = f"{type(e).__name__}: {e}"
    return log


def anchor_log_time(log, log_time: str, started_ns: int) -> None:
    """With `log_time` "wall", record `started_ns` (the trial's start, Unix ns) in the meta as the MCAP files'
    log time origin (`scooplab.log.mcap_format.LOG_TIME_ORIGIN_KEY`); "relative" leaves the meta as it is."""
    if log_time == "wall":
        from scooplab.log.mcap_format import LOG_TIME_ORIGIN_KEY  # here: a worker may run an older writer

        log.meta[LOG_TIME_ORIGIN_KEY] = int(started_ns)


def summary(log) -> dict:
    """What a worker reports to the driver: {"trial_id", "outcome", "reason", "wall_time_s"}."""
    m = log.meta
    return {"trial_id": m["trial_id"], "outcome": m["outcome"], "reason": m["reason"],
            "wall_time_s": m["wall_time_s"]}


def execute_trial(protocol: Protocol, spec: TrialSpec, run_dir: Path, rerun: str, log_time: str = RELATIVE,
                  live=None) -> dict:
    """Run one trial and commit its files (a local worker, which sees RUN_DIR). Returns its `summary`."""
    from scooplab.log.mcap_io import write_trial

    log = run_and_record(protocol, spec, rerun, rd.trial_path(run_dir, spec.trial_id, ".rrd"), log_time, live)
    write_trial(rd.trial_path(run_dir, spec.trial_id), log)  # last: its presence means "finished"
    return summary(log)


def commit(run_dir: Path, trial_id: str, mcap: bytes, rrd: bytes | None) -> None:
    """Commit a trial encoded elsewhere (a Ray worker): as `execute_trial` does, the .rrd first, then the MCAP
    (its presence means "finished"), each atomically. Raises OSError if a file cannot be written."""
    if rrd is not None:
        rd.write_atomic(rd.trial_path(run_dir, trial_id, ".rrd"), rrd)
    rd.write_atomic(rd.trial_path(run_dir, trial_id), mcap)


def _unwritten(spec: TrialSpec, e: Exception) -> dict:
    """The summary of a trial that ran but whose file could not be committed (disk full ...)."""
    return {"trial_id": spec.trial_id, "outcome": UNWRITTEN, "reason": f"{type(e).__name__}: {e}"}


def record_crash(protocol: Protocol, spec: TrialSpec, run_dir: Path, reason: str, unwritten=None,
                 log_time: str = RELATIVE) -> dict:
    """Commit an error log with `reason` for a trial that kills the worker running it (any executor); a file
    that cannot be committed gives `unwritten(spec, error)` (default `_unwritten`). With `log_time` "wall" its
    log times start now."""
    from scooplab.log.mcap_io import write_trial
    from scooplab.runner.trial import error_log

    try:
        log = error_log(protocol, spec, reason)
        anchor_log_time(log, log_time, time.time_ns())
        write_trial(rd.trial_path(run_dir, spec.trial_id), log)
    except (OSError, LogError) as e:
        return (unwritten or _unwritten)(spec, e)
    return {"trial_id": spec.trial_id, "outcome": "error", "reason": reason, "wall_time_s": 0.0,
            "note": f"{spec.trial_id}: {reason}; recorded as an error"}
