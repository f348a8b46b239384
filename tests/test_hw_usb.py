"""The ODrive USB transport against a strict fake of the odrive 0.5 device object, and its API against the ASCII one.

The fake (:class:`FakeBoard`, its tree :class:`FakeOdrive`) has exactly the fw 0.5.1 attributes the transport uses
(``Firmware/odrive-interface.yaml`` of tag ``fw-v0.5.1``: names, read-only or not, and the fibre codec each
property goes over: float32 as ``float``, enums and flags as ``int32`` in 0.5.1, ``bool``, ``uint8``, ``uint64``),
and behaves as libfibre's objects do (``pyfibre/fibre/libfibre.py`` of the odrive 0.5.4 package): an unknown
attribute raises AttributeError, also on assignment (``RemoteObject.__setattr__``); a write to a read-only
property raises ``Exception("this attribute cannot be written to")``; a written value goes through the codec
(``target_type(value)`` then ``struct.pack``: ``int(3.5)`` truncates, ``float("x")`` and out-of-range integers
raise); ``watchdog_feed`` is a function; a lost board raises ``ObjectLostError`` ("the object disappeared") or,
once libfibre has destroyed it, turns every object into an ``EmptyInterface``. The board side: ``requested_state``
is taken at the next control tick (1 ms after the write, evaluated lazily at the next access) and reads back 0
after; an axis with errors stays / drops IDLE; the watchdog counts down only while enabled and reloads with the
timeout current at the feed. Switches: ``silent`` (every access blocks far beyond any deadline), ``lost``,
``destroy()``, ``inject_error``, ``lose_encoder``, ``hold`` (the board keeps another value than written),
``fail_next`` (the driver raises something else).

Deadlines are measured as for ASCII: a silent board raises OdriveTimeout within the deadline + 50 ms.
"""

from __future__ import annotations

import inspect
import struct
import sys
import threading
import time
import types

import pytest

from scooplab.hw import odrive_enums as E
from scooplab.hw.ascii_protocol import AsciiProtocolError, DeviceReplyError
from scooplab.hw.deadline import HardwareError, HardwareTimeout
from scooplab.hw.odrive_ascii import AsciiAxis, AxisErrors, AxisFault, OdriveAscii, OdriveTimeout, VerifyError
from scooplab.hw.odrive_usb import OdriveUsb, UsbAxis, UsbUnavailable
from scooplab.hw.safety import emergency_stop
from tests.hw_helpers import SLACK_S, arm, wait_for

DEADLINE_S = 0.05
HANG_S = 60.0       # a silent board blocks this long, or until the test ends
TICK_S = 0.001
SERIAL = 0x2087377E3548


# --- the strict fake ---------------------------------------------------------------------------------------------
class ObjectLostError(Exception):
    """fibre.libfibre.ObjectLostError (odrive 0.5.4): its name and message."""

    def __init__(self):
        super().__init__("the object disappeared")


class EmptyInterface:
    """What libfibre turns a lost object into (RemoteObject._destroy): no attributes at all."""


# libfibre's codecs (fibre.libfibre.codecs): struct format and target type
CODECS = {"float": ("<f", float), "int32": ("<i", int), "uint8": ("<B", int), "uint64": ("<Q", int),
          "bool": ("<?", bool)}
ENUM = "int32"   # fw 0.5.1's interface generator sends every enum and flags type as int32 (map_to_fibre01_type)


def encode(codec: str, value):
    """A value through the codec and back, as the board then holds it."""
    fmt, typ = CODECS[codec]
    return typ(struct.unpack(fmt, struct.pack(fmt, typ(value)))[0])


class Prop:
    """A property: reads and writes are USB exchanges (the board's switches apply)."""

    def __init__(self, codec: str, readonly: bool = False):
        self.codec, self.readonly = codec, readonly

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, node, owner=None):
        if node is None:
            return self
        node._board._access(node._path + self.name, "read")
        return node._values[self.name]

    def __set__(self, node, value):
        if self.readonly:
            raise Exception("this attribute cannot be written to")   # RemoteAttribute.__set__, no exchange
        path = node._path + self.name
        node._board._access(path, "write")
        stored = encode(self.codec, value)
        node._store(self.name, node._board.hold.get(path, stored))


class Child:
    """A sub-object attribute (``axis0``, ``controller``, ``config``): local, no exchange, not writable."""

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, node, owner=None):
        return self if node is None else node._children[self.name]

    def __set__(self, node, value):
        raise Exception("this attribute cannot be written to")


class Node:
    """Base of the fake tree: attributes exactly as declared; assigning an unknown one raises AttributeError."""

    def __init__(self, board, path: str, **children):
        object.__setattr__(self, "_board", board)
        object.__setattr__(self, "_path", path)
        object.__setattr__(self, "_children", children)
        object.__setattr__(self, "_values", {
            name: encode(member.codec, self.DEFAULTS.get(name, 0))
            for name, member in vars(type(self)).items() if isinstance(member, Prop)})

    DEFAULTS: dict = {}

    def __setattr__(self, key, value):
        if not hasattr(type(self), key):
            raise AttributeError(f"Attribute {key} not found")   # RemoteObject.__setattr__
        object.__setattr__(self, key, value)

    def _store(self, name, value):
        self._values[name] = value


