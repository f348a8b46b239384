"""ODrive boards over USB with the ``odrive`` package (0.5.x), in the rig's terms: :class:`OdriveUsb` (one board)
and :class:`UsbAxis` (one axis), with the public API of :class:`~scooplab.hw.odrive_ascii.OdriveAscii` /
:class:`~scooplab.hw.odrive_ascii.AsciiAxis`: the same method names, arguments, units, return types and
exceptions, so the hand adapter can take either transport (``tests/test_hw_usb.py`` keeps the two in step).

The device object. ``odrive.find_any`` returns an object whose attributes are the firmware's property tree, built
by libfibre from the JSON the board sends at connect time (fw 0.5.1 .. 0.5.6, ``Firmware/odrive-interface.yaml``):
reading ``dev.axis0.encoder.pos_estimate`` or writing ``dev.axis0.controller.input_pos`` is one synchronous USB
exchange; ``dev.axis0.watchdog_feed()`` a remote function call. An unknown attribute raises AttributeError, a write
to a read-only property ``Exception("this attribute cannot be written to")``, a value the property's codec cannot
pack a TypeError / ValueError / OverflowError / struct.error, and a board that has gone away either
``fibre.ObjectLostError`` (during a call) or AttributeError on every attribute (libfibre turns lost objects into
``EmptyInterface``).

Deadlines. The package's synchronous calls can block forever, so every read, write and call runs on the board's
:class:`~scooplab.hw.deadline.Deadline` thread, several of them per deadline where ASCII needs one round trip
(feedback of both axes, the four error words, write + read-back). A call that overruns raises
:class:`~scooplab.hw.ascii_link.OdriveTimeout` at the deadline and *wedges* the board: its worker may still be
stuck in the driver, so every later call is refused at once (``HardwareError``), disarm included, and the safety
layer goes on to the next board. (The ASCII link instead resynchronises: a serial line can be drained, a stuck
driver call cannot.) A lost device raises :class:`UsbUnavailable` and is refused from then on too.

Exceptions, as over ASCII: ``OdriveTimeout`` (a ``HardwareTimeout``), :class:`~scooplab.hw.odrive_ascii.VerifyError`,
:class:`~scooplab.hw.odrive_axis_common.AxisFault`, :class:`~scooplab.hw.ascii_protocol.DeviceReplyError` with the reply
the ASCII firmware would give (``invalid property``: no such path, or an object / function; ``not implemented``:
read-only, or a value the property cannot hold), :class:`~scooplab.hw.ascii_protocol.AsciiProtocolError` for a value
of the wrong kind (``read_int`` of a float), ``ValueError`` for a malformed path or a non-finite value (before
anything is sent), and :class:`UsbUnavailable` where ASCII has ``SerialUnavailable`` (package or libusb missing, no
board found, device lost). Every message is one line.

Differences that remain: :meth:`OdriveUsb.write` is a round trip (a rejected write raises at once; over ASCII
``w`` is silent and its error surfaces at the next exchange); reads return the full value (``read_int`` of the
48-bit ``serial_number`` works; ASCII's ``r`` keeps 9 characters); the text of :meth:`OdriveUsb.read` is formatted
as the firmware's ``r`` would print it (``%f``, ``1``/``0``), without the 9-character cut. There is no ``link``
(the board object is ``device``) and no ``with_checksum``.
"""

from __future__ import annotations

import asyncio
import importlib
import math
import struct
import threading
import time
from collections.abc import Callable
from typing import Any

from scooplab.hw import ascii_protocol as ap
from scooplab.hw import odrive_enums as E
from scooplab.hw.ascii_link import OdriveTimeout
from scooplab.hw.ascii_protocol import AsciiProtocolError, DeviceReplyError
from scooplab.hw.deadline import Deadline, HardwareError, HardwareTimeout
from scooplab.hw.odrive_axis_common import _ERROR_PATHS, AxisErrors, AxisFault, AxisSetup, VerifyError

