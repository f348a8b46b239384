"""Experiments are plugins: what an installed package declares through the `scooplab.experiments` entry points.

An experiment is a scene or rig (its plant classes), its controllers, its success criteria, and optionally its
own paper report with reference tables, its shipped protocols, studies and calibrations, and its viewer layouts.
A package declares one `Experiment` and names it in its pyproject.toml, as gymnasium's environments are
registered::

    [project.entry-points."scooplab.experiments"]
    catch = "my_catch.experiment:EXPERIMENT"

Classes are named as "module:attribute" strings and imported only when used, so listing or validating never
loads a simulator. The core (protocol, runner, log, study, the generic report, testing, the CLI) asks this
module for every scene, controller, criterion and paper it knows, and names none itself. The two papers of this
package are two such experiments, registered through the same entry points (pyproject.toml).

Two experiments that claim one scene, controller, criterion or paper name are refused in one line naming both
packages (`RegistryError`); a plugin that cannot be loaded (an import error, a missing or malformed declaration)
is named in one line (`problems()`) and the others still work.
"""

from __future__ import annotations

import functools
import importlib
import importlib.metadata
import importlib.resources
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

GROUP = "scooplab.experiments"


class RegistryError(Exception):
    """Installed experiments that contradict each other; `str(e)` is the one line a user sees."""


@dataclass(frozen=True)
class Experiment:
    """One experiment's declaration.

    Attributes:
        name: the experiment's name (`scooplab check NAME`, `scooplab list`).
        summary: one line saying what it is.
        scenes: scene name -> "module:PlantClass" (a `scooplab.plant.Plant`).
        controllers: controller name -> "module:ControllerClass" (a `scooplab.controllers.base.Controller`).
        criteria: criterion name -> "module:CriterionClass" (`scooplab.outcome`'s interface).
        papers: a protocol's `paper` value -> "module:attribute" of its `scooplab.report.paper.Paper` (the paper's
            own report, reference table and condition keys); optional.
        real_time_scenes: scenes that drive hardware (or its emulation): their trials run one at a time, in the
            runner's process, never on a cluster, and are never re-simulated.
        protocols: "package:folder" of its shipped protocol files (importlib.resources), optional.
        studies, calibrations, layouts: likewise its shipped study files, calibration files and viewer layouts.
        smoke: the protocol file (inside `protocols`) of a small run, a few trials, that `scooplab check` runs end
            to end.
        quickstart: the protocol file (inside `protocols`) that `scooplab run` runs with no argument (the first
            installed experiment, by name, that declares one), optional.
        trial_figure: "module:function" drawing one logged trial of its scenes, ``function(trial_path, png_path)``
            (`scooplab replay TRIAL --figure OUT.png`), optional.
        traces: "module:attr" of its `scooplab.traces.series.TraceSpec` (the time series `scooplab traces`
            compares for its scenes' trials, and their named figures), optional.
        importers: log format name -> "module:reader" (`scooplab.importing.trials.Reader`): the rig's own logs
            that `scooplab import FORMAT` brings into run directories, optional.
    """

    name: str
    summary: str = ""
    scenes: Mapping[str, str] = field(default_factory=dict)
    controllers: Mapping[str, str] = field(default_factory=dict)
    criteria: Mapping[str, str] = field(default_factory=dict)
    papers: Mapping[str, str] = field(default_factory=dict)
    real_time_scenes: tuple[str, ...] = ()
    protocols: str | None = None
    studies: str | None = None
    calibrations: str | None = None
    layouts: str | None = None
    smoke: str | None = None
    quickstart: str | None = None
    trial_figure: str | None = None
    importers: Mapping[str, str] = field(default_factory=dict)
    traces: str | None = None
    package: str = ""  # the installed distribution that declared it (filled in by the registry)

    def folder(self, kind: str) -> Path | None:
        """The folder of its shipped `kind` ("protocols", "studies", "calibrations", "layouts"), or None."""
        spec = getattr(self, kind)
        if not spec:
            return None
        package, _, sub = spec.partition(":")
        return Path(str(importlib.resources.files(package).joinpath(sub)))

    def shipped(self, kind: str, suffix: str = ".toml") -> list[Path]:
        """Its shipped files of `kind`, sorted."""
        folder = self.folder(kind)
        return sorted(folder.rglob(f"*{suffix}")) if folder is not None and folder.is_dir() else []


def load_object(target: str) -> Any:
    """The object a "module:attribute" string names (imports the module)."""
    module, _, attr = target.partition(":")
    obj = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


@dataclass
class _Registry:
    experiments: dict[str, Experiment]
    problems: list[str]
    owners: dict[tuple[str, str], Experiment]  # (kind, name) -> its experiment


def _entry_points():
    return importlib.metadata.entry_points(group=GROUP)


