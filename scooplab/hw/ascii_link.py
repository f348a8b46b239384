"""Lines to and from one ODrive over a serial port (USB CDC ``/dev/ttyACM*``, a UART, or the emulator's pty),
with pyserial: every exchange under a deadline, optional checksums, and replies kept matched to requests.

Matching replies. The board answers lines in order, at most one reply line each (``i`` and ``h`` aside).
Silent commands (``w``, ``p``, ``v``, ``c``, ``u``) reply only with an error text, so an error line that arrives
while one is unaccounted for may belong to it or to the request: the link reads on until a value line (the
board has caught up: every error before it was a silent command's) or until one error more than there are
silent commands (the last one is the request's). A silent command's error is raised as
:class:`~scooplab.hw.ascii_protocol.DeviceReplyError` by the next exchange, naming the candidates.

After a timeout a late reply may still come: the link is then marked stale, and the next exchange first
drains the line until it has been quiet for ``resync_quiet_s`` (half the deadline by default), within its
own deadline. A reply later than that could still be taken for a newer one, which is why a timeout is a
fault for the caller (the rig's safety layer stops the arm and disarms), never a reason to retry blindly.
Silent sends never wait for the resync, so a disarm goes out at once.
"""

from __future__ import annotations

import collections
import contextlib
import time

from scooplab.hw import ascii_protocol as ap
from scooplab.hw.ascii_protocol import AsciiProtocolError, DeviceReplyError
from scooplab.hw.deadline import HardwareError, HardwareTimeout

__all__ = ["AsciiLink", "OdriveTimeout", "SerialUnavailable"]


class OdriveTimeout(HardwareTimeout):
    """No complete reply (or no room to write) within the deadline. ``elapsed_s``: how long it waited."""

    def __init__(self, message: str, elapsed_s: float):
        super().__init__(message)
        self.elapsed_s = elapsed_s


class SerialUnavailable(HardwareError):
    """pyserial is missing, or the port cannot be opened or has gone away."""


def _serial_module():
    try:
        import serial
    except ImportError:
        raise SerialUnavailable("the ODrive ASCII transport needs pyserial: pip install -e '.[rig]'") from None
    return serial