__all__ = ["AxisErrors", "AxisFault", "OdriveTimeout", "OdriveUsb", "UsbAxis", "UsbUnavailable", "VerifyError"]

INSTALL_HINT = "pip install -e '.[rig]' (and libusb-1.0)"
MIN_CHECK_S = 0.005                  # no state check started with less left (a USB FS exchange takes ~1 ms)
ODRIVE_PACKAGE_SERIES = "0.5."       # fw 0.5.x boards need the 0.5 tools (pyproject pins odrive>=0.5,<0.6)

_VALUE_TYPES = (bool, int, float)
_CODEC_ERRORS = (TypeError, ValueError, OverflowError, struct.error)   # libfibre's StructCodec.serialize
_READ_ONLY_TEXT = "cannot be written to"                               # libfibre's RemoteAttribute.__set__


class UsbUnavailable(HardwareError):
    """The odrive package or libusb is missing, no board answered discovery, or the board has gone away."""


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__


def _odrive_modules():
    """``(odrive, fibre)``, imported on first use. ``fibre`` is the copy the odrive package ships (it puts it on
    sys.path); its ``Event`` is the only cancellation token ``find_any`` takes."""
    try:
        odrive = importlib.import_module("odrive")
        fibre = importlib.import_module("fibre")
    except (ImportError, OSError) as e:   # OSError: libfibre's ctypes load without libusb-1.0.so
        raise UsbUnavailable(f"the ODrive USB transport needs the odrive package 0.5.x and libusb: {INSTALL_HINT} "
                             f"({type(e).__name__}: {_one_line(e)})") from None
    version = str(getattr(odrive, "__version__", ""))
    if not version.startswith(ODRIVE_PACKAGE_SERIES):
        raise UsbUnavailable(f"odrive {version or '(unknown version)'} is installed; fw 0.5.x boards need "
                             f"odrive 0.5.x: {INSTALL_HINT}")
    return odrive, fibre


def _serial_text(serial_number: str | int) -> str:
    """The serial number as ``find_any`` compares it: upper-case hex without padding (odrivetool's form)."""
    if isinstance(serial_number, bool) or not isinstance(serial_number, int | str):
        raise ValueError(f"serial_number must be the hex text odrivetool shows or an int, got {serial_number!r}")
    if isinstance(serial_number, int):
        return format(serial_number, "X")
    text = serial_number.strip().upper().removeprefix("0X")
    if not text or any(c not in "0123456789ABCDEF" for c in text):
        raise ValueError(f"serial_number {serial_number!r} is not hex (odrivetool shows e.g. 2087377E3548)")
    return text.lstrip("0") or "0"


def _text(value: bool | int | float) -> str:
    """A value as the firmware's ``r`` prints it (bools 1/0, integers in decimal, floats ``%f``), uncut."""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int):
        return str(value)
    return f"{value:f}"


def _holds(written: bool | int | float, got: bool | int | float) -> bool:
    """Whether the board holds ``written``: exact, a float property at float32 (the codec packs ``<f``)."""
    if isinstance(got, float):
        want = ap.float32(float(written))
        return got == want or (math.isnan(got) and math.isnan(want))
    return got == written   # int and bool properties; True == 1, and int(3.5) == 3 != 3.5 shows a truncation


