"""A study's Optuna storage: opening it, who runs which evaluation, and taking over a dead one's.

An evaluation stopped by Ctrl-C, a kill -9 or a dead machine stays RUNNING in the storage. The next start on
this host sees that its process is gone (`owner_is_dead`); for another host, that its heartbeat is older
than `GRACE_S`. Either way it is failed and enqueued again with the same values (`_Retry`). The retry keeps
the first attempt's number (`root_number`), so its directory, and the runner resumes the trials already
there. The budget counts evaluations, a retried one once (`counted`).
"""

from __future__ import annotations

import contextlib
import math
import os
import socket
import threading
import time
from pathlib import Path
from typing import Any

HEARTBEAT_S = 10   # a running evaluation's heartbeat in the storage
GRACE_S = 60       # a heartbeat this old marks an evaluation of another host as dead


def default_storage(study_dir: Path) -> str:
    return f"sqlite:///{Path(study_dir).resolve() / 'study.db'}"


def open_storage(url: str):
    """Optuna's RDB storage with the heartbeat and retry that resume relies on."""
    import optuna
    from optuna.storages import RDBStorage

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    kwargs = {"connect_args": {"timeout": 60}} if url.startswith("sqlite") else {}
    import warnings

    from sqlalchemy.exc import IntegrityError, OperationalError, ProgrammingError

    for attempt in range(5):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                warnings.simplefilter("ignore", FutureWarning)
                return RDBStorage(url, engine_kwargs=kwargs, heartbeat_interval=HEARTBEAT_S, grace_period=GRACE_S,
                                  heartbeat_stale_trial_callback=_Retry())
        except (IntegrityError, OperationalError, ProgrammingError) as e:
            # two processes starting one new study create its tables (and version rows) at the same moment:
            # the loser's "table ... already exists" / duplicate row goes away once the winner is done
            if attempt == 4 or not (isinstance(e, IntegrityError) or "already exists" in str(e)):
                raise
            time.sleep(0.1 * (attempt + 1))


class _Retry:
    """Optuna's RetryHeartbeatStaleTrialCallback, except that the retry does not inherit the dead owner: copied
    over, it made the retry look orphaned (so another process's `recover` failed it again, while the process that
    had just taken it ran it) in the moment between `ask` and the new owner being set."""

    def __call__(self, study, trial) -> None:
        import copy

        from optuna.storages import RetryHeartbeatStaleTrialCallback

        trial = copy.deepcopy(trial)
        trial.user_attrs = {k: v for k, v in trial.user_attrs.items() if k != "owner"}
        RetryHeartbeatStaleTrialCallback()(study, trial)


# -- owners and heartbeats -----------------------------------------------------------------------------------
def _start_ticks(pid: int) -> str | None:
    """A process's start time (clock ticks since boot, Linux): a pid reused later has another. None for a
    process that is gone, or has exited and waits for its parent to reap it (a zombie: state Z)."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            fields = f.read().rsplit(b")", 1)[1].split()
        return None if fields[0] == b"Z" else fields[19].decode()
    except (OSError, IndexError):
        return None


def owner_here() -> dict:
    return {"host": socket.gethostname(), "pid": os.getpid(), "start": _start_ticks(os.getpid())}


def owner_is_dead(owner: Any) -> bool:
    """True when `owner` ran on this host and its process is gone (another host's is judged by heartbeat)."""
    if not isinstance(owner, dict) or owner.get("host") != socket.gethostname():
        return False
    pid = owner.get("pid")
    if not isinstance(pid, int):
        return False
    start = _start_ticks(pid)
    return start is None or (owner.get("start") is not None and start != owner.get("start"))


class Heartbeat:
    """Records a running evaluation's heartbeat every HEARTBEAT_S on a daemon thread (a `with` block)."""

    def __init__(self, storage, trial_id: int):
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._beat, args=(storage, trial_id), daemon=True)

    def _beat(self, storage, trial_id):
        while not self._stop.is_set():
            with contextlib.suppress(Exception):  # the storage went away for a moment: the next beat retries
                storage.record_heartbeat(trial_id)
            self._stop.wait(HEARTBEAT_S)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(5)


# -- evaluations in the storage ----------------------------------------------------------------------------
def root_number(trial) -> int:
    """The evaluation a trial is (a retry has the first attempt's number)."""
    history = trial.system_attrs.get("retry_history") or []
    return int(history[0]) if history else int(trial.number)


def recover(study) -> int:
    """Fail and re-enqueue the running evaluations whose process is gone; returns how many."""
    import warnings

    import optuna
    from optuna.storages import fail_stale_trials
    from optuna.trial import TrialState

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        fail_stale_trials(study)  # another host's, by heartbeat
        n = 0
        for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
            if owner_is_dead(t.user_attrs.get("owner")):
                try:
                    won = study._storage.set_trial_state_values(t._trial_id, state=TrialState.FAIL)
                except optuna.exceptions.UpdateFinishedTrialError:
                    won = False  # another process got there first
                if won:
                    _Retry()(study, study._storage.get_trial(t._trial_id))
                    n += 1
    return n


def counted(study) -> tuple[int, int]:
    """(evaluations that count toward the budget: finished, pruned, running or queued; of them queued)."""
    from optuna.trial import TrialState

    last: dict[int, Any] = {}
    for t in study.get_trials(deepcopy=False):
        last[root_number(t)] = t  # trials come in number order: the last of a chain wins
    live = (TrialState.COMPLETE, TrialState.PRUNED, TrialState.RUNNING, TrialState.WAITING)
    n = sum(1 for t in last.values() if t.state in live)
    waiting = sum(1 for t in last.values() if t.state == TrialState.WAITING)
    return n, waiting


def best_of(study, direction: str):
    """The best finished, feasible evaluation (the first of equal values, as Optuna's best_trial), or None."""
    from optuna.trial import TrialState

    ok = [t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
          if "infeasible" not in t.user_attrs and t.value is not None and math.isfinite(t.value)]
    if not ok:
        return None
    sign = -1.0 if direction == "maximize" else 1.0
    return min(ok, key=lambda t: (sign * t.value, t.number))
