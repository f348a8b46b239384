"""Every hardware call under a deadline, and the errors the rig layer raises.

Driver calls (ur_rtde's C++ methods, the odrive package's USB reads) can block forever and cannot be
interrupted from Python. `Deadline` runs them on one worker thread per device and stops *waiting* after the
timeout: the caller gets `HardwareTimeout` and can go on to the safety sequence (stop the arm, disarm the
hand); the device is then marked wedged and refuses further calls at once, since its worker may still be
stuck in the old one.
"""

from __future__ import annotations

import concurrent.futures as cf
import threading
from collections.abc import Callable
from typing import Any


class HardwareError(Exception):
    """A rig device failed or answered something it should not have. str() is one line for the operator."""


class HardwareTimeout(HardwareError):
    """A device did not answer within its deadline."""


class Deadline:
    """Serialises one device's calls on a worker thread and bounds how long the caller waits for each."""

    def __init__(self, device: str, timeout_s: float):
        self.device = device
        self.timeout_s = float(timeout_s)
        self._pool = cf.ThreadPoolExecutor(max_workers=1, thread_name_prefix=f"hw-{device}")
        self._lock = threading.Lock()
        self.wedged: str | None = None  # why the device no longer takes calls

    def call(self, what: str, fn: Callable[..., Any], *args: Any, timeout_s: float | None = None) -> Any:
        """fn(*args) on the device's thread; its result, or HardwareTimeout / HardwareError (one line)."""
        with self._lock:
            if self.wedged is not None:
                raise HardwareError(f"{self.device}: refusing {what}: {self.wedged}")
            future = self._pool.submit(fn, *args)
        limit = self.timeout_s if timeout_s is None else float(timeout_s)
        try:
            return future.result(timeout=limit)
        except cf.TimeoutError:
            self.wedged = f"{what} did not return within {limit * 1e3:.0f} ms"
            raise HardwareTimeout(f"{self.device}: {self.wedged}") from None
        except HardwareError:
            raise
        except Exception as e:  # a driver's own exception: name it, keep it on one line
            raise HardwareError(f"{self.device}: {what} failed: {type(e).__name__}: {e}") from e

    def close(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