class FakeAxisConfig(Node):
    watchdog_timeout = Prop("float")
    enable_watchdog = Prop("bool")


class FakeEncoder(Node):
    pos_estimate = Prop("float", readonly=True)
    vel_estimate = Prop("float", readonly=True)
    error = Prop(ENUM)


class FakeMotor(Node):
    error = Prop(ENUM)


class FakeControllerConfig(Node):
    # as the authors' board file boots it (scooplab.hw.emulated_board.board_file_config)
    DEFAULTS = {"pos_gain": 20.0, "vel_gain": 0.1667, "vel_integrator_gain": 0.3333, "input_filter_bandwidth": 2.0,
                "input_mode": E.INPUT_MODE_PASSTHROUGH, "control_mode": E.CONTROL_MODE_POSITION}
    pos_gain = Prop("float")
    vel_gain = Prop("float")
    vel_integrator_gain = Prop("float")
    input_filter_bandwidth = Prop("float")
    input_mode = Prop(ENUM)
    control_mode = Prop(ENUM)


class FakeController(Node):
    input_pos = Prop("float")
    input_vel = Prop("float")
    input_torque = Prop("float")
    error = Prop(ENUM)
    config = Child()


class FakeAxis(Node):
    DEFAULTS = {"current_state": E.AXIS_STATE_IDLE}
    error = Prop(ENUM)
    requested_state = Prop(ENUM)
    current_state = Prop(ENUM, readonly=True)
    config = Child()
    encoder = Child()
    motor = Child()
    controller = Child()

    def watchdog_feed(self):
        self._board._access(self._path + "watchdog_feed", "call")
        self._board._feed(self)

    def _store(self, name, value):
        super()._store(name, value)
        if name == "requested_state":
            object.__setattr__(self, "_requested_at", time.monotonic())


class FakeOdrive(Node):
    vbus_voltage = Prop("float", readonly=True)
    serial_number = Prop("uint64", readonly=True)
    fw_version_major = Prop("uint8", readonly=True)
    fw_version_minor = Prop("uint8", readonly=True)
    fw_version_revision = Prop("uint8", readonly=True)
    axis0 = Child()
    axis1 = Child()


