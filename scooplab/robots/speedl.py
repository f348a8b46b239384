"""UR speedl semantics as a pure profile: the TCP velocity approaches the commanded one at a bounded acceleration.

Shared by the simulated carriage (``scooplab.sim.ddh_hand``) and the simulated arm of the rig
(``scooplab.hw.arm.SimulatedArm``), so the emulated rig moves exactly as the simulation does. Units: m, m/s,
m/s^2, base (world) frame; translation only (the scooping scripts never rotate during a slam).
"""

from __future__ import annotations

import math


class SpeedlProfile:
    """State of one speedl profile: position ``x`` and velocity ``v`` (3-vectors), the command and the limits.

    ``command(v, acc)`` latches a speedl (speed clamped to ``v_max``, acceleration to ``a_max``); ``step(dt)``
    moves the velocity toward the command by at most ``acc * dt`` along the difference vector (the UR's
    linear blend), then the position by ``v * dt``. ``stop(acc)`` is stopl: a speedl to zero.
    """

    def __init__(self, v_max: float, a_max: float, x0=(0.0, 0.0, 0.0)):
        self.v_max, self.a_max = float(v_max), float(a_max)
        self.x = [float(c) for c in x0]
        self.v = [0.0, 0.0, 0.0]
        self.v_cmd = [0.0, 0.0, 0.0]
        self.a_cmd = 0.0

    def command(self, v, acc: float) -> None:
        n = math.sqrt(sum(c * c for c in v))
        scale = min(1.0, self.v_max / n) if n > 0 else 1.0
        self.v_cmd = [float(c) * scale for c in v]
        self.a_cmd = min(max(float(acc), 0.0), self.a_max)

    def stop(self, acc: float) -> None:
        self.command((0.0, 0.0, 0.0), acc)

    def step(self, dt: float) -> None:
        vp, vc = self.v, self.v_cmd
        dv = [vc[i] - vp[i] for i in range(3)]
        n = math.sqrt(dv[0] ** 2 + dv[1] ** 2 + dv[2] ** 2)
        lim = self.a_cmd * dt
        if n <= lim:
            self.v = vp = list(vc)
        else:
            k = lim / n
            self.v = vp = [vp[i] + k * dv[i] for i in range(3)]
        for i in range(3):
            self.x[i] += vp[i] * dt
