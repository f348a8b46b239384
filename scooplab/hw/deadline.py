"""Every hardware call under a deadline, and the errors the rig layer raises.

Driver calls (ur_rtde's C++ methods, the odrive package's USB reads) can block forever and cannot be
interrupted from Python. `Deadline` runs them on one worker thread per device and stops *waiting* after the
timeout: the caller gets `HardwareTimeout` and can go on to the safety sequence (stop the arm, disarm the
hand); the device is then marked wedged and refuses further calls at once, since its worker may still be
stuck in the old one. The worker is a daemon thread, so a call stuck forever cannot keep the process from
exiting either.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from typing import Any


class HardwareError(Exception):
    """A rig device failed or answered something it should not have. str() is one line for the operator."""


class HardwareTimeout(HardwareError):
    """A device did not answer within its deadline."""


class _Call:
    def __init__(self, fn: Callable[..., Any], args: tuple):
        self.fn, self.args = fn, args
        self.done = threading.Event()
        self.result: Any = None
        self.error: BaseException | None = None


class Deadline:
    """Serialises one device's calls on a worker thread and bounds how long the caller waits for each."""

    def __init__(self, device: str, timeout_s: float):
        self.device = device
        self.timeout_s = float(timeout_s)
        self._jobs: queue.SimpleQueue[_Call | None] = queue.SimpleQueue()
        self._lock = threading.Lock()
        self.wedged: str | None = None  # why the device no longer takes calls
        self._closed = False
        self._worker = threading.Thread(target=self._serve, name=f"hw-{device}", daemon=True)
        self._worker.start()

    def _serve(self) -> None:
        while (job := self._jobs.get()) is not None:
            try:
                job.result = job.fn(*job.args)
            except BaseException as e:  # noqa: BLE001 - handed to the caller
                job.error = e
            job.done.set()

    def call(self, what: str, fn: Callable[..., Any], *args: Any, timeout_s: float | None = None) -> Any:
        """fn(*args) on the device's thread; its result, or HardwareTimeout / HardwareError (one line)."""
        with self._lock:
            if self._closed:
                raise HardwareError(f"{self.device}: refusing {what}: the connection is closed")
            if self.wedged is not None:
                raise HardwareError(f"{self.device}: refusing {what}: {self.wedged}")
            job = _Call(fn, args)
            self._jobs.put(job)
        limit = self.timeout_s if timeout_s is None else float(timeout_s)
        if not job.done.wait(limit):
            self.wedged = f"{what} did not return within {limit * 1e3:.0f} ms"
            raise HardwareTimeout(f"{self.device}: {self.wedged}")
        if job.error is None:
            return job.result
        if isinstance(job.error, HardwareError):
            raise job.error
        if not isinstance(job.error, Exception):  # KeyboardInterrupt / SystemExit inside a driver call
            raise job.error
        e = job.error
        raise HardwareError(f"{self.device}: {what} failed: {type(e).__name__}: {e}") from e

    def close(self) -> None:
        with self._lock:
            if not self._closed:
                self._closed = True
                self._jobs.put(None)