class FakeBoard:
    """The board behind a :class:`FakeOdrive` (``device``): its control tick, its watchdog, the test's switches."""

    def __init__(self, fw_version=(0, 5, 1), serial_number=SERIAL):
        self.axes = []
        for n in (0, 1):
            p = f"axis{n}."
            ax = FakeAxis(self, p, config=FakeAxisConfig(self, p + "config."),
                          encoder=FakeEncoder(self, p + "encoder."), motor=FakeMotor(self, p + "motor."),
                          controller=FakeController(self, p + "controller.",
                                                    config=FakeControllerConfig(self, p + "controller.config.")))
            object.__setattr__(ax, "_requested_at", 0.0)
            object.__setattr__(ax, "_wd_left_s", 0.0)          # reload of the last feed (timeout 0 at boot)
            object.__setattr__(ax, "_encoder_lost", False)
            self.axes.append(ax)
        self.device = FakeOdrive(self, "", axis0=self.axes[0], axis1=self.axes[1])
        v = self.device._values
        v.update(vbus_voltage=24.0, serial_number=serial_number, fw_version_major=fw_version[0],
                 fw_version_minor=fw_version[1], fw_version_revision=fw_version[2])
        self.log: list[tuple[str, str]] = []    # (read / write / call, path), in order
        self.hold: dict[str, object] = {}       # path -> value the board keeps whatever is written
        self.silent = False
        self.lost = False
        self.fail_next: Exception | None = None
        self._release = threading.Event()
        self._lock = threading.RLock()
        self._last = time.monotonic()

    # --- switches ---------------------------------------------------------------------------------------
    def inject_error(self, axis: int, axis_error: int = E.AXIS_ERROR_MOTOR_FAILED,
                     motor_error: int = E.MOTOR_ERROR_DRV_FAULT) -> None:
        with self._lock:
            ax = self.axes[axis]
            ax._values["error"] |= axis_error
            ax.motor._values["error"] |= motor_error

    def lose_encoder(self, axis: int, lost: bool = True) -> None:
        object.__setattr__(self.axes[axis], "_encoder_lost", lost)

    def destroy(self) -> None:
        """What libfibre does once the device is gone: every object loses every attribute."""
        for node in [self.device, *self.axes, *(c for a in self.axes for c in a._children.values()),
                     *(a.controller.config for a in self.axes)]:
            object.__setattr__(node, "__class__", EmptyInterface)

    def release(self) -> None:
        """End every blocked access (test teardown)."""
        self.silent = False
        self._release.set()

    def _node(self, path: str):
        node = self.device
        *parents, leaf = path.split(".")
        for p in parents:
            node = node._children[p]
        return node, leaf

    def value(self, path: str):
        """A property's value without an exchange (the test's view of the board)."""
        node, leaf = self._node(path)
        return node._values[leaf]

    def set_value(self, path: str, value) -> None:
        node, leaf = self._node(path)
        node._values[leaf] = value

    def calls(self, op: str | None = None) -> list[str]:
        return [p for o, p in self.log if op is None or o == op]

    # --- the board --------------------------------------------------------------------------------------
    def _access(self, path: str, op: str) -> None:
        if self.lost:
            raise ObjectLostError()
        if self.silent:
            self._release.wait(HANG_S)
        if self.fail_next is not None:
            e, self.fail_next = self.fail_next, None
            raise e
        with self._lock:
            self._advance()
            self.log.append((op, path))

    def _feed(self, ax: FakeAxis) -> None:
        object.__setattr__(ax, "_wd_left_s", ax.config._values["watchdog_timeout"])

    def _advance(self) -> None:
        """The control ticks since the last access, lazily (Axis::run_state_machine_loop / run_control_loop)."""
        now = time.monotonic()
        dt, self._last = now - self._last, now
        for ax in self.axes:
            v = ax._values
            if v["requested_state"] != E.AXIS_STATE_UNDEFINED and now - ax._requested_at >= TICK_S:
                want, v["requested_state"] = v["requested_state"], E.AXIS_STATE_UNDEFINED
                v["error"] &= ~E.AXIS_ERROR_INVALID_STATE
                if want == E.AXIS_STATE_CLOSED_LOOP_CONTROL:
                    if not v["error"] and v["current_state"] != want:
                        v["current_state"] = want
                        ax.encoder._values["pos_estimate"] = ax.controller._values["input_pos"]
                        self._feed(ax)
                elif want == E.AXIS_STATE_IDLE:
                    v["current_state"] = want
                else:
                    v["error"] |= E.AXIS_ERROR_INVALID_STATE
                    v["current_state"] = E.AXIS_STATE_IDLE
            if ax.config._values["enable_watchdog"]:
                left = ax._wd_left_s - dt
                object.__setattr__(ax, "_wd_left_s", max(left, 0.0))
                if left <= 0.0:
                    v["error"] |= E.AXIS_ERROR_WATCHDOG_TIMER_EXPIRED
            if ax._encoder_lost:
                ax.encoder._values["error"] |= E.ENCODER_ERROR_ABS_SPI_COM_FAIL
                v["error"] |= E.AXIS_ERROR_ENCODER_FAILED
                ax.encoder._values["vel_estimate"] = 0.0
            if v["error"]:
                v["current_state"] = E.AXIS_STATE_IDLE
            elif v["current_state"] == E.AXIS_STATE_CLOSED_LOOP_CONTROL:   # a stiff axis: at its set point
                ax.encoder._values["pos_estimate"] = ax.controller._values["input_pos"]


@pytest.fixture
def fakes():
    made: list[FakeBoard] = []
    opened: list[OdriveUsb] = []

    def make(timeout_s=DEADLINE_S, **kw):
        fake = FakeBoard(**kw)
        made.append(fake)
        board = OdriveUsb(fake.device, timeout_s=timeout_s)
        opened.append(board)
        return fake, board

    yield make
    for fake in made:
        fake.release()
    for board in opened:
        board.close()


@pytest.fixture
def fb(fakes):
    return fakes()


# --- the API is the ASCII one ----------------------------------------------------------------------------------
USB_ONLY = {"connect"}   # finding a board has no ASCII counterpart (a port path is given)


def _public(cls) -> dict[str, object]:
    return {n: m for n, m in vars(cls).items() if not n.startswith("_") or n in ("__enter__", "__exit__")}


@pytest.mark.parametrize(("usb", "ascii"), [(OdriveUsb, OdriveAscii), (UsbAxis, AsciiAxis)])
def test_usb_and_ascii_expose_the_same_public_api(usb, ascii):
    u, a = _public(usb), _public(ascii)
    assert set(u) - USB_ONLY == set(a), (set(u) ^ set(a)) - USB_ONLY
    for name in a:
        su, sa = inspect.signature(u[name]), inspect.signature(a[name])
        assert [(p.name, p.kind, p.default, p.annotation) for p in su.parameters.values()] == \
               [(p.name, p.kind, p.default, p.annotation) for p in sa.parameters.values()], name
        if name != "__enter__":
            assert su.return_annotation == sa.return_annotation, name


class _NullPort:
    def __init__(self, *args, **kw):
        pass

    def close(self):
        pass


