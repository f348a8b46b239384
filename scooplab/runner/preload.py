"""Imported once by the local pool's fork server, so that every worker forks with what a trial needs already
loaded: the runner, the writer, the controllers and PyBullet (without its build-time banner). Forking before
any physics client is connected is safe: each worker connects its own."""

from scooplab.log import mcap_io  # noqa: F401
from scooplab.runner import trial  # noqa: F401
from scooplab.sim.physics import _import_pybullet

_import_pybullet()
