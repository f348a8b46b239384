"""A private PyBullet client with the deterministic settings every scooplab scene uses.

One client per plant, DIRECT mode (no GUI), reset between trials by `resetSimulation` and a rebuild, never
`restoreState` (measured: the rebuild keeps runs bit-identical across processes; see DESIGN.md).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass


@dataclass(frozen=True)
class PhysicsSpec:
    """Physics settings of a protocol ([physics] table).

    Attributes:
        timestep_s: physics step, s (1 kHz default: at 240 Hz a 57 mm ball hitting a pad penetrates ~3 mm).
        control_timestep_s: controller period, s; an integer multiple of timestep_s.
        solver_iterations: constraint solver iterations per step.
        gravity_m_s2: magnitude of gravity along -z.
        friction: Coulomb friction in the contact solver: "cone" (PyBullet's default: the friction force's
            magnitude bounded by mu N) or "pyramid" (each of the contact's two tangent directions bounded by mu N
            on its own, as ODE does). Bullet takes the directions from the normal (`btPlaneSpace1`): for a normal
            in a plane containing world z (as every contact of a planar mechanism whose plane is vertical), one is
            the plane's normal, so friction within the plane has the same bound mu N in both; the pyramid allows
            up to sqrt 2 mu N where friction also acts across the plane, and a sliding body then resists
            sideways slip with up to mu N more than the cone allows. It solves faster (docs/protocols.md).
    """

    timestep_s: float = 0.001
    control_timestep_s: float = 0.002
    solver_iterations: int = 20
    gravity_m_s2: float = 9.81
    friction: str = "cone"

    @property
    def substeps(self) -> int:
        """Physics steps per control tick."""
        return int(round(self.control_timestep_s / self.timestep_s))


def _import_pybullet():
    """Import pybullet without the "pybullet build time" banner its C module writes to stderr on import."""
    import os
    import sys

    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    return pybullet


class Client:
    """A DIRECT PyBullet client: `client.stepSimulation()` etc. call pybullet with this client's id.

    Like `pybullet_utils.bullet_client.BulletClient`, but each bound function is made once and cached as
    an attribute: BulletClient builds a new partial on every call (~4 us, a dozen calls per control tick).
    """

    def __init__(self):
        self._pb = _import_pybullet()
        self.id = self._pb.connect(self._pb.DIRECT)

    def __getattr__(self, name: str):
        attr = getattr(self._pb, name)
        if callable(attr) and not isinstance(attr, type):
            attr = functools.partial(attr, physicsClientId=self.id)
        setattr(self, name, attr)  # later look-ups do not come here
        return attr

    def disconnect(self) -> None:
        self._pb.disconnect(physicsClientId=self.id)


def connect(spec: PhysicsSpec) -> Client:
    """A fresh DIRECT client configured deterministically."""
    client = Client()
    configure(client, spec)
    return client


def configure(client, spec: PhysicsSpec) -> None:
    """(Re)apply the deterministic settings after `resetSimulation`."""
    client.resetSimulation()
    client.setPhysicsEngineParameter(
        fixedTimeStep=spec.timestep_s,
        numSolverIterations=spec.solver_iterations,
        numSubSteps=0,
        deterministicOverlappingPairs=1,
        enableConeFriction=int(spec.friction == "cone"),
    )
    client.setGravity(0.0, 0.0, -spec.gravity_m_s2)


class SimPlant:
    """What every PyBullet plant shares: its physics settings and its own client.

    The plant interface itself (reset / observe / apply / advance / truth / bodies / poses / diverged /
    close) is `scooplab.plant.Plant`; subclasses implement it.
    """

    def __init__(self, physics: PhysicsSpec):
        self.physics = physics
        self._p = connect(physics)
        self.events: list[tuple[str, dict]] = []  # (kind, detail) the mechanism reports, e.g. a break

    def close(self) -> None:
        self._p.disconnect()