def test_usb_and_ascii_boards_have_the_same_public_attributes(fb):
    """What the hand and the safety layer read off a board and an axis (``link`` is the ASCII line itself)."""
    _, usb = fb
    ascii_board = OdriveAscii("stub", verify_firmware=False, serial_factory=_NullPort)

    def public(obj):
        return {k for k in vars(obj) if not k.startswith("_")}

    assert public(ascii_board) - {"link"} <= public(usb)
    assert public(ascii_board.axes[0]) == public(usb.axes[0]) == {"board", "index"}
    assert usb.axes[1].index == 1 and usb.axes[1].board is usb and usb.name == usb.port


def test_the_fake_is_as_strict_as_the_real_tree():
    dev = FakeBoard().device
    with pytest.raises(AttributeError):
        _ = dev.axis0.controller.config.no_such_gain
    with pytest.raises(AttributeError, match="not found"):
        dev.axis0.controller.config.no_such_gain = 1.0
    with pytest.raises(Exception, match="cannot be written to"):
        dev.axis0.current_state = 8
    with pytest.raises(ValueError):
        dev.axis0.controller.config.pos_gain = "fast"
    with pytest.raises(struct.error):
        dev.axis0.requested_state = 2**31
    dev.axis0.controller.config.input_mode = 3.7          # int(3.7): truncated without a word, as libfibre does
    assert dev.axis0.controller.config.input_mode == 3
    dev.axis0.controller.config.input_filter_bandwidth = 0.1
    assert dev.axis0.controller.config.input_filter_bandwidth == struct.unpack("<f", struct.pack("<f", 0.1))[0]
    dev.axis0.watchdog_feed()
    assert isinstance(dev.serial_number, int) and dev.fw_version_minor == 5


def _skip_without_the_odrive_package():
    """The odrive package cannot even be built without the system's libusb-1.0, which pip cannot provide: without
    libusb that is the reason given; with it, the missing package is (the rig extra installs it)."""
    import ctypes.util

    if ctypes.util.find_library("usb-1.0") is None:
        pytest.skip("needs libusb-1.0, a system library that pip cannot install (apt-get install libusb-1.0-0), "
                    "to build the rig extra's odrive package")
    pytest.skip("could not import 'odrive': the test extra leaves it out, as it cannot be built where libusb-1.0 "
                "is missing; libusb-1.0 is here, so pip install -e '.[rig]' adds it")


def test_the_fake_follows_the_installed_libfibre():
    """The names and codecs the fake copies, checked against the odrive package where it is installed."""
    try:
        from scooplab.hw.odrive_usb import _odrive_modules

        _odrive_modules()
        libfibre = sys.modules["fibre"].libfibre
    except (UsbUnavailable, AttributeError, KeyError):
        _skip_without_the_odrive_package()
    assert libfibre.ObjectLostError.__name__ == ObjectLostError.__name__
    assert str(libfibre.ObjectLostError()) == str(ObjectLostError())
    for name, (fmt, typ) in CODECS.items():
        assert (libfibre.codecs[name]._struct_format, libfibre.codecs[name]._target_type) == (fmt, typ), name


# --- reads, writes, verified writes ----------------------------------------------------------------------------
def test_reads_writes_and_verified_writes(fb):
    fake, board = fb
    assert board.fw_version == (0, 5, 1)
    assert board.name == board.port == "odrive-2087377E3548" and board.serial_number == "2087377E3548"
    assert board.read_float("vbus_voltage") == 24.0 and board.read("vbus_voltage") == "24.000000"   # as ASCII r
    assert board.read_bool("axis1.config.enable_watchdog") is False
    assert board.read_int("axis0.current_state") == E.AXIS_STATE_IDLE and board.read("axis0.current_state") == "1"
    board.write("axis0.controller.config.pos_gain", 37.5)
    assert board.read_float("axis0.controller.config.pos_gain") == 37.5
    assert board.write_verified("axis0.controller.config.input_filter_bandwidth", 123.456789) == "123.456787"
    assert board.write_verified("axis1.config.enable_watchdog", True) == "1"
    assert board.write_verified("axis0.controller.config.input_mode", 3) == "3"
    assert board.read_int("serial_number") == SERIAL               # all 48 bits: no 9-character cut over USB
    with pytest.raises(AsciiProtocolError, match="not an integer"):
        board.read_int("vbus_voltage")
    with pytest.raises(AsciiProtocolError, match="not a bool"):
        board.read_bool("axis0.controller.config.input_mode")
    assert board.firmware_version() == (0, 5, 1)


