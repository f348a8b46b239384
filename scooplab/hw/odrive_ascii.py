"""ODrive boards over the ASCII protocol, in the rig's terms: :class:`OdriveAscii` (one board: typed ``r`` /
``w``, :meth:`OdriveAscii.write_verified`, pipelined feedback, the firmware version, a verified disarm) and
:class:`AsciiAxis` (one axis: set points in turns, gains, states, errors, the watchdog). The line level,
deadlines and reply matching are :class:`~scooplab.hw.ascii_link.AsciiLink`.
"""

from __future__ import annotations

import time

from scooplab.hw import ascii_protocol as ap
from scooplab.hw import odrive_enums as E
from scooplab.hw.ascii_link import AsciiLink, OdriveTimeout, SerialUnavailable
from scooplab.hw.ascii_protocol import AsciiProtocolError
from scooplab.hw.odrive_axis_common import _ERROR_PATHS, AxisErrors, AxisFault, AxisSetup, VerifyError

__all__ = ["AsciiAxis", "AsciiLink", "AxisErrors", "AxisFault", "OdriveAscii", "OdriveTimeout", "SerialUnavailable",
           "VerifyError"]


class OdriveAscii:
    """One ODrive board over the ASCII protocol; a context manager that closes the port.

    Args:
        port: device path.
        timeout_s: default deadline per exchange, s.
        with_checksum: checksum every line (refused on fw 0.5.2, whose checksummed replies have no line end).
        verify_firmware: read the firmware version at once and refuse anything but 0.5.x (the property paths
            used here are 0.5's).
        **link: further :class:`AsciiLink` arguments.
    """

    def __init__(self, port: str, *, timeout_s: float = 0.1, with_checksum: bool = False,
                 verify_firmware: bool = True, **link):
        # The version is read without checksums: on 0.5.2 a checksummed reply would never end.
        self.link = AsciiLink(port, timeout_s=timeout_s, with_checksum=False, **link)
        self.port = self.name = port
        self.fw_version: tuple[int, int, int] | None = None
        try:
            if verify_firmware or with_checksum:
                self.fw_version = self.firmware_version()
                if self.fw_version[:2] != (0, 5):
                    raise AsciiProtocolError(f"{port}: firmware {self.fw_version} is not 0.5.x")
                if with_checksum and self.fw_version == (0, 5, 2):
                    raise AsciiProtocolError(f"{port}: fw 0.5.2 sends checksummed replies without a line end; "
                                             "use with_checksum=False")
        except BaseException:
            self.link.close()
            raise
        self.link.with_checksum = bool(with_checksum)
        self.axes = (AsciiAxis(self, 0), AsciiAxis(self, 1))

    def __enter__(self) -> OdriveAscii:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self.link.close()

    # --- properties -------------------------------------------------------------------------------------
    def read(self, path: str, *, timeout_s: float | None = None) -> str:
        """``r path``: the reply text (at most 9 characters)."""
        return self.link.request(ap.cmd_read(path), timeout_s=timeout_s)

    def read_float(self, path: str, *, timeout_s: float | None = None) -> float:
        cmd = ap.cmd_read(path)
        return ap.parse_float(self.link.request(cmd, timeout_s=timeout_s), cmd)

    def read_floats(self, paths: list[str], *, timeout_s: float | None = None) -> list[float]:
        """Several ``r path`` pipelined in one round trip."""
        cmds = [ap.cmd_read(p) for p in paths]
        return [ap.parse_float(t, c) for t, c in zip(self.link.exchange(cmds, timeout_s=timeout_s), cmds, strict=True)]

    def read_int(self, path: str, *, timeout_s: float | None = None) -> int:
        cmd = ap.cmd_read(path)
        return ap.parse_int(self.link.request(cmd, timeout_s=timeout_s), cmd)

    def read_bool(self, path: str, *, timeout_s: float | None = None) -> bool:
        cmd = ap.cmd_read(path)
        return ap.parse_bool(self.link.request(cmd, timeout_s=timeout_s), cmd)

    def write(self, path: str, value: float | int | bool) -> None:
        """``w path value``: silent; a rejection surfaces at the next exchange."""
        self.link.send(ap.cmd_write(path, value))

    def write_verified(self, path: str, value: float | int | bool, *, timeout_s: float | None = None) -> str:
        """``w`` then ``r`` of ``path`` in one round trip; the read-back text.

        Floats match at the precision of the reply (:func:`~scooplab.hw.ascii_protocol.readback_matches`).
        Not for properties the board changes by itself (``requested_state`` reads back 0: use
        :meth:`AsciiAxis.request_state`).

        Raises:
            VerifyError: the board holds another value.
            DeviceReplyError: the board rejected the write or the read.
        """
        w, r = ap.cmd_write(path, value), ap.cmd_read(path)
        text = self.link.exchange([r], silent_first=(w,), timeout_s=timeout_s)[0]
        if not ap.readback_matches(value, text):
            raise VerifyError(f"{self.port}: wrote {path} = {ap.format_value(value)}, board holds {text}")
        return text

    # --- board ------------------------------------------------------------------------------------------
    def firmware_version(self) -> tuple[int, int, int]:
        """``(major, minor, revision)`` from ``fw_version_*``, in one round trip."""
        cmds = [ap.cmd_read(f"fw_version_{k}") for k in ("major", "minor", "revision")]
        texts = self.link.exchange(cmds)
        return tuple(ap.parse_int(t, c) for t, c in zip(texts, cmds, strict=True))

    def disarm(self, *, timeout_s: float | None = None, poll_s: float = 0.002) -> None:
        """Both axes to IDLE: both requests in one write (no round trip, no resync wait), then ``current_state``
        polled until both are IDLE (the board takes a request at its next control tick).

        Raises:
            AxisFault: an axis still armed at the deadline.
            OdriveTimeout: the board does not answer the check (the requests may still have arrived).
        """
        limit = self.link.timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + limit
        self.link.send(*(ap.cmd_write(f"axis{a}.requested_state", E.AXIS_STATE_IDLE) for a in (0, 1)),
                       timeout_s=limit)
        cmds = [ap.cmd_read(f"axis{a}.current_state") for a in (0, 1)]
        while True:
            texts = self.link.exchange(cmds, timeout_s=max(0.0, deadline - time.monotonic()))
            states = [ap.parse_int(t, c) for t, c in zip(texts, cmds, strict=True)]
            if all(st == E.AXIS_STATE_IDLE for st in states):
                return
            if time.monotonic() + poll_s >= deadline:
                raise AxisFault(f"{self.port}: still armed {limit * 1e3:.0f} ms after the disarm request "
                                f"(states {states})")
            time.sleep(poll_s)

    def feedback(self, axes: tuple[int, ...] = (0, 1), *, timeout_s: float | None = None) -> list[tuple[float, float]]:
        """``f`` of each axis, pipelined in one round trip: ``[(pos turns, vel turns/s), ...]``."""
        return self.feedback_finish(self.feedback_begin(axes, timeout_s=timeout_s))

    def feedback_begin(self, axes: tuple[int, ...] = (0, 1), *, timeout_s: float | None = None):
        """Send :meth:`feedback`'s requests; :meth:`feedback_finish` reads them (another board's meanwhile)."""
        return self.link.begin([ap.cmd_feedback(a) for a in axes], timeout_s=timeout_s)

    def feedback_finish(self, pending) -> list[tuple[float, float]]:
        texts = self.link.finish(pending)
        return [ap.parse_feedback(t, c) for t, c in zip(texts, pending[0], strict=True)]