class AsciiLink:
    """One serial port: command lines out, reply lines in, each exchange under a deadline.

    Args:
        port: device path (``/dev/ttyACM0``, an emulator's ``paths[i]``).
        timeout_s: default deadline of an exchange (write + every reply), s; also pyserial's write timeout.
        with_checksum: append ``*N`` to every line (the board then checksums its replies).
        baudrate: for a UART (USB CDC and ptys ignore it), the firmware's default 115200.
        poll_s: read granularity, s: a deadline is noticed within it (replies are taken as soon as they arrive).
        resync_quiet_s: after a timeout, how long the line must stay quiet before the next exchange, s
            (default: half of ``timeout_s``).
        serial_factory: builds the port object (default ``serial.Serial``), for tests.
    """

    def __init__(self, port: str, *, timeout_s: float = 0.1, with_checksum: bool = False, baudrate: int = 115200,
                 poll_s: float = 0.002, resync_quiet_s: float | None = None, serial_factory=None):
        self.port = port
        self.timeout_s = float(timeout_s)
        self.with_checksum = bool(with_checksum)
        self.resync_quiet_s = 0.5 * self.timeout_s if resync_quiet_s is None else float(resync_quiet_s)
        factory = serial_factory
        if factory is None:
            serial = _serial_module()
            factory = serial.Serial
            self._serial_errors: tuple[type[BaseException], ...] = (serial.SerialException, OSError)
            self._write_timeout_error: type[BaseException] = serial.SerialTimeoutException
        else:
            self._serial_errors, self._write_timeout_error = (OSError,), TimeoutError
        try:
            self._ser = factory(port, baudrate=baudrate, timeout=poll_s, write_timeout=self.timeout_s)
        except self._serial_errors as e:
            raise SerialUnavailable(f"{port}: cannot open: {e}") from None
        self._rx = bytearray()
        self._stale = False
        self._open = False  # between begin() and finish()
        self._silent = 0       # silent commands sent since the board was last known to have caught up
        self._silent_recent: collections.deque[str] = collections.deque(maxlen=4)  # for messages
        self._silent_errors: list[str] = []
        self._silent_candidates = ""

    # --- public -----------------------------------------------------------------------------------------
    def send(self, *commands: str, timeout_s: float | None = None) -> None:
        """Send silent commands (``w``, ``p``, ``v``, ``c``, ``u``): no reply unless they fail."""
        deadline = time.monotonic() + (self.timeout_s if timeout_s is None else timeout_s)
        self._write(commands, deadline)
        self._note_silent(commands)

    def request(self, command: str, *, timeout_s: float | None = None) -> str:
        """Send ``command`` and return its reply text; :class:`DeviceReplyError` for the board's error texts."""
        return self.exchange([command], timeout_s=timeout_s)[0]

    def exchange(self, commands: list[str], *, silent_first: tuple[str, ...] = (),
                 timeout_s: float | None = None) -> list[str]:
        """Send ``silent_first`` then ``commands`` in one write; the reply text of each command, in order.

        Raises:
            OdriveTimeout: a reply missing at the deadline.
            DeviceReplyError: the board rejected a command (this one or an earlier silent one).
            AsciiProtocolError: a malformed reply.
            SerialUnavailable: the port failed.
        """
        return self.finish(self.begin(commands, silent_first=silent_first, timeout_s=timeout_s))

    def begin(self, commands: list[str], *, silent_first: tuple[str, ...] = (),
              timeout_s: float | None = None) -> tuple[list[str], float, float]:
        """The sending half of :meth:`exchange`; :meth:`finish` takes the replies. Between the two the caller may
        talk to other devices, so requests to several boards are answered in parallel (one round trip, not
        one per board). Nothing else may use this link in between."""
        start = time.monotonic()
        deadline = start + (self.timeout_s if timeout_s is None else timeout_s)
        if self._stale or self._open:  # an exchange abandoned between begin and finish: its replies may come
            self._resync(deadline, start)
        self._take_early_lines()
        self._write(silent_first + tuple(commands), deadline)
        self._note_silent(silent_first)
        self._open = True
        return list(commands), deadline, start

    def finish(self, pending: tuple[list[str], float, float]) -> list[str]:
        """The receiving half of :meth:`exchange`: the reply text of each command :meth:`begin` sent."""
        commands, deadline, start = pending
        self._open = False
        replies: list[str] = []
        try:
            for c in commands:
                replies.append(self._reply_to(c, deadline, start))
        except HardwareError as e:
            # Replies of the commands after this one may still come: drain them before the next exchange.
            if not (isinstance(e, DeviceReplyError) and len(replies) == len(commands) - 1):
                self._stale = True
            raise
        if self._silent_errors:
            raise self._silent_error()
        return replies

    def close(self) -> None:
        with contextlib.suppress(*self._serial_errors):
            self._ser.close()

    # --- internals --------------------------------------------------------------------------------------
    def _note_silent(self, commands) -> None:
        self._silent += len(commands)
        self._silent_recent.extend(commands)

    def _caught_up(self) -> None:
        self._silent = 0
        self._silent_recent.clear()

    def _candidates(self) -> str:
        return f"one of {list(self._silent_recent)}" if self._silent_recent else "sent before"

    def _write(self, commands, deadline: float) -> None:
        data = b"".join(ap.encode_line(c, with_checksum=self.with_checksum) for c in commands)
        if time.monotonic() > deadline:
            raise OdriveTimeout(f"{self.port}: no time left to send {commands[0]!r}", 0.0)
        try:
            self._ser.write(data)
        except self._write_timeout_error:
            self._stale = True   # part of the data may have gone out
            raise OdriveTimeout(f"{self.port}: could not send {commands[0]!r} within {self.timeout_s * 1e3:.0f} ms",
                                self.timeout_s) from None
        except self._serial_errors as e:
            raise SerialUnavailable(f"{self.port}: write failed: {e}") from None

    def _fill(self) -> None:
        """Read what has arrived (waiting at most poll_s for the first byte)."""
        try:
            chunk = self._ser.read(1)
            if chunk:
                waiting = self._ser.in_waiting
                chunk += self._ser.read(waiting) if waiting else b""
        except self._serial_errors as e:
            raise SerialUnavailable(f"{self.port}: read failed: {e}") from None
        self._rx += chunk
        if len(self._rx) > 4 * ap.MAX_REPLY_BYTES and b"\n" not in self._rx:
            self._rx.clear()
            raise AsciiProtocolError(f"{self.port}: {4 * ap.MAX_REPLY_BYTES} bytes without a line end")

    def _next_line(self, deadline: float) -> bytes | None:
        """The next reply line, or None at the deadline."""
        while True:
            end = self._rx.find(b"\n")
            if end >= 0:
                line = bytes(self._rx[:end + 1])
                del self._rx[:end + 1]
                return line
            if time.monotonic() >= deadline:
                return None
            self._fill()

    def _decode(self, line: bytes) -> str:
        return ap.decode_reply(line, with_checksum=self.with_checksum)

    def _reply_to(self, command: str, deadline: float, start: float) -> str:
        errors: list[str] = []
        while True:
            line = self._next_line(deadline)
            if line is None:
                self._stale = True
                elapsed = time.monotonic() - start
                if errors:   # the request's own error may be among them: it failed either way
                    message = (f"{self.port}: board answered {errors} to {command!r} or to the silent commands "
                               f"{self._candidates()}")
                    self._caught_up()
                    raise DeviceReplyError(message, errors[-1])
                raise OdriveTimeout(f"{self.port}: no reply to {command!r} within {elapsed * 1e3:.0f} ms", elapsed)
            text = self._decode(line)
            if not ap.is_error_reply(text):
                if errors:
                    self._silent_errors.extend(errors)
                    self._silent_candidates = self._candidates()
                self._caught_up()                 # the board has handled everything sent before
                return text
            if len(errors) >= self._silent:       # more errors than silent commands: this one is the request's
                earlier = f" (and {errors} to silent commands {self._candidates()})" if errors else ""
                self._caught_up()
                self._silent_errors.clear()
                raise DeviceReplyError(f"{self.port}: board answered {text!r} to {command!r}{earlier}", text)
            errors.append(text)

    def _take_early_lines(self) -> None:
        """Lines already here before a request: errors of silent commands (anything else is a protocol fault)."""
        try:
            waiting = self._ser.in_waiting
            if waiting:
                self._rx += self._ser.read(waiting)
        except self._serial_errors as e:
            raise SerialUnavailable(f"{self.port}: read failed: {e}") from None
        while b"\n" in self._rx:
            text = self._decode(self._next_line(0.0))
            if not ap.is_error_reply(text):
                raise AsciiProtocolError(f"{self.port}: unsolicited reply {text!r}")
            self._silent_errors.append(text)
            self._silent_candidates = self._candidates()
            self._silent = max(0, self._silent - 1)

    def _silent_error(self) -> DeviceReplyError:
        texts, self._silent_errors = self._silent_errors, []
        return DeviceReplyError(f"{self.port}: board answered {texts} to earlier silent commands "
                                f"({self._silent_candidates})", texts[-1])

    def _resync(self, deadline: float, start: float) -> None:
        """Drop whatever arrives until the line has been quiet for resync_quiet_s (after a timeout)."""
        self._rx.clear()
        quiet_since = time.monotonic()
        while time.monotonic() - quiet_since < self.resync_quiet_s:
            if time.monotonic() >= deadline:
                elapsed = time.monotonic() - start
                raise OdriveTimeout(f"{self.port}: line not quiet within {elapsed * 1e3:.0f} ms after a timeout",
                                    elapsed)
            self._fill()
            if self._rx:
                self._rx.clear()
                quiet_since = time.monotonic()
        self._stale = self._open = False
        self._caught_up()
        self._silent_errors.clear()