def test_rejected_and_unverifiable_writes(fb):
    fake, board = fb
    cases = [(lambda: board.write_verified("axis0.current_state", 8), "not implemented"),     # read-only
             (lambda: board.write("axis0.requested_state", 2**31), "not implemented"),         # int32 overflow
             (lambda: board.write("axis0.controller.config.pos_gain", 1e39), "not implemented"),  # float32 overflow
             (lambda: board.write_verified("axis0.no_such_thing", 1.0), "invalid property"),
             (lambda: board.read("axis0.controller.config.no_such_gain"), "invalid property"),
             (lambda: board.read("axis0"), "invalid property"),                                # an object
             (lambda: board.read("axis0.watchdog_feed"), "invalid property"),                  # a function
             (lambda: board.write("axis0.watchdog_feed", 1), "invalid property"),
             (lambda: board.write("axis0.config", 1), "not implemented")]
    for call, reply in cases:
        with pytest.raises(DeviceReplyError) as info:
            call()
        assert info.value.reply == reply and "\n" not in str(info.value), str(info.value)
    assert callable(fake.device.axis0.watchdog_feed)                 # not shadowed by the refused write
    n = len(fake.log)
    for bad in (float("nan"), float("inf"), "1.0", None):
        with pytest.raises(ValueError):
            board.write("axis0.controller.config.pos_gain", bad)      # refused before anything is sent
    with pytest.raises(ValueError):
        board.read("axis0..error")
    assert len(fake.log) == n
    with pytest.raises(VerifyError, match="holds 3"):
        board.write_verified("axis0.controller.config.input_mode", 3.5)   # the int codec truncates: caught
    assert board.read_float("vbus_voltage") == 24.0                  # still usable


def test_verified_write_that_reads_back_another_value(fb):
    fake, board = fb
    fake.hold["axis0.controller.config.pos_gain"] = 2.0
    with pytest.raises(VerifyError, match="holds 2.000000"):
        board.write_verified("axis0.controller.config.pos_gain", 1.0)
    assert fake.calls()[-2:] == ["axis0.controller.config.pos_gain"] * 2   # the write, then its read-back


# --- set points, arming, the watchdog ----------------------------------------------------------------------------
def test_set_points_reach_the_tree_as_ascii_p_does(fb):
    fake, board = fb
    axis = board.axes[0]
    fake.set_value("axis0.controller.config.control_mode", E.CONTROL_MODE_VELOCITY)   # left so by someone else
    arm(axis)
    start = len(fake.log)
    axis.set_input_pos(0.25)
    assert fake.log[start:] == [("write", "axis0.controller.config.control_mode"),
                                ("write", "axis0.controller.input_pos"), ("call", "axis0.watchdog_feed")]
    assert fake.value("axis0.controller.config.control_mode") == E.CONTROL_MODE_POSITION
    start = len(fake.log)
    axis.set_input_pos(0.1, 0.5, 0.02)                 # feed-forwards before the set point, mode already known
    assert fake.log[start:] == [("write", "axis0.controller.input_vel"), ("write", "axis0.controller.input_torque"),
                                ("write", "axis0.controller.input_pos"), ("call", "axis0.watchdog_feed")]
    assert fake.value("axis0.controller.input_vel") == 0.5
    axis.set_input_pos(0.25, torque_ff_nm=0.01)
    assert fake.value("axis0.controller.input_vel") == 0.0        # as ap.cmd_position fills the slot
    assert wait_for(lambda: abs(axis.feedback()[0] - 0.25) < 1e-6, 0.2)
    (p0, v0), (p1, _) = board.feedback()
    assert p0 == pytest.approx(0.25) and p1 == 0.0 and v0 == 0.0
    n = len(fake.log)
    with pytest.raises(ValueError):
        axis.set_input_pos(float("nan"))
    assert len(fake.log) == n
    assert axis.errors() == AxisErrors(0, 0, 0, 0) and not axis.errors().any
    assert fake.value("axis0.controller.config.input_mode") == E.INPUT_MODE_POS_FILTER
    assert fake.value("axis0.controller.config.input_filter_bandwidth") == 20.0


def test_enable_watchdog_feeds_before_enabling_and_expiry_idles_the_axis(fb):
    fake, board = fb
    axis = board.axes[0]
    arm(axis)
    start = len(fake.log)
    axis.enable_watchdog(0.05)
    assert fake.log[start:] == [("write", "axis0.config.watchdog_timeout"), ("read", "axis0.config.watchdog_timeout"),
                                ("call", "axis0.watchdog_feed"),
                                ("write", "axis0.config.enable_watchdog"), ("read", "axis0.config.enable_watchdog"),
                                ("call", "axis0.watchdog_feed")]
    for _ in range(20):                                  # fed every 10 ms by set points: stays armed
        axis.set_input_pos(0.0)
        time.sleep(0.01)
    assert axis.current_state() == E.AXIS_STATE_CLOSED_LOOP_CONTROL
    assert wait_for(lambda: axis.current_state() == E.AXIS_STATE_IDLE, 0.05 + SLACK_S)
    assert axis.errors().axis == E.AXIS_ERROR_WATCHDOG_TIMER_EXPIRED
    with pytest.raises(AxisFault, match="WATCHDOG_TIMER_EXPIRED") as info:
        axis.request_state(E.AXIS_STATE_CLOSED_LOOP_CONTROL)   # errors block arming
    assert info.value.errors.axis == E.AXIS_ERROR_WATCHDOG_TIMER_EXPIRED
    axis.disable_watchdog()
    axis.clear_errors()
    axis.request_state(E.AXIS_STATE_CLOSED_LOOP_CONTROL)