class AsciiAxis(AxisSetup):
    """One axis of an :class:`OdriveAscii` board (``axis0`` / ``axis1``). Units: turns, turns/s, Nm, rad/s."""

    def __init__(self, board: OdriveAscii, index: int):
        self.board = board
        self.index = ap.check_axis(index)

    def path(self, leaf: str) -> str:
        """``axisN.leaf``."""
        return f"axis{self.index}.{leaf}"

    # --- streaming --------------------------------------------------------------------------------------
    def set_input_pos(self, pos_turns: float, vel_ff_turns_s: float | None = None,
                      torque_ff_nm: float | None = None) -> None:
        """``p``: position set point (turns) and optional feed-forwards; feeds the watchdog; no round trip."""
        self.board.link.send(ap.cmd_position(self.index, pos_turns, vel_ff_turns_s, torque_ff_nm))

    def feedback(self, *, timeout_s: float | None = None) -> tuple[float, float]:
        """``f``: (pos_estimate turns, vel_estimate turns/s)."""
        return self.board.feedback((self.index,), timeout_s=timeout_s)[0]

    def feed_watchdog(self) -> None:
        """``u``: feed the watchdog without touching the set points."""
        self.board.link.send(ap.cmd_watchdog_feed(self.index))

    def errors(self) -> AxisErrors:
        """The four error words, in one round trip."""
        cmds = [ap.cmd_read(self.path(p)) for p in _ERROR_PATHS]
        texts = self.board.link.exchange(cmds)
        return AxisErrors(*(ap.parse_int(t, c) for t, c in zip(texts, cmds, strict=True)))

    def clear_errors(self, *, settle_s: float = 0.005) -> None:
        """Write 0 to the four error words, wait ``settle_s``, check they read 0 (fw 0.5.1 has no clear_errors
        over ASCII). The wait lets a cause that persists (a lost encoder) set its error again: the board
        re-checks every control tick, so an immediate read could report a clear that does not hold."""
        for p in _ERROR_PATHS:
            self.board.write(self.path(p), 0)
        time.sleep(settle_s)
        errors = self.errors()
        if errors.any:
            raise AxisFault(f"{self.board.port} axis{self.index}: errors persist after clearing "
                            f"({errors.describe()})", errors)
