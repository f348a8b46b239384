"""`scooplab hw check`: find the boards and print what the authors' check scripts print, one line per axis."""

from __future__ import annotations

from scooplab.hw import odrive_enums as E
from scooplab.hw.deadline import HardwareError


def check_boards(ports: list[str], timeout_s: float = 0.1) -> tuple[list[str], bool]:
    """(report lines, all healthy) for the ASCII boards at `ports`: firmware, bus voltage, then per axis its
    state, encoder position and errors. A board that does not answer is a line, not a traceback."""
    from scooplab.hw.odrive_ascii import OdriveAscii

    lines, healthy = [], True
    for port in ports:
        try:
            with OdriveAscii(port, timeout_s=timeout_s) as board:
                fw = ".".join(map(str, board.fw_version or board.firmware_version()))
                vbus = board.read_float("vbus_voltage")
                lines.append(f"{port}: firmware {fw}, bus {vbus:.1f} V")
                for i, ax in enumerate(board.axes):
                    state = ax.current_state()
                    pos, vel = ax.feedback()
                    errors = ax.errors()
                    healthy &= not errors.any
                    lines.append(f"  axis{i}: {E.AXIS_STATES.get(state, state)}, encoder {pos:+.4f} turns "
                                 f"({vel:+.3f} turns/s), errors: {errors.describe() if errors.any else 'none'}")
        except HardwareError as e:
            healthy = False
            lines.append(str(e) if str(e).startswith(port) else f"{port}: {e}")
    return lines, healthy