def test_enabling_the_watchdog_without_a_feed_expires_at_once(fb):
    """Why enable_watchdog feeds first: the fake, like the board, reloads with the timeout current at the feed."""
    fake, board = fb
    axis = board.axes[1]
    arm(axis)
    board.write_verified("axis1.config.watchdog_timeout", 1.0)
    board.write_verified("axis1.config.enable_watchdog", True)
    time.sleep(2 * TICK_S)
    assert axis.current_state() == E.AXIS_STATE_IDLE
    assert axis.errors().axis == E.AXIS_ERROR_WATCHDOG_TIMER_EXPIRED


def test_a_silent_board_starves_its_watchdog(fb):
    fake, board = fb
    axis = board.axes[1]
    arm(axis)
    axis.enable_watchdog(0.05)
    fake.silent = True
    with pytest.raises(OdriveTimeout):
        axis.feed_watchdog()
    time.sleep(0.06)
    fake.release()
    assert fake.value("axis1.current_state") == E.AXIS_STATE_CLOSED_LOOP_CONTROL   # not evaluated yet
    fake._access("", "read")                             # the board's ticks since then
    assert fake.value("axis1.current_state") == E.AXIS_STATE_IDLE
    assert fake.value("axis1.error") == E.AXIS_ERROR_WATCHDOG_TIMER_EXPIRED


def test_requesting_an_unmodelled_state_is_an_axis_fault(fb):
    fake, board = fb
    with pytest.raises(AxisFault, match="INVALID_STATE"):
        board.axes[0].request_state(3)                    # FULL_CALIBRATION_SEQUENCE
    assert fake.value("axis0.requested_state") == 0       # consumed at the tick, reads back 0


# --- errors ---------------------------------------------------------------------------------------------------------
def test_an_injected_axis_error_disarms_and_is_reported(fb):
    fake, board = fb
    axis = board.axes[1]
    arm(axis)
    fake.inject_error(1)
    assert wait_for(lambda: axis.current_state() == E.AXIS_STATE_IDLE, SLACK_S)
    errors = axis.errors()
    assert errors == AxisErrors(E.AXIS_ERROR_MOTOR_FAILED, E.MOTOR_ERROR_DRV_FAULT, 0, 0)
    assert errors.describe() == "axis MOTOR_FAILED; motor DRV_FAULT; encoder NONE; controller NONE"
    with pytest.raises(AxisFault, match="MOTOR_FAILED"):
        axis.request_state(E.AXIS_STATE_CLOSED_LOOP_CONTROL)
    axis.clear_errors()
    assert [p for p in fake.calls("write")[-4:]] == [f"axis1.{p}" for p in
                                                     ("error", "motor.error", "encoder.error", "controller.error")]
    axis.request_state(E.AXIS_STATE_CLOSED_LOOP_CONTROL)
    assert board.axes[0].current_state() == E.AXIS_STATE_IDLE     # the other axis untouched


def test_a_lost_encoder_error_persists_through_clear_errors(fb):
    fake, board = fb
    axis = board.axes[0]
    arm(axis)
    fake.lose_encoder(0)
    assert wait_for(lambda: axis.current_state() == E.AXIS_STATE_IDLE, SLACK_S)
    errors = axis.errors()
    assert errors.axis & E.AXIS_ERROR_ENCODER_FAILED and errors.encoder == E.ENCODER_ERROR_ABS_SPI_COM_FAIL
    with pytest.raises(AxisFault, match="persist.*ENCODER_FAILED"):
        axis.clear_errors()
    fake.lose_encoder(0, lost=False)
    axis.clear_errors()
    axis.request_state(E.AXIS_STATE_CLOSED_LOOP_CONTROL)


# --- disarm ---------------------------------------------------------------------------------------------------------
def test_disarm_idles_both_axes(fb):
    fake, board = fb
    for axis in board.axes:
        arm(axis)
    board.disarm()                                       # raises unless both axes read back idle by the deadline
    assert [a.current_state() for a in board.axes] == [E.AXIS_STATE_IDLE] * 2
    arm(board.axes[0])
    fake.hold["axis0.requested_state"] = 0                # the board ignores the request: still armed
    with pytest.raises(AxisFault, match="still armed"):
        board.disarm(timeout_s=0.02)
    assert board.read_float("vbus_voltage") == 24.0       # a refused disarm is no wedge


def test_emergency_stop_disarms_the_boards_that_answer(fakes):
    (silent, b0), (good, b1) = fakes(), fakes()
    for axis in (*b0.axes, *b1.axes):
        arm(axis)
    silent.silent = True
    rec = emergency_stop("test", None, [b0, b1], stop_acc=1.0)
    (t0, step0, ok0, detail0), (t1, step1, ok1, _) = rec.steps
    assert (step0, ok0, step1, ok1) == (f"{b0.name}.disarm", False, f"{b1.name}.disarm", True)
    assert "OdriveTimeout" in detail0 and t0 < DEADLINE_S + SLACK_S and t1 < DEADLINE_S + SLACK_S
    assert [good.value(f"axis{a}.current_state") for a in (0, 1)] == [E.AXIS_STATE_IDLE] * 2


