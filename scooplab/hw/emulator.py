"""ODrive boards emulated on pseudo-terminals, in real time: a client opens ``emulator.paths[i]`` as it would
open ``/dev/ttyACM0`` and speaks the ASCII protocol to :class:`~scooplab.hw.emulated_board.EmulatedBoard` i.

Threads: one per board reads its pty, splits lines as the firmware does, and answers
(:func:`scooplab.hw.ascii_firmware.execute_line`); one steps the physics. Time is the wall clock: before a line
is handled the boards are brought up to "now" (whole steps of ``dt_s``), and the physics thread does the same
every ``tick_s`` so that watchdogs expire without traffic. So state changes land on the step grid, set points
act from the step after they arrive, and the physics thread wakes only every few milliseconds. One lock covers
all boards, since one plant may couple them (a hand's fingers, the PyBullet scene).

An expensive plant (the PyBullet world: ~0.2 ms a step) runs *eager* instead: the physics thread takes one
step at a time as the clock passes it, releasing the lock in between, and a line is answered from the state of
the last step (at most one step old, as a board answers from its last 8 kHz tick) without catching up first.
Otherwise a reply would wait for the physics of all the time since the previous line.

Usage::

    with OdriveEmulator(n_boards=2) as emu:
        client = OdriveAscii(emu.paths[0])
        emu.set_silent(0)            # faults: set_silent, set_reply_delay, inject_axis_error, lose_encoder

If the host falls behind by more than ``max_lag_s`` (a stalled machine), the missed time is skipped, not
replayed, and counted in :attr:`OdriveEmulator.skipped_s`.

With a world (:class:`~scooplab.hw.emulated_world.WorldPlant`, ``scooplab hw emulate --world``) the boards drive
paper A's PyBullet scene, and one more pty, :attr:`OdriveEmulator.world_path`, serves the world link (the arm
and the scene's ground truth, :mod:`scooplab.hw.emulated_world`), under the same lock and clock.
"""

from __future__ import annotations

import collections
import os
import select
import threading
import time
import tty

from scooplab.hw import odrive_enums as E
from scooplab.hw.ascii_firmware import LineAssembler, execute_line
from scooplab.hw.emulated_board import BoardFaults, EmulatedBoards
from scooplab.hw.emulated_plant import Plant
from scooplab.hw.emulated_world import WorldLines, execute_world_line
from scooplab.robots.odrive_axis import AxisConfig

WRITE_STALL_S = 1.0  # a reply the client does not take within this is dropped (a full USB CDC buffer)