class OdriveUsb:
    """One ODrive board over USB; a context manager that releases its deadline thread.

    Args:
        device: the object ``odrive.find_any`` returned (or a stand-in with the same attribute tree, for tests);
            :meth:`connect` finds one.
        timeout_s: default deadline per call (one or a few USB exchanges), s.
        verify_firmware: read the firmware version at once and refuse anything but 0.5.x (the property paths
            used here are 0.5's).
        name: for messages and the safety log (default ``odrive-<serial hex>``, read from the board).
    """

    def __init__(self, device: Any, *, timeout_s: float = 0.1, verify_firmware: bool = True,
                 name: str | None = None):
        self.device = device
        self.timeout_s = float(timeout_s)
        self.port = self.name = name or "odrive-usb"
        self.fw_version: tuple[int, int, int] | None = None
        self.serial_number: str | None = None
        self._dl = Deadline(self.name, self.timeout_s)
        self._parents: dict[str, Any] = {}   # resolved parent objects by path (touched on the worker thread only)
        self._lost: str | None = None
        self._closed = False
        try:
            if name is None:
                self.serial_number = format(self.read_int("serial_number"), "X")
                self.port = self.name = self._dl.device = f"odrive-{self.serial_number}"
            if verify_firmware:
                self.fw_version = self.firmware_version()
                if self.fw_version[:2] != (0, 5):
                    raise AsciiProtocolError(f"{self.port}: firmware {self.fw_version} is not 0.5.x")
        except BaseException:
            self.close()
            raise
        self.axes = (UsbAxis(self, 0), UsbAxis(self, 1))

    @classmethod
    def connect(cls, serial_number: str | int | None = None, timeout_s: float = 5.0, *, call_timeout_s: float = 0.1,
                verify_firmware: bool = True) -> OdriveUsb:
        """Find the board (``serial_number``: the hex text odrivetool shows, or an int; None: the first one) and
        open it with per-call deadlines of ``call_timeout_s``.

        ``find_any`` is given a cancellation token set after ``timeout_s`` instead of its ``timeout``: in odrive
        0.5.4 that argument makes it spin at full CPU and never return when no board matches (it waits
        ``min(0, remaining)``).

        Raises:
            UsbUnavailable: the package or libusb is missing, or no matching board answered within ``timeout_s``.
        """
        odrive, fibre = _odrive_modules()
        want = None if serial_number is None else _serial_text(serial_number)
        token = fibre.Event()
        timer = threading.Timer(float(timeout_s), token.set)
        timer.daemon = True
        finder = Deadline("odrive-usb-discovery", float(timeout_s) + 1.0)
        what = "no ODrive" + (f" with serial number {want}" if want else "")
        try:
            timer.start()
            dev = finder.call("find_any", lambda: odrive.find_any(serial_number=want, cancellation_token=token))
        except HardwareError as e:
            raise UsbUnavailable(f"{what} found: {_one_line(e)}") from None
        finally:
            timer.cancel()
            finder.close()
        if dev is None:
            raise UsbUnavailable(f"{what} found on USB within {float(timeout_s):g} s (plugged in and powered? "
                                 "udev rule for 1209:0d32?)")
        board = cls(dev, timeout_s=call_timeout_s, verify_firmware=verify_firmware,
                    name=None if want is None else f"odrive-{want}")
        board.serial_number = board.serial_number or want
        return board

    def __enter__(self) -> OdriveUsb:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._closed = True
        self._dl.close()

    # --- properties -------------------------------------------------------------------------------------
    def read(self, path: str, *, timeout_s: float | None = None) -> str:
        """The value of ``path`` as the firmware's ``r`` prints it (``24.000000``, ``8``, ``1``)."""
        return _text(self._read(path, timeout_s))

    def read_float(self, path: str, *, timeout_s: float | None = None) -> float:
        return float(self._read(path, timeout_s))

    def read_floats(self, paths: list[str], *, timeout_s: float | None = None) -> list[float]:
        """Several reads, each under its own deadline (USB has no pipelining to gain)."""
        return [self.read_float(p, timeout_s=timeout_s) for p in paths]

    def read_int(self, path: str, *, timeout_s: float | None = None) -> int:
        value = self._read(path, timeout_s)
        if isinstance(value, float):
            raise AsciiProtocolError(f"{self.port}: {path} is {value:f}, not an integer")
        return int(value)

    def read_bool(self, path: str, *, timeout_s: float | None = None) -> bool:
        value = self._read(path, timeout_s)
        if isinstance(value, float) or value not in (0, 1):
            raise AsciiProtocolError(f"{self.port}: {path} is {_text(value)}, not a bool (0 or 1)")
        return bool(value)

    def write(self, path: str, value: float | int | bool) -> None:
        """Write ``path``: one USB exchange; a rejection raises here (over ASCII at the next exchange)."""
        self._check_write(path, value)
        self._run(f"write {path}", lambda: self._set(path, value))

    def write_verified(self, path: str, value: float | int | bool, *, timeout_s: float | None = None) -> str:
        """Write then read back ``path`` under one deadline; the read-back as text (as :meth:`read`).

        Floats match at float32 exactly; a float written to an integer property fails (the codec truncates).
        Not for properties the board changes by itself (``requested_state`` reads back 0: use
        :meth:`UsbAxis.request_state`).

        Raises:
            VerifyError: the board holds another value.
            DeviceReplyError: no such property, read-only, or a value it cannot hold.
        """
        self._check_write(path, value)

        def write_read():
            self._set(path, value)
            return self._get(path)

        got = self._run(f"write_verified {path}", write_read, timeout_s)
        if not _holds(value, got):
            raise VerifyError(f"{self.port}: wrote {path} = {ap.format_value(value)}, board holds {_text(got)}")
        return _text(got)

    # --- board ------------------------------------------------------------------------------------------
    def firmware_version(self) -> tuple[int, int, int]:
        """``(major, minor, revision)`` from ``fw_version_*``, under one deadline."""
        paths = [f"fw_version_{k}" for k in ("major", "minor", "revision")]
        values = self._run("read fw_version_*", lambda: [self._get(p) for p in paths])
        return tuple(int(v) for v in values)

    def disarm(self, *, timeout_s: float | None = None, poll_s: float = 0.002) -> None:
        """Both axes to IDLE (both requests under one deadline, axis1's even if axis0's fails), then
        ``current_state`` polled until both are IDLE (the board takes a request at its next control tick), all
        within ``timeout_s``. No check is started with less than ``min(MIN_CHECK_S, timeout_s / 4)`` left: one cut
        short by its deadline would wedge a board that is merely slow.

        Raises:
            AxisFault: an axis still armed at the deadline.
            OdriveTimeout: the board does not answer (it is then wedged); HardwareError: already wedged or lost.
        """
        limit = self.timeout_s if timeout_s is None else float(timeout_s)
        start = time.monotonic()
        deadline = start + limit

        def request_idle():
            failure = None
            for a in (0, 1):
                try:
                    self._set(f"axis{a}.requested_state", E.AXIS_STATE_IDLE)
                except Exception as e:   # noqa: BLE001 - try the other axis, then report the first failure
                    failure = failure or e
            if failure is not None:
                raise failure

        self._run("disarm (requested_state = IDLE)", request_idle, limit)
        paths = [f"axis{a}.current_state" for a in (0, 1)]
        min_check_s = min(MIN_CHECK_S, 0.25 * limit)
        states = None
        while True:
            left = deadline - time.monotonic()
            if left < min_check_s:   # a check cut short would wedge a board that is only slow
                if states is None:
                    raise OdriveTimeout(f"{self.port}: no time left to check the disarm within {limit * 1e3:.0f} ms",
                                        time.monotonic() - start)
                raise AxisFault(f"{self.port}: still armed {limit * 1e3:.0f} ms after the disarm request "
                                f"(states {states})")
            states = self._run("disarm check (current_state)", lambda: [self._get(p) for p in paths], left)
            if all(st == E.AXIS_STATE_IDLE for st in states):
                return
            time.sleep(max(0.0, min(poll_s, deadline - time.monotonic() - min_check_s)))

    def feedback(self, axes: tuple[int, ...] = (0, 1), *, timeout_s: float | None = None) -> list[tuple[float, float]]:
        """``encoder.pos_estimate`` and ``vel_estimate`` of each axis, under one deadline:
        ``[(pos turns, vel turns/s), ...]``."""
        idx = [ap.check_axis(a) for a in axes]

        def read_all():
            return [(float(self._get(f"axis{a}.encoder.pos_estimate")),
                     float(self._get(f"axis{a}.encoder.vel_estimate"))) for a in idx]

        return self._run("feedback", read_all, timeout_s)

    def feedback_begin(self, axes: tuple[int, ...] = (0, 1), *, timeout_s: float | None = None):
        """:meth:`feedback` in two halves, as the ASCII transport has them; over USB the reads all happen in
        :meth:`feedback_finish` (the odrive package's reads are synchronous: nothing to send ahead)."""
        return axes, timeout_s

    def feedback_finish(self, pending) -> list[tuple[float, float]]:
        axes, timeout_s = pending
        return self.feedback(axes, timeout_s=timeout_s)

    # --- internals (the _get / _set / _call helpers run on the deadline's worker thread) -----------------
    def _read(self, path: str, timeout_s: float | None) -> bool | int | float:
        ap.check_path(path)
        return self._run(f"read {path}", lambda: self._get(path), timeout_s)

    @staticmethod
    def _check_write(path: str, value) -> None:
        ap.check_path(path)
        ap.format_value(value)   # ValueError for NaN, inf and non-numbers, as ap.cmd_write: nothing is sent

    def _run(self, what: str, fn: Callable[[], Any], timeout_s: float | None = None) -> Any:
        """``fn()`` on the worker under the deadline; OdriveTimeout (and a wedged board) if it overruns."""
        if self._closed:
            raise HardwareError(f"{self.port}: refusing {what}: closed")
        if self._lost is not None:
            raise UsbUnavailable(f"{self.port}: refusing {what}: {self._lost}")
        limit = self.timeout_s if timeout_s is None else float(timeout_s)
        start = time.monotonic()
        try:
            return self._dl.call(what, self._guarded, what, fn, timeout_s=limit)
        except HardwareTimeout as e:
            raise OdriveTimeout(str(e), time.monotonic() - start) from None

    def _guarded(self, what: str, fn: Callable[[], Any]) -> Any:
        """The driver's exceptions as the transport's, on one line."""
        try:
            return fn()
        except HardwareError:
            raise
        except AttributeError as e:
            if self._device_lost():
                raise self._mark_lost(what, "its objects are gone") from None
            raise DeviceReplyError(f"{self.port}: {what}: no such property ({_one_line(e)})",
                                   "invalid property") from None
        except (Exception, asyncio.CancelledError) as e:
            if type(e).__name__ == "ObjectLostError" or self._device_lost():
                raise self._mark_lost(what, _one_line(e)) from None
            raise HardwareError(f"{self.port}: {what} failed: {type(e).__name__}: {_one_line(e)}") from e

    def _device_lost(self) -> bool:
        return type(self.device).__name__ == "EmptyInterface"   # libfibre's RemoteObject._destroy

    def _mark_lost(self, what: str, why: str) -> UsbUnavailable:
        self._lost = f"device lost during {what} ({why}): USB unplugged, board reset or power lost"
        return UsbUnavailable(f"{self.port}: {self._lost}")

    def _parent(self, path: str) -> tuple[Any, str]:
        head, _, leaf = path.rpartition(".")
        obj = self._parents.get(head)
        if obj is None:
            obj = self.device
            for part in head.split(".") if head else ():
                obj = getattr(obj, part)
            self._parents[head] = obj
        return obj, leaf

    def _get(self, path: str) -> bool | int | float:
        parent, leaf = self._parent(path)
        value = getattr(parent, leaf)
        if not isinstance(value, _VALUE_TYPES):
            raise DeviceReplyError(f"{self.port}: {path} is not a value ({type(value).__name__})", "invalid property")
        return value

    def _set(self, path: str, value) -> None:
        parent, leaf = self._parent(path)
        member = getattr(type(parent), leaf, None)
        if callable(member) and not hasattr(member, "__set__"):   # a remote function: setattr would shadow it
            raise DeviceReplyError(f"{self.port}: {path} is a function, not a property", "invalid property")
        try:
            setattr(parent, leaf, value)
        except AttributeError:
            raise
        except _CODEC_ERRORS as e:
            raise DeviceReplyError(f"{self.port}: {path} cannot hold {value!r} ({type(e).__name__}: {_one_line(e)})",
                                   "not implemented") from None
        except Exception as e:
            if _READ_ONLY_TEXT in str(e):
                raise DeviceReplyError(f"{self.port}: {path} is read-only", "not implemented") from None
            raise

    def _call(self, path: str) -> None:
        parent, leaf = self._parent(path)
        getattr(parent, leaf)()