# --- deadlines, wedging, lost devices --------------------------------------------------------------------------------
OPS = {
    "read": lambda b: b.read("axis0.error"),
    "read_float": lambda b: b.read_float("vbus_voltage", timeout_s=DEADLINE_S),
    "write": lambda b: b.write("axis0.controller.config.pos_gain", 1.0),
    "write_verified": lambda b: b.write_verified("axis0.controller.config.pos_gain", 1.0),
    "firmware_version": lambda b: b.firmware_version(),
    "feedback": lambda b: b.feedback(),
    "disarm": lambda b: b.disarm(),
    "set_input_pos": lambda b: b.axes[0].set_input_pos(0.1),
    "feed_watchdog": lambda b: b.axes[1].feed_watchdog(),
    "errors": lambda b: b.axes[0].errors(),
    "clear_errors": lambda b: b.axes[0].clear_errors(),
    "request_state": lambda b: b.axes[0].request_state(E.AXIS_STATE_IDLE),
    "set_gains": lambda b: b.axes[0].set_gains(pos_gain=20.0),
}


@pytest.mark.parametrize("op", sorted(OPS))
def test_a_silent_board_raises_within_the_deadline_and_is_wedged(fakes, op):
    fake, board = fakes()
    fake.silent = True
    t0 = time.monotonic()
    with pytest.raises(OdriveTimeout) as info:
        OPS[op](board)
    elapsed = time.monotonic() - t0
    assert DEADLINE_S <= elapsed < DEADLINE_S + SLACK_S, elapsed
    assert isinstance(info.value, HardwareTimeout) and info.value.elapsed_s >= DEADLINE_S
    assert "\n" not in str(info.value) and board.name in str(info.value)
    for back in (False, True):   # wedged: refused while the board is silent (asking it would time out instead)
        if back:                 # and once it answers again (asking it would succeed)
            fake.release()
        for later in ("read", "disarm"):
            with pytest.raises(HardwareError, match="refusing") as info:
                OPS[later](board)
            assert not isinstance(info.value, HardwareTimeout)


def test_a_per_call_deadline_and_a_silent_board_at_open(fakes):
    fake, board = fakes(timeout_s=0.02 + 2 * SLACK_S)
    fake.silent = True
    t0 = time.monotonic()
    with pytest.raises(OdriveTimeout):
        board.read("vbus_voltage", timeout_s=0.02)       # the call's own deadline, not the board's 2 s
    assert 0.02 <= time.monotonic() - t0 < 0.02 + SLACK_S
    silent = FakeBoard()
    silent.silent = True
    t0 = time.monotonic()
    try:
        with pytest.raises(OdriveTimeout):
            OdriveUsb(silent.device, timeout_s=DEADLINE_S)
        assert time.monotonic() - t0 < DEADLINE_S + SLACK_S
    finally:
        silent.release()


@pytest.mark.parametrize("how", ["ObjectLostError", "destroyed"])
def test_a_lost_device_is_one_hardware_error_line(fb, how):
    fake, board = fb
    arm(board.axes[0])
    if how == "destroyed":
        fake.destroy()
    else:
        fake.lost = True
    with pytest.raises(UsbUnavailable, match="device lost") as info:
        board.axes[0].set_input_pos(0.2)
    assert isinstance(info.value, HardwareError) and "\n" not in str(info.value)
    with pytest.raises(UsbUnavailable, match="refusing disarm.*device lost"):   # refused: an attempt would say
        board.disarm()                                                          # "device lost during disarm"


def test_other_driver_errors_are_one_line_and_leave_the_board_usable(fb):
    fake, board = fb
    fake.fail_next = Exception("peer misbehaving\n(libfibre)")
    with pytest.raises(HardwareError, match="peer misbehaving") as info:
        board.read("vbus_voltage")
    assert "\n" not in str(info.value) and type(info.value) is HardwareError
    assert board.read_float("vbus_voltage") == 24.0


def test_firmware_other_than_05_is_refused(fakes):
    with pytest.raises(AsciiProtocolError, match="not 0.5.x"):
        fakes(fw_version=(0, 4, 12))
    board = OdriveUsb(FakeBoard(fw_version=(0, 4, 12)).device, verify_firmware=False, name="old")
    assert board.fw_version is None and board.name == "old"
    board.close()
    with pytest.raises(HardwareError, match="closed"):
        board.read("vbus_voltage")


# --- connect: the odrive package, monkeypatched (and the real one without a board) ---------------------------------
class FakeEvent:
    """fibre.Event: set() runs the subscribers."""

    def __init__(self):
        self._evt, self._subs = threading.Event(), []

    def set(self):
        self._evt.set()
        for s in list(self._subs):
            s()

    def is_set(self):
        return self._evt.is_set()

    def subscribe(self, handler):
        self._subs.append(handler)

    def unsubscribe(self, handler):
        self._subs.remove(handler)


