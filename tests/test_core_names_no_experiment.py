"""The core names no experiment: a search of its modules (code, docstrings, help texts, messages) for the names the
installed experiments declare (their own names, scenes, controllers, criteria, papers) finds nothing, so a third
party's experiment has no privilege less than the two papers'."""

from __future__ import annotations

import re
from pathlib import Path

from scooplab import registry

PKG = Path(__file__).resolve().parents[1] / "scooplab"
# protocol, runner, log, study, the generic report, testing, the CLI and what they share; not the experiments,
# nor the rig's and robots' own support (scooplab/hw, scooplab/robots), nor the shipped protocol files
CORE = sorted([p for p in PKG.glob("*.py") if p.name != "__main__.py"]
              + [p for d in ("runner", "log", "study", "report", "check", "controllers", "sim", "importing", "traces")
                 for p in (PKG / d).rglob("*.py")])


def _names() -> set[str]:
    names = set()
    for exp in registry.experiments().values():
        if exp.package != "scooplab":
            continue  # a test's or the example's plugin, if installed, is not this package's privilege
        names |= {exp.name, *exp.scenes, *exp.controllers, *exp.criteria}
        names |= {f"paper {key}" for key in exp.papers}
    return names


def test_the_core_names_no_experiment_of_this_package():
    names = _names()
    assert {"tactile", "scooping", "tactile_ball", "reactive", "paper A"} <= names  # the search looks for something
    # a name on its own, or heading a trial id ("reactive__offset_mm=46__r000")
    pattern = re.compile(r"(?<![\w])(" + "|".join(sorted(map(re.escape, names), key=len, reverse=True))
                         + r")(?![A-Za-z0-9]|_(?!_))")
    hits = [f"{p.relative_to(PKG.parent)}:{i}: {line.strip()[:100]}"
            for p in CORE for i, line in enumerate(p.read_text().splitlines(), 1)
            if pattern.search(line)]
    assert not hits, f"{len(hits)} lines of the core name an experiment of this package:\n" + "\n".join(hits)