def build(entry_points) -> _Registry:
    """The registry from `entry_points` (importlib.metadata EntryPoint objects or the like: name, value, load(),
    dist). Raises RegistryError for two experiments claiming one name."""
    experiments: dict[str, Experiment] = {}
    problems: list[str] = []
    owners: dict[tuple[str, str], Experiment] = {}
    for ep in sorted(entry_points, key=lambda e: e.name):
        package = getattr(getattr(ep, "dist", None), "name", None) or ep.value.partition(":")[0]
        try:
            declared = ep.load()
            if callable(declared) and not isinstance(declared, Experiment):
                declared = declared()
        except Exception as e:  # a broken plugin is named, the others still work
            problems.append(f"experiment {ep.name!r} ({package}, {ep.value}) could not be loaded: "
                            f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}".rstrip(": "))
            continue
        if not isinstance(declared, Experiment):
            problems.append(f"experiment {ep.name!r} ({package}, {ep.value}) declares "
                            f"{type(declared).__name__}, not a scooplab.registry.Experiment")
            continue
        exp = Experiment(**{**declared.__dict__, "package": package})
        if exp.name in experiments:
            raise RegistryError(f"two installed experiments are named {exp.name!r}: "
                                f"{experiments[exp.name].package} and {package}")
        for kind in ("scenes", "controllers", "criteria", "papers", "importers"):
            for name in getattr(exp, kind):
                other = owners.get((kind, name))
                if other is not None:
                    raise RegistryError(f"{kind[:-1] if kind != 'criteria' else 'criterion'} {name!r} is declared by "
                                        f"two installed experiments: {other.name} ({other.package}) and "
                                        f"{exp.name} ({package}); uninstall one of them")
                owners[(kind, name)] = exp
        experiments[exp.name] = exp
    return _Registry(experiments, problems, owners)


@functools.cache
def _registry() -> _Registry:
    return build(_entry_points())


def reload() -> None:
    """Forget the loaded registry (after installing a plugin in this process, or in tests)."""
    _registry.cache_clear()
    for f in (controllers, criteria):
        f.cache_clear()


def experiments() -> dict[str, Experiment]:
    """The installed experiments, by name."""
    return dict(_registry().experiments)


def problems() -> list[str]:
    """One line per installed plugin that could not be loaded."""
    return list(_registry().problems)


def owner(kind: str, name: str) -> Experiment | None:
    """The experiment that declares `name` among its `kind` ("scenes", "controllers", "criteria", "papers")."""
    return _registry().owners.get((kind, name))


def _names(kind: str) -> dict[str, str]:
    return {name: target for exp in _registry().experiments.values() for name, target in getattr(exp, kind).items()}


def scenes() -> dict[str, str]:
    """Scene name -> "module:PlantClass", over every installed experiment."""
    return _names("scenes")


def plant_class(scene: str):
    """The plant class of `scene` (imports its module: a simulator's, for a simulated scene)."""
    return load_object(scenes()[scene])


@functools.cache
def controllers() -> dict[str, type]:
    """Controller name -> class (controllers import no simulator or driver, so importing them is cheap)."""
    return {name: load_object(target) for name, target in _names("controllers").items()}


@functools.cache
def criteria() -> dict[str, type]:
    """Criterion name -> class."""
    return {name: load_object(target) for name, target in _names("criteria").items()}


def importers() -> dict[str, str]:
    """Log format name -> "module:reader", over every installed experiment (`scooplab import`)."""
    return _names("importers")


def papers() -> dict[str, str]:
    """A protocol's `paper` value -> "module:attribute" of its report (`scooplab.report.paper.Paper`)."""
    return _names("papers")


def paper(key: str):
    """The `Paper` a protocol's `paper = KEY` names, or None."""
    target = papers().get(key)
    return load_object(target) if target else None


def quickstart() -> Path | None:
    """The protocol `scooplab run` runs with no argument: the first experiment's (by name) that declares one."""
    for exp in sorted(_registry().experiments.values(), key=lambda e: e.name):
        folder = exp.folder("protocols")
        if exp.quickstart and folder is not None and (folder / exp.quickstart).is_file():
            return folder / exp.quickstart
    return None


def real_time(scene: str) -> bool:
    """Whether `scene` drives hardware (or its emulation): one trial at a time, in the runner's process."""
    exp = owner("scenes", scene)
    return exp is not None and scene in exp.real_time_scenes


class View(Mapping):
    """A live, read-only mapping over one of the registry's tables (`scenes`, `controllers`, `criteria`), for the
    core modules' `SCENES` / `REGISTRY` / `CRITERIA` names: always what is installed now."""

    def __init__(self, table):
        self._table = table

    def __getitem__(self, key):
        return self._table()[key]

    def __iter__(self):
        return iter(self._table())

    def __len__(self):
        return len(self._table())

    def __repr__(self):
        return f"{type(self).__name__}({dict(self._table())!r})"


def describe() -> list[str]:
    """Lines for `scooplab list`: each experiment with its scenes, controllers, criteria, papers and protocols."""
    lines = []
    for exp in _registry().experiments.values():
        lines.append(f"{exp.name} ({exp.package}){': ' + exp.summary if exp.summary else ''}")
        for kind in ("scenes", "controllers", "criteria", "papers", "importers"):
            names = list(getattr(exp, kind))
            if names:
                lines.append(f"  {kind}: {', '.join(names)}")
        shipped = [p.name for p in exp.shipped("protocols")]
        if shipped:
            lines.append(f"  protocols ({exp.folder('protocols')}): {', '.join(shipped)}")
    return lines + [f"not loaded: {p}" for p in _registry().problems]


