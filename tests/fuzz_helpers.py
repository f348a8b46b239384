"""A guard for the fuzz tests that turns a hang (spinning or waiting) into a failure."""

from __future__ import annotations

import signal
from contextlib import contextmanager


class Hang(BaseException):
    """Raised by `time_limit`: a BaseException, so that no `except Exception` under test can swallow it."""


@contextmanager
def time_limit(cpu_s: float):
    """Raise Hang after `cpu_s` of this process's CPU time (so that a loaded machine does not trip it), or
    after ten times that of wall time (a hang that waits rather than spins)."""
    def expire(signum, frame):
        raise Hang(f"took more than {cpu_s} s of CPU time, or {10 * cpu_s} s")

    previous = {sig: signal.signal(sig, expire) for sig in (signal.SIGPROF, signal.SIGALRM)}
    signal.setitimer(signal.ITIMER_PROF, cpu_s)
    signal.setitimer(signal.ITIMER_REAL, 10 * cpu_s)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.setitimer(signal.ITIMER_REAL, 0)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