@pytest.fixture
def fake_package(monkeypatch):
    """An odrive 0.5 package whose find_any knows the given fake boards (and honours the cancellation token)."""
    found = {}
    calls = []

    def find_any(path=None, serial_number=None, cancellation_token=None, timeout=None):
        calls.append({"serial_number": serial_number, "timeout": timeout, "token": cancellation_token})
        for sn, dev in found.items():
            if serial_number is None or serial_number == sn:
                return dev
        done = threading.Event()
        cancellation_token.subscribe(done.set)
        done.wait(HANG_S)
        return None

    odrive = types.ModuleType("odrive")
    odrive.__version__ = "0.5.4"
    odrive.find_any = find_any
    fibre = types.ModuleType("fibre")
    fibre.Event = FakeEvent
    monkeypatch.setitem(sys.modules, "odrive", odrive)
    monkeypatch.setitem(sys.modules, "fibre", fibre)
    return found, calls, odrive


def test_connect_finds_a_board_by_serial_number(fake_package):
    found, calls, _ = fake_package
    fake = FakeBoard()
    found["2087377E3548"] = fake.device
    for sn in ("2087377e3548", SERIAL, "0x2087377E3548"):
        with OdriveUsb.connect(sn, timeout_s=1.0, call_timeout_s=DEADLINE_S) as board:
            assert board.name == "odrive-2087377E3548" and board.fw_version == (0, 5, 1)
            assert board.serial_number == "2087377E3548"
            assert board.read_float("vbus_voltage") == 24.0
    assert all(c["serial_number"] == "2087377E3548" and c["timeout"] is None and c["token"] is not None
               for c in calls)
    with pytest.raises(ValueError, match="not hex"):
        OdriveUsb.connect("ODRIVE-1")


def test_connect_without_a_board_gives_up_at_its_timeout(fake_package):
    t0 = time.monotonic()
    with pytest.raises(UsbUnavailable, match="no ODrive with serial number 1234 found on USB within 0.1 s"):
        OdriveUsb.connect("1234", timeout_s=0.1)
    assert time.monotonic() - t0 < 0.1 + SLACK_S


def test_an_odrive_package_of_another_series_is_refused(fake_package):
    fake_package[2].__version__ = "0.6.9"
    with pytest.raises(UsbUnavailable, match="0.6.9 is installed"):
        OdriveUsb.connect(timeout_s=0.1)


class _RaisingFinder:
    def __init__(self, exc):
        self.exc = exc

    def find_spec(self, name, path=None, target=None):
        if name in ("odrive", "fibre"):
            raise self.exc
        return None


@pytest.mark.parametrize("missing", ["package", "libusb"])
def test_a_missing_package_or_libusb_is_one_clear_line(monkeypatch, missing):
    if missing == "package":
        monkeypatch.setitem(sys.modules, "odrive", None)
    else:   # libfibre's ctypes load fails with OSError when libusb-1.0.so.0 is absent
        monkeypatch.delitem(sys.modules, "odrive", raising=False)
        monkeypatch.setattr(sys, "meta_path", [_RaisingFinder(OSError(
            "libusb-1.0.so.0: cannot open shared object file: No such file or directory")), *sys.meta_path])
    with pytest.raises(UsbUnavailable) as info:
        OdriveUsb.connect("2087377E3548", timeout_s=0.1)
    text = str(info.value)
    assert "pip install -e '.[rig]' (and libusb-1.0)" in text and "\n" not in text
    assert ("libusb-1.0.so.0" in text) == (missing == "libusb")


def test_the_real_package_without_a_board_gives_up_at_its_timeout():
    """odrive 0.5.4's own find_any(timeout=...) never returns without a board (and spins a core): connect must not
    depend on it. In a subprocess: the package's USB discovery leaves a libusb event thread running in its
    process for good, which would slow the real-time tests that follow in this one."""
    import subprocess
    import sys

    code = """
import time
from scooplab.hw.odrive_usb import OdriveUsb, UsbUnavailable, _odrive_modules
try:
    _odrive_modules()
except UsbUnavailable:
    print("SKIP"); raise SystemExit
t0, cpu0 = time.monotonic(), time.process_time()
try:
    OdriveUsb.connect("FFFFFFFFFFFF", timeout_s=0.2)
    print("CONNECTED")
except UsbUnavailable as e:
    print("GAVE UP", "within 0.2 s" in str(e), time.monotonic() - t0, time.process_time() - cpu0)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60).stdout.split()
    if out[:1] == ["SKIP"]:
        _skip_without_the_odrive_package()
    assert out[:3] == ["GAVE", "UP", "True"], out
    wall, cpu = float(out[3]), float(out[4])
    assert wall < 0.2 + 0.2 + SLACK_S   # discovery starts a libusb thread the first time
    assert cpu < 0.15         # no busy wait