class UsbAxis(AxisSetup):
    """One axis of an :class:`OdriveUsb` board (``axis0`` / ``axis1``). Units: turns, turns/s, Nm, rad/s."""

    def __init__(self, board: OdriveUsb, index: int):
        self.board = board
        self.index = ap.check_axis(index)
        self._position_mode = False   # controller.config.control_mode known to be POSITION (written by us)

    def path(self, leaf: str) -> str:
        """``axisN.leaf``."""
        return f"axis{self.index}.{leaf}"

    # --- streaming --------------------------------------------------------------------------------------
    def set_input_pos(self, pos_turns: float, vel_ff_turns_s: float | None = None,
                      torque_ff_nm: float | None = None) -> None:
        """What ASCII ``p`` does, under one deadline: POSITION control mode (written once, then known), the
        feed-forwards if given, ``input_pos`` (its setter starts the move, so it goes after them), then
        ``watchdog_feed()`` (USB writes do not feed the watchdog)."""
        pos = float(pos_turns)
        writes = [] if self._position_mode else [("controller.config.control_mode", E.CONTROL_MODE_POSITION)]
        if torque_ff_nm is not None and vel_ff_turns_s is None:
            vel_ff_turns_s = 0.0   # as ap.cmd_position: a torque feed-forward sets the velocity one too
        if vel_ff_turns_s is not None:
            writes.append(("controller.input_vel", float(vel_ff_turns_s)))
        if torque_ff_nm is not None:
            writes.append(("controller.input_torque", float(torque_ff_nm)))
        writes.append(("controller.input_pos", pos))
        for _, v in writes:
            ap.format_value(v)   # ValueError for NaN / inf before anything is sent

        def send():
            for leaf, v in writes:
                self.board._set(self.path(leaf), v)
            self.board._call(self.path("watchdog_feed"))

        self.board._run(f"set_input_pos axis{self.index}", send)
        self._position_mode = True

    def feedback(self, *, timeout_s: float | None = None) -> tuple[float, float]:
        """(pos_estimate turns, vel_estimate turns/s)."""
        return self.board.feedback((self.index,), timeout_s=timeout_s)[0]

    def feed_watchdog(self) -> None:
        """``watchdog_feed()``: feed the watchdog without touching the set points."""
        self.board._run(f"watchdog_feed axis{self.index}", lambda: self.board._call(self.path("watchdog_feed")))

    def errors(self) -> AxisErrors:
        """The four error words, under one deadline."""
        paths = [self.path(p) for p in _ERROR_PATHS]
        values = self.board._run(f"read axis{self.index} errors", lambda: [self.board._get(p) for p in paths])
        return AxisErrors(*(int(v) for v in values))

    def clear_errors(self, *, settle_s: float = 0.005) -> None:
        """Write 0 to the four error words, wait ``settle_s``, check they read 0: what the ASCII transport does,
        and valid on every 0.5.x (the functions differ: 0.5.1 has ``axisN.clear_errors()``, 0.5.4+ a board-level
        ``clear_errors()``). The wait lets a cause that persists (a lost encoder) set its error again: the board
        re-checks every control tick, so an immediate read could report a clear that does not hold."""
        paths = [self.path(p) for p in _ERROR_PATHS]

        def zero():
            for p in paths:
                self.board._set(p, 0)

        self.board._run(f"clear axis{self.index} errors", zero)
        time.sleep(settle_s)
        errors = self.errors()
        if errors.any:
            raise AxisFault(f"{self.board.port} axis{self.index}: errors persist after clearing "
                            f"({errors.describe()})", errors)
