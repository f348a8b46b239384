"""Optional dependencies: which extra installs each, and the one error a user sees when one is missing.

Optional parts are imported lazily. A command checks what it needs with `require` before it writes anything, and
the CLI turns a `MissingExtra` (or any ModuleNotFoundError of a module listed here that a lazy import raised
later) into one line naming the extra, exit 2, never a traceback.
"""

from __future__ import annotations

import importlib.util

# top-level module -> (the extra that installs it, the distribution pip installs)
MODULES: dict[str, tuple[str, str]] = {
    "optuna": ("study", "optuna"),
    "cmaes": ("study", "cmaes"),
    "ray": ("ray", "ray"),
    "serial": ("rig", "pyserial"),
    "rtde_control": ("rig", "ur-rtde"),
    "rtde_receive": ("rig", "ur-rtde"),
    "odrive": ("rig", "odrive"),
    "pytest": ("test", "pytest"),
    "xdist": ("test", "pytest-xdist"),
    "mkdocs": ("docs", "mkdocs"),
    "mcap_ros2": ("ros", "mcap-ros2-support"),
}


class MissingExtra(Exception):
    """An optional dependency is not installed; `str(e)` is the one line a user sees."""

    def __init__(self, module: str, what: str = ""):
        self.module = module
        extra, dist = MODULES.get(module, ("", module))
        need = f"{what} needs {dist}" if what else f"{dist} is needed"
        how = f"pip install 'scooplab[{extra}]'" if extra else f"pip install {dist}"
        if module == "odrive":
            how += " (the odrive package builds only where the system's libusb-1.0 is installed)"
        super().__init__(f"{need}, which is not installed: {how}")


def installed(module: str) -> bool:
    """Whether `module` can be imported here (without importing it)."""
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def require(*modules: str, what: str = "") -> None:
    """Raise MissingExtra for the first of `modules` that is not installed; `what` names who needs it
    (e.g. "scooplab calibrate")."""
    for m in modules:
        if not installed(m):
            raise MissingExtra(m, what)


def from_import_error(e: ImportError) -> MissingExtra | None:
    """The MissingExtra behind a ModuleNotFoundError of a listed module (None for any other import error)."""
    name = (getattr(e, "name", None) or "").partition(".")[0]
    return MissingExtra(name) if isinstance(e, ModuleNotFoundError) and name in MODULES else None