class OdriveEmulator:
    """Boards on ptys, in real time; a context manager (``start()`` / ``stop()``).

    Args:
        n_boards: number of boards (two axes each); the hand has two.
        plant: the mechanics behind all axes (default: one free rotor per axis, see
            :class:`~scooplab.hw.emulated_board.RotorPlant`); its ``dt_s`` is the physics step.
        dt_s: physics step without a plant, s.
        config: every axis's boot configuration (default: the authors' saved board file).
        fw_version: firmware to emulate (reply format, version properties): (0, 5, 1) by default.
        encoder_model: "pll" (the board's estimator) or "exact".
        tick_s: how often the physics thread catches up with the clock, s.
        max_lag_s: the largest backlog replayed at once, s.
        world: the scene behind the boards and the world link (its ``dt_s`` is then the physics step); the
            plant, if none is given.
        eager: step the physics one step at a time as the clock passes (default: with a world), not on demand.
    """

    def __init__(self, n_boards: int = 2, *, plant: Plant | None = None, dt_s: float = 1e-3,
                 config: AxisConfig | None = None, fw_version: tuple[int, int, int] = (0, 5, 1),
                 encoder_model: str = "pll", tick_s: float = 0.005, max_lag_s: float = 0.25, world=None,
                 eager: bool | None = None):
        self.world = world
        self.eager = world is not None if eager is None else bool(eager)
        self.hw = EmulatedBoards(n_boards, plant or world, dt_s, config, fw_version, encoder_model)
        self.boards = self.hw.boards
        self.tick_s, self.max_lag_s = float(tick_s), float(max_lag_s)
        self.lock = threading.RLock()
        self.skipped_s = 0.0
        self.lines_handled = 0
        self.internal_errors: list[str] = []   # model exceptions (a bug, not a board behaviour); tests check it
        self.report_errors = False             # also print them to stderr (`scooplab hw emulate`)
        self._waiting = 0                      # link threads waiting for the lock (an eager physics defers)
        self._waiting_lock = threading.Lock()
        self.paths: list[str] = []
        self.world_path = ""
        self._fds: list[tuple[int, int]] = []   # (master, slave) per board, then the world link's
        self._threads: list[threading.Thread] = []
        self._stop = threading.Event()
        self._wake_r = self._wake_w = -1
        self._t0 = 0.0
        if world is not None:
            self._reset_boards(world)
            world.lag = lambda: (time.monotonic() - self._t0) - self.time_s

    # --- lifecycle --------------------------------------------------------------------------------------
    def start(self) -> OdriveEmulator:
        """Open one pty per board and start serving; :attr:`paths` then names the devices."""
        if self._threads:
            return self
        self._stop.clear()
        self._wake_r, self._wake_w = os.pipe()
        for _ in range(len(self.boards) + (self.world is not None)):
            master, slave = os.openpty()
            tty.setraw(slave)        # no echo, no CR/LF translation: bytes pass as on a USB CDC port
            os.set_blocking(master, False)
            self._fds.append((master, slave))
            self.paths.append(os.ttyname(slave))
        if self.world is not None:
            self.world_path = self.paths.pop()
        self._t0 = time.monotonic()
        self._threads = [threading.Thread(target=self._serve, args=(i,), name=f"odrive-emu-{i}", daemon=True)
                         for i in range(len(self.boards))]
        if self.world is not None:
            self._threads.append(threading.Thread(target=self._serve, args=(len(self.boards),), name="world-link",
                                                  daemon=True))
        self._threads.append(threading.Thread(target=self._physics, name="odrive-emu-physics", daemon=True))
        for t in self._threads:
            t.start()
        return self

    def stop(self) -> None:
        """Stop the threads and close the ptys (a client still holding one then sees the device vanish)."""
        if not self._threads:
            return
        self._stop.set()
        os.write(self._wake_w, b"x")
        for t in self._threads:
            t.join(timeout=2.0)
        for master, slave in self._fds:
            os.close(master)
            os.close(slave)
        os.close(self._wake_r)
        os.close(self._wake_w)
        self._threads, self._fds, self.paths, self.world_path = [], [], [], ""

    def __enter__(self) -> OdriveEmulator:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # --- clock ------------------------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """Emulated time, s (the boards' step count times ``dt_s``, plus any skipped time)."""
        return self.hw.steps * self.hw.dt_s + self.skipped_s

    def catch_up(self) -> None:
        """Step the boards up to the wall clock (call with :attr:`lock` held)."""
        behind = (time.monotonic() - self._t0) - self.time_s
        n = int(behind / self.hw.dt_s)
        max_n = int(self.max_lag_s / self.hw.dt_s)
        if n > max_n:
            self.skipped_s += (n - max_n) * self.hw.dt_s
            n = max_n
        if n > 0:
            self.hw.step(n)

    # --- faults -----------------------------------------------------------------------------------------
    def set_silent(self, board: int, silent: bool = True) -> None:
        """The board stops (or resumes) hearing and answering; it keeps running, so its watchdog starves."""
        with self.lock:
            self.boards[board].faults.silent = bool(silent)

    def set_reply_delay(self, board: int, delay_s: float) -> None:
        """Each line reaching the board is handled ``delay_s`` after it arrived (0: at once)."""
        with self.lock:
            self.boards[board].faults.reply_delay_s = max(0.0, float(delay_s))

    def inject_axis_error(self, board: int, axis: int, axis_error: int = E.AXIS_ERROR_MOTOR_FAILED,
                          motor_error: int = E.MOTOR_ERROR_DRV_FAULT) -> None:
        """The axis reports an error (default MOTOR_FAILED with DRV_FAULT) and, if armed, drops to IDLE."""
        with self.lock:
            self.catch_up()
            self.boards[board].axes[axis].inject_error(axis_error, motor_error)

    def lose_encoder(self, board: int, axis: int, lost: bool = True) -> None:
        """The axis's encoder stops answering (ENCODER_FAILED, estimate frozen), or comes back."""
        with self.lock:
            self.catch_up()
            ax = self.boards[board].axes[axis]
            if lost:
                ax.lose_encoder()
            else:
                ax.restore_encoder()

    # --- threads ----------------------------------------------------------------------------------------
    def _physics(self) -> None:
        if self.eager:
            return self._physics_eager()
        while not self._stop.wait(self.tick_s):
            with self.lock:
                self._guarded(self.catch_up)

    def _queue(self, delta: int) -> None:
        with self._waiting_lock:
            self._waiting += delta

    def _physics_eager(self) -> None:
        dt = self.hw.dt_s
        while not self._stop.is_set():
            while self._waiting and not self._stop.is_set():
                time.sleep(5e-5)  # a line is waiting for the lock: let it in (a released lock is not handed over)
            with self.lock:
                behind = (time.monotonic() - self._t0) - self.time_s
                if behind > self.max_lag_s:  # a stalled host: skip, as catch_up does
                    self.skipped_s += behind - self.max_lag_s
                    behind = self.max_lag_s
                if behind >= dt:
                    self._guarded(self.hw.step, 1)
                    behind -= dt
            if behind < dt:
                self._stop.wait(dt - behind)

    def _guarded(self, fn, *args):
        """fn(*args); an exception of the model is recorded and the thread goes on (the board then says nothing)."""
        try:
            return fn(*args)
        except Exception as e:  # keep serving; the tests assert internal_errors stays empty
            self.internal_errors.append(f"{type(e).__name__}: {e}")
            if self.report_errors and len(self.internal_errors) <= 20:
                import sys
                import traceback

                traceback.print_exc(file=sys.stderr)
            return b""

    def _reset_boards(self, world) -> None:
        """After a world reset (lock held): every axis IDLE, its estimator and controller where the motor is;
        the time the rebuild took is skipped, not replayed (a reset is the emulation's instant re-placement,
        and replaying it would hold every board's next reply behind tens of milliseconds of physics)."""
        if self._threads:
            behind = (time.monotonic() - self._t0) - self.time_s
            self.skipped_s += max(0.0, behind)
        pos, _ = world.state()
        for ax, p in zip(self.hw.axes, pos, strict=True):
            ax.state = E.AXIS_STATE_IDLE
            if ax.encoder is not None:
                ax.encoder.reset(p)
            ax.pos_estimate, ax.vel_estimate = p, 0.0
            ax.ctrl.reset(p)

    def _serve(self, index: int) -> None:
        if index == len(self.boards):  # the world link: no faults to emulate

            def handle(line: bytes) -> bytes:
                return execute_world_line(self.world, line, self._reset_boards)

            board, lines = None, WorldLines()
        else:
            board, lines = self.boards[index], LineAssembler()

            def handle(line: bytes) -> bytes:
                return execute_line(board, line)

        faults = board.faults if board is not None else BoardFaults()
        master = self._fds[index][0]
        pending: collections.deque[tuple[float, bytes]] = collections.deque()  # (due time, line)
        while not self._stop.is_set():
            wait = max(0.0, pending[0][0] - time.monotonic()) if pending else None
            readable, _, _ = select.select([master, self._wake_r], [], [], wait)
            if master in readable:
                try:
                    data = os.read(master, 4096)
                except (BlockingIOError, InterruptedError):
                    data = b""
                except OSError:      # EIO: no slave side open any more
                    data = b""
                    self._stop.wait(0.01)
                if data and not faults.silent:
                    due = time.monotonic() + faults.reply_delay_s
                    pending.extend((due, line) for line in lines.feed(data))
            while pending and pending[0][0] <= time.monotonic():
                line = pending.popleft()[1]
                self._queue(+1)
                with self.lock:
                    self._queue(-1)
                    if faults.silent:
                        continue
                    if not self.eager:
                        self._guarded(self.catch_up)
                    reply = self._guarded(handle, line)
                    self.lines_handled += 1
                if reply:
                    self._write(master, reply)

    def _write(self, fd: int, data: bytes) -> None:
        deadline = time.monotonic() + WRITE_STALL_S
        view = memoryview(data)
        while view and not self._stop.is_set():
            try:
                view = view[os.write(fd, view):]
            except BlockingIOError:
                if time.monotonic() > deadline:
                    return
                select.select([], [fd], [], 0.01)
            except OSError:
                return


