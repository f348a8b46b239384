"""The rig's side of the world link (:mod:`scooplab.hw.emulated_world`): the emulated world's arm, and its
ground truth, over one pty, every request under a deadline.

`WorldArm` is the arm interface of :mod:`scooplab.hw.arm` (speedl / stopl / tcp / kick / close) for the
carriage of the emulated scene; `WorldLink` also resets the scene for a trial and reads its truth, poses and
events. A reply that is late, malformed or an ``error`` line raises :class:`~scooplab.hw.deadline.HardwareError`
(a timeout: :class:`~scooplab.hw.deadline.HardwareTimeout`), which the rig plant turns into its emergency stop.
"""

from __future__ import annotations

import json
import math
import os
import select
import time
from typing import Any

from scooplab.hw.arm import UR10_ACC_MAX_M_S2, UR10_SPEED_MAX_M_S, check_motion
from scooplab.hw.deadline import HardwareError, HardwareTimeout

MAX_REPLY = 1 << 20  # bytes: a reply line longer than this is not the world's


class WorldLink:
    """Lines to and from the emulated world. ``timeout_s``: deadline of a request (a scene reset gets
    ``reset_timeout_s``: it rebuilds the PyBullet scene)."""

    def __init__(self, path: str, timeout_s: float = 0.05, reset_timeout_s: float = 10.0):
        try:
            self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as e:
            raise HardwareError(f"world link: cannot open {path}: {e.strerror}") from None
        self.path, self.timeout_s, self.reset_timeout_s = path, float(timeout_s), float(reset_timeout_s)
        self._buf = b""
        self.truth_fields: tuple[str, ...] = ()

    def send(self, line: str) -> None:
        data = (line + "\n").encode()
        deadline = time.monotonic() + self.timeout_s
        while data:
            try:
                data = data[os.write(self.fd, data):]
            except BlockingIOError:
                if not select.select([], [self.fd], [], max(0.0, deadline - time.monotonic()))[1]:
                    raise HardwareTimeout(f"world link: could not write {line.split()[0]!r} within "
                                          f"{self.timeout_s * 1e3:.0f} ms") from None
            except OSError as e:
                raise HardwareError(f"world link: write failed: {e.strerror}") from None

    def request(self, line: str, timeout_s: float | None = None) -> str:
        """Send one request, return its reply line (without ``\\n``); an ``error`` reply raises HardwareError."""
        return self.finish(self.begin(line, timeout_s))

    def begin(self, line: str, timeout_s: float | None = None) -> tuple[str, float, float]:
        """The sending half of :meth:`request` (the rig talks to the boards before :meth:`finish` reads). A reply
        left over from a request abandoned at its deadline is dropped first, never taken for this one's."""
        self._buf = b""
        try:
            while os.read(self.fd, 65536):
                pass
        except (BlockingIOError, OSError):
            pass
        start = time.monotonic()
        self.send(line)
        return line, start, self.timeout_s if timeout_s is None else timeout_s

    def finish(self, pending: tuple[str, float, float]) -> str:
        line, start, timeout = pending
        while b"\n" not in self._buf:
            left = start + timeout - time.monotonic()
            if left <= 0 or not select.select([self.fd], [], [], left)[0]:
                self._buf = b""
                raise HardwareTimeout(f"world link: no reply to {line.split()[0]!r} within {timeout * 1e3:.0f} ms")
            try:
                chunk = os.read(self.fd, 65536)
            except BlockingIOError:
                continue
            except OSError as e:
                raise HardwareError(f"world link: read failed: {e.strerror}") from None
            self._buf += chunk
            if len(self._buf) > MAX_REPLY:
                self._buf = b""
                raise HardwareError("world link: reply too long")
        reply, _, self._buf = self._buf.partition(b"\n")
        text = reply.decode("ascii", errors="replace")
        if text.startswith("error"):
            raise HardwareError(f"world link: {line.split()[0]!r} refused: {text[6:]}")
        return text

    def floats(self, line: str, n: int | None = None, pending=None) -> list[float]:
        reply = self.request(line) if pending is None else self.finish(pending)
        try:
            out = [float(w) for w in reply.split()]
        except ValueError:
            raise HardwareError(f"world link: {line!r}: not numbers: {reply[:60]!r}") from None
        if n is not None and len(out) != n:
            raise HardwareError(f"world link: {line!r}: {len(out)} numbers, expected {n}")
        return out

    # -- the scene ---------------------------------------------------------------------------------------
    def reset(self, params: dict[str, Any]) -> list[list]:
        """Rebuild the scene with these scene parameters; returns its bodies ([name, shape, size, rgba])."""
        reply = self.request("reset " + json.dumps(params), self.reset_timeout_s)
        try:
            info = json.loads(reply.removeprefix("ok "))
            self.truth_fields = tuple(info["truth_fields"])
            return info["bodies"]
        except (ValueError, KeyError, TypeError):
            raise HardwareError(f"world link: reset: malformed reply {reply[:60]!r}") from None

    def truth(self) -> dict[str, float]:
        return dict(zip(self.truth_fields, self.floats("truth", len(self.truth_fields)), strict=True))

    def state(self, pending=None) -> tuple[tuple[float, ...], dict[str, float], int]:
        """The arm's TCP (x, y, z, vx, vy, vz), the truth and the number of events waiting, in one round trip
        (``pending``: from ``begin("state")``, sent earlier)."""
        n = len(self.truth_fields)
        x = self.floats("state", 6 + n + 1, pending)
        if not all(math.isfinite(v) for v in x[:6]):
            raise HardwareError(f"world link: non-finite TCP {x[:6]}")
        return tuple(x[:6]), dict(zip(self.truth_fields, x[6:6 + n], strict=True)), int(x[-1])

    def poses(self) -> list[float]:
        return self.floats("poses")

    def events(self) -> list[tuple[str, dict]]:
        try:
            return [(str(k), dict(d)) for k, d in json.loads(self.request("events"))]
        except (ValueError, TypeError):
            raise HardwareError("world link: events: malformed reply") from None

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


class WorldArm:
    """The emulated scene's carriage as the rig's arm (speedL semantics, the simulation's own profile)."""

    def __init__(self, link: WorldLink, v_max: float = UR10_SPEED_MAX_M_S, a_max: float = UR10_ACC_MAX_M_S2):
        self.link, self.v_max, self.a_max = link, float(v_max), float(a_max)
        self.kicks = 0

    def speedl(self, v_xyz, acc: float) -> None:
        check_motion(v_xyz, acc, self.v_max, self.a_max)
        self.link.request("speedl " + " ".join(repr(float(c)) for c in (*v_xyz, acc)))

    def stopl(self, acc: float) -> None:
        check_motion((0.0, 0.0, 0.0), acc, self.v_max, self.a_max)
        self.link.request(f"stopl {float(acc)!r}")

    def tcp(self) -> tuple[float, float, float, float, float, float]:
        x = self.link.floats("tcp", 6)
        if not all(math.isfinite(v) for v in x):
            raise HardwareError(f"world link: non-finite TCP {x}")
        return tuple(x)

    def kick(self) -> None:
        self.link.send("kick")
        self.kicks += 1

    def close(self) -> None:
        pass  # the link is the plant's; it closes it
