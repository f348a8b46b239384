"""The direct-drive hand on its two boards, in the controllers' terms.

Board "L" carries finger L (axis0 = L0, axis1 = L1), board "R" finger R. Positions cross this boundary in
the reference turns of `scooplab.robots.ddh` (what the controllers command and the logs record), translated
through the rig's own calibration (`RigConfig.to_reference` / `from_reference`). Arming follows paper A's
stiffness control: POS_FILTER input mode, PD (vel_integrator_gain 0), the set point first moved to where
the axis is (no jump), the watchdog fed then enabled, then CLOSED_LOOP_CONTROL.

A board is anything with the transport API of `OdriveAscii` (and `OdriveUsb`): `.axes[0..1]`, `feedback()`,
`disarm()`, `name`. Every call there is already under a deadline; this module adds no waiting of its own.
"""

from __future__ import annotations

from typing import Any

from scooplab.hw import odrive_enums as E
from scooplab.hw.rig_config import AXES, BOARD_AXES, RigConfig
from scooplab.robots import ddh

AXIS_FIELDS = ("input_pos", "pos_gain", "vel_gain", "bandwidth")


class RigHand:
    def __init__(self, cfg: RigConfig, boards: dict[str, Any]):
        if set(boards) != {"L", "R"}:
            raise ValueError(f"the hand needs boards 'L' and 'R', got {sorted(boards)}")
        self.cfg, self.boards = cfg, boards
        self._axis = {name: boards[side].axes[i] for side, names in BOARD_AXES.items()
                      for i, name in enumerate(names)}
        self._sent: dict[str, tuple[float, float, float]] = {}  # axis -> (pos_gain, vel_gain, bandwidth) written
        self._armed_state: dict[str, bool] = {}  # axis -> in closed loop (True) or idle (the command's armed)
        self.armed = False

    @classmethod
    def open(cls, cfg: RigConfig) -> RigHand:
        """Connect to both boards with the rig's transport: ASCII over a serial port, or USB (the odrive
        package; `boards.L` / `boards.R` are then the serial numbers odrivetool shows)."""
        boards: dict[str, Any] = {}
        try:
            for side in ("L", "R"):
                if cfg.transport == "usb":
                    from scooplab.hw.odrive_usb import OdriveUsb

                    boards[side] = OdriveUsb.connect(cfg.boards[side], call_timeout_s=cfg.call_timeout_s)
                else:
                    from scooplab.hw.odrive_ascii import OdriveAscii

                    boards[side] = OdriveAscii(cfg.boards[side], timeout_s=cfg.call_timeout_s)
        except BaseException:
            for b in boards.values():
                b.close()
            raise
        return cls(cfg, boards)

    # --- state ----------------------------------------------------------------------------------------------
    def read(self) -> dict[str, tuple[float, float]]:
        """Every axis's (position, velocity) in reference turns and turns/s: one round trip per board."""
        return self.read_finish(self.read_begin())

    def read_begin(self):
        """Send every board's feedback request (boards that can split a request, the ASCII ones: all before any
        reply is read, so the boards answer in parallel); :meth:`read_finish` takes the replies."""
        return {side: board.feedback_begin() if hasattr(board, "feedback_begin") else None
                for side, board in self.boards.items()}

    def read_finish(self, pending) -> dict[str, tuple[float, float]]:
        out = {}
        for side, names in BOARD_AXES.items():
            board = self.boards[side]
            replies = board.feedback() if pending[side] is None else board.feedback_finish(pending[side])
            for name, (pos, vel) in zip(names, replies, strict=True):
                # d(reference turns)/d(raw turns) = dir_rig / dir_ref = dir_rig * dir_ref (both +-1)
                sign = self.cfg.calibration[name].dir * ddh.MOTOR_DIR[name]
                out[name] = (self.cfg.to_reference(name, pos), vel * sign)
        return out

    def errors(self) -> dict[str, Any]:
        """Each axis's AxisErrors (one round trip per axis)."""
        return {name: ax.errors() for name, ax in self._axis.items()}

    # --- commands -------------------------------------------------------------------------------------------
    def arm(self, cmd: dict[str, float]) -> None:
        """Arm every axis with the gains and bandwidth of the controller's first command, holding where it is."""
        here = self.read()
        for name in AXES:
            ax = self._axis[name]
            ax.disable_watchdog()  # a watchdog left on (the previous trial's) would expire again at once
            ax.clear_errors()
            ax.set_input_mode(E.INPUT_MODE_POS_FILTER)
            ax.set_gains(pos_gain=cmd[f"{name}.pos_gain"], vel_gain=cmd[f"{name}.vel_gain"], vel_integrator_gain=0.0)
            ax.set_input_filter_bandwidth(cmd[f"{name}.bandwidth"])
            ax.set_input_pos(self.cfg.from_reference(name, here[name][0]))
            self._sent[name] = (cmd[f"{name}.pos_gain"], cmd[f"{name}.vel_gain"], cmd[f"{name}.bandwidth"])
            self._armed_state[name] = True
        # each watchdog is enabled just before its axis enters closed loop, not during the configuration of the
        # others: that took 4 axes x 6 verified writes, and on a loaded machine outlasted the timeout in IDLE
        for i, name in enumerate(AXES):
            self._axis[name].enable_watchdog(self.cfg.watchdog_timeout_s)
            self._axis[name].request_state(E.AXIS_STATE_CLOSED_LOOP_CONTROL)
            for armed in AXES[:i]:
                self._axis[armed].feed_watchdog()  # the axes already in closed loop wait for their first set point
        self.armed = True

    def command(self, cmd: dict[str, float]) -> None:
        """One control tick: changed gains / bandwidth written (and verified), then every set point (``p``, which
        also feeds the watchdog). The caller has checked `cmd` against the rig's limits."""
        for name in AXES:
            ax = self._axis[name]
            gains = (cmd[f"{name}.pos_gain"], cmd[f"{name}.vel_gain"], cmd[f"{name}.bandwidth"])
            sent = self._sent.get(name)
            if sent is None or gains[:2] != sent[:2]:
                ax.set_gains(pos_gain=gains[0], vel_gain=gains[1])
            if sent is None or gains[2] != sent[2]:
                ax.set_input_filter_bandwidth(gains[2])
            self._sent[name] = gains
            armed = cmd.get(f"{name}.armed", 1.0) >= 0.5
            if armed != self._armed_state.get(name, True):
                # the driver's disarm() / arm(): idle, or back into closed loop from where the axis is (the
                # controller's set point follows the axis while it is idle)
                if armed:
                    ax.clear_errors()
                ax.set_input_pos(self.cfg.from_reference(name, cmd[f"{name}.input_pos"]))
                ax.request_state(E.AXIS_STATE_CLOSED_LOOP_CONTROL if armed else E.AXIS_STATE_IDLE)
                self._armed_state[name] = armed
            ax.set_input_pos(self.cfg.from_reference(name, cmd[f"{name}.input_pos"]))

    def disarmables(self) -> list[Any]:
        """The boards, for `scooplab.hw.safety.emergency_stop` (each has `name` and `disarm()`)."""
        return [self.boards["L"], self.boards["R"]]

    def close(self) -> None:
        for b in self.boards.values():
            b.close()