def serve(n_boards: int = 2, fw_version: tuple[int, int, int] = (0, 5, 1), out=None, world: bool = False,
          world_dt_s: float | None = None, watch_stdin: bool = True) -> str | None:
    """`scooplab hw emulate`: start the boards, print each device path on its own line (flushed) before
    anything else (with ``world``: the world link's path last), then serve until SIGTERM / SIGINT or, with
    ``watch_stdin``, until stdin ends (a parent that dies takes the emulator with it; a stdin that is a
    terminal is not watched).

    Returns:
        None when a signal stopped it, else why stdin stopped it (one phrase): a caller started from a script,
        ``nohup`` or a service, whose stdin is at its end from the start, should say so.
    """
    import signal
    import sys

    out = out or sys.stdout
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    scene = None
    if world:
        from scooplab.hw.emulated_world import WORLD_DT_S, WorldPlant

        scene = WorldPlant(world_dt_s or WORLD_DT_S)
        # the physics thread and the link threads share this interpreter: a thread woken by a line gets the GIL
        # within 0.2 ms, not Python's default 5 ms
        sys.setswitchinterval(2e-4)
    stdin_ended: list[str] = []
    with OdriveEmulator(n_boards=n_boards, fw_version=fw_version, world=scene) as emu:
        emu.report_errors = True
        for path in emu.paths + ([emu.world_path] if world else []):
            print(path, file=out, flush=True)

        def watch() -> None:
            try:
                while sys.stdin.read(1):
                    pass
                why = "its standard input reached end of file"
            except (OSError, ValueError) as e:  # nohup's stdin is unreadable; a closed stdin raises ValueError
                why = f"its standard input cannot be read ({getattr(e, 'strerror', None) or e})"
            stdin_ended.append(why)
            stop.set()

        if watch_stdin:
            if sys.stdin is None:  # no file descriptor 0 at all
                stdin_ended.append("it has no standard input")
                stop.set()
            elif not sys.stdin.isatty():
                threading.Thread(target=watch, daemon=True).start()
        while not stop.wait(0.2):
            pass
    return stdin_ended[0] if stdin_ended else None
