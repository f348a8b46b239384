"""The validation of a protocol's document, key by key, against what its scene, controllers and criterion declare:
every problem one `ProtocolError` naming the file, the line where known, the key and what was expected, with a
suggestion only from the keys valid where the bad one was written. `scooplab.protocol.loads` runs it."""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from scooplab import calibrations, controllers, outcome, registry, sim
from scooplab.params import Param, finite_number
from scooplab.protocol_model import (
    BLOCK_KEYS,
    CALIBRATION_KEYS,
    MAX_COMBINATIONS,
    MAX_TRIALS,
    NAME_RE,
    PROTOCOL_KEYS,
    TABLES,
    Calibration,
    Condition,
    Noise,
    Protocol,
    ProtocolError,
    all_params,
)
from scooplab.sim.physics import PhysicsSpec
from scooplab.text import show as _show


class _Validator:
    """Checks a parsed document; knows where each key is in the text for the error message."""

    def __init__(self, path: Path, text: str, pinned: dict | None = None):
        # TOML lines end at "\n" (or "\r\n"); splitlines() also splits at "\x85", "\u2028" ... in strings and
        # comments, which shifted every line number after them
        self.path, self.lines, self.pinned = path, text.split("\n"), pinned

    def fail(self, key: str, message: str, table: str = "", index: int = 0, line: int | None = None):
        line = line or self._line(table, index, key.split(".")[-1])
        raise ProtocolError(self.path, message, key=key, line=line)

    def _header_line(self, name: str) -> int | None:
        """The line of the first header [name], [[name]] or [name.sub...] (a table the file opens), or None."""
        header = re.compile(rf"^\s*\[\[?\s*{re.escape(name)}\s*(\]|\.)")
        return next((i + 1 for i, line in enumerate(self.lines) if header.match(line)), None)

    def _line(self, table: str, index: int, key: str) -> int | None:
        """The line of `key` inside the `index`-th occurrence of [table] / [[table]] (best effort)."""
        start, seen = 0, -1
        if table:
            header = re.compile(rf"^\s*\[\[?\s*{re.escape(table)}\s*\]\]?\s*(#.*)?$")
            for i, line in enumerate(self.lines):
                if header.match(line):
                    seen += 1
                    if seen == index:
                        start = i
                        break
            else:  # no [table] header: the key may be a sub-table of its own ([defaults.box])
                return self._header_line(f"{table}.{key}")
        for i in range(start, len(self.lines)):
            line = self.lines[i].lstrip()
            if i > start and table and line.startswith("["):
                break
            # `key =` by plain string comparison: the key comes from the file, and compiling a regex of a
            # megabyte key took seconds
            if line.startswith(key) and line[len(key):].lstrip().startswith("="):
                return i + 1
        return (self._header_line(f"{table}.{key}") or start + 1) if table else None

    def table(self, doc: dict, name: str, required: bool = False) -> dict:
        value = doc.get(name)
        if value is None:
            if required:
                raise ProtocolError(self.path, f"missing the [{name}] table", key=name)
            return {}
        if not isinstance(value, dict):
            self.fail(name, "expected a table")
        return value

    def known_keys(self, tab: dict, table: str, allowed: tuple[str, ...]) -> None:
        """Fail on the first key of [table] that is not in `allowed` (suggesting the closest of them)."""
        for k in tab:
            if k not in allowed:
                self.fail(f"{table}.{k}", f"unknown key; expected {', '.join(allowed)}{_suggest(k, allowed)}", table)

    def integer(self, tab: dict, table: str, key: str, default, lo: int, hi: int, shown: str = ""):
        """[table]'s integer `key` in lo .. hi (`default` when absent)."""
        v = tab.get(key, default)
        if v is default:
            return v
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            self.fail(f"{table}.{key}", f"expected an integer in {lo} .. {shown or hi}", table)
        return v

    def protocol(self, doc: dict, raw: bytes) -> Protocol:
        if "protocol" not in doc and doc and set(doc) <= set(calibrations.FILE_KEYS):
            stem = Path(self.path).stem
            raise ProtocolError(self.path, f"a calibration file, not a protocol: a protocol on scene "
                                f"{_show(doc.get('scene'))} uses it by name, [calibration] use = \"{stem}\"")
        for k in doc:
            if k not in TABLES:
                # a misspelt header ([protcol]) has no `key =` line: name the header's line
                self.fail(k, f"unknown table; expected one of {', '.join(sorted(TABLES))}{_suggest(k, TABLES)}",
                          line=self._header_line(k) or self._line("", 0, k))
        head = self.table(doc, "protocol", required=True)
        self.known_keys(head, "protocol", PROTOCOL_KEYS)
        name = head.get("name")
        if not isinstance(name, str) or not NAME_RE.fullmatch(name):  # match's "$" would allow a final "\n"
            self.fail("protocol.name", "expected a name of letters, digits, '_', '.', '-' (1-80 characters)",
                      "protocol")
        paper = head.get("paper", "")
        if paper != "" and (not isinstance(paper, str) or paper not in registry.papers()):
            known = ", ".join(f'"{k}"' for k in registry.papers())
            self.fail("protocol.paper", f'expected the paper whose report applies ({known}) or ""', "protocol")
        scene = head.get("scene")
        if not isinstance(scene, str) or scene not in sim.SCENES:  # a list or table is not even hashable
            self.fail("protocol.scene", f"unknown scene {_show(scene)}; expected one of {', '.join(sim.SCENES)}",
                      "protocol")
        seed = self.integer(head, "protocol", "seed", 0, 0, 2**63 - 1, shown="2^63-1")
        description = head.get("description", "")
        if not isinstance(description, str):
            self.fail("protocol.description", "expected a string", "protocol")

        physics = self.physics(self.table(doc, "physics"))
        out_tab = dict(self.table(doc, "outcome"))
        criterion = out_tab.pop("criterion", outcome.default_criterion(scene))
        fitting = [n for n, c in outcome.CRITERIA.items() if scene in c.SCENES]
        if not isinstance(criterion, str) or criterion not in fitting:
            self.fail("outcome.criterion", f"unknown criterion {_show(criterion)} for scene {scene}; expected one "
                      f"of {', '.join(fitting)}", "outcome")
        crit_params = outcome.CRITERIA[criterion].PARAMS
        self.values(out_tab, crit_params, "outcome", fixed=("criterion",))

        shared = all_params(scene, None, criterion)
        any_ctrl = {k: v for c in controllers.for_scene(scene).values() for k, v in c.PARAMS.items()}
        dflt = self.table(doc, "defaults")
        self.values(dflt, {**any_ctrl, **shared}, "defaults")
        noise = self.noise(self.table(doc, "noise"), {**any_ctrl, **shared})
        conditions = self.conditions(doc.get("conditions"), scene, criterion)
        calib = None
        if "calibration" in doc:
            calib = self.calibration(self.table(doc, "calibration"), paper, scene, {**any_ctrl, **shared}, noise)
            self.not_reset(calib, dflt, out_tab, conditions)
        protocol = Protocol(self.path, raw, name, paper, scene, seed, description, physics, dflt, noise,
                            conditions, criterion, out_tab, calib)
        self.count(protocol)
        return protocol

    def calibration(self, tab: dict, paper: str, scene: str, spec: dict[str, Param],
                    noise: list[Noise]) -> Calibration:
        from scooplab.report.calibration import fit_problem, paper_rows

        self.known_keys(tab, "calibration", CALIBRATION_KEYS)
        use = ""
        if "use" in tab:
            use, (study, fit_paper, fit, values) = tab["use"], self.shipped(tab, paper, scene)
        else:
            study = tab.get("study")
            if not isinstance(study, str) or not NAME_RE.fullmatch(study):
                self.fail("calibration.study", "expected the study's name (letters, digits, '_', '.', '-'), or a "
                          "shipped calibration: use = \"<name>\"" + _shipped_hint(scene), "calibration")
            if paper not in ("A", "B"):
                self.fail("calibration", "an inline calibration's fit rows are a paper's Table I rows: [protocol] "
                          "names no paper" + _shipped_hint(scene), "calibration")
            fit_paper, fit, values = paper, tab.get("fit"), tab.get("values")
        # a shipped calibration with fit = [] fitted no Table I row (a trace calibration, on a rig's own logs, whose
        # study names them): every row is held out. An inline calibration names its rows.
        problem = None if fit == [] and "use" in tab else fit_problem(fit_paper, fit, paper_rows(fit_paper))
        if problem:
            self.fail("calibration.fit", problem, "calibration")
        if not isinstance(values, dict) or not values:
            self.fail("calibration.values", "expected a table of the fitted values, e.g. { name = 1.0 }",
                      "calibration")
        noisy = {n.param for n in noise}
        assumed = [k for k, p in spec.items() if p.evidence == "assumed"]
        for k, v in values.items():
            key = f"calibration.values.{k}"
            p = spec.get(k)
            # the line of `k =` under [calibration.values], else of the inline `values = {...}`, else of `use`
            line = self._line("calibration.values", 0, k) or self._line("calibration", 0, "use" if use else "values")
            if p is None:
                self.fail(key, "unknown parameter" + _suggest(k, assumed), line=line)
            if p.evidence != "assumed":
                self.fail(key, f"a calibration fits assumed constants only; this parameter is "
                          f"{p.evidence or 'not declared assumed'} (its declaration says so)", line=line)
            problem = p.check(v)
            lo, hi = p.plausible or (-math.inf, math.inf)
            if problem is None and not lo <= v <= hi:
                problem = f"expected a value inside its declared plausible range {lo:g} .. {hi:g}, got {v}"
            if problem:
                self.fail(key, problem, line=line)
            if k in noisy:
                self.fail(key, "also drawn by [noise]: a fitted constant has one value", line=line)
        return Calibration(study, tuple(dict(f) for f in fit), dict(values), use)

    def shipped(self, tab: dict, paper: str, scene: str) -> tuple[str, str, Any, Any]:
        """(study, paper, fit, values) of `[calibration] use = "<name>"`: a shipped calibration of this scene
        (or, with a pinned record, the record's study, fit and values)."""
        extra = [k for k in tab if k != "use"]
        if extra:
            self.fail(f"calibration.{extra[0]}", "use = ... names a shipped calibration, which states its own study, "
                      "fit and values: write either use = \"<name>\" or study, fit and values (your own)",
                      "calibration")
        try:
            cal = calibrations.load(tab["use"])
        except calibrations.CalibrationError as e:
            self.fail("calibration.use", str(e), "calibration")
        if scene not in cal.scenes:
            self.fail("calibration.use", f"{cal.name} calibrates scene {cal.scene}, not this protocol's scene "
                      f"{scene}{_shipped_hint(scene) or f'; no shipped calibration applies to {scene}'}",
                      "calibration")
        if paper and paper != cal.paper:
            self.fail("calibration.use", f"{cal.name} was fitted on paper {cal.paper}'s Table I rows; this "
                      f"protocol is paper {paper}'s", "calibration")
        if self.pinned is not None:  # from a log, untrusted: fit and values are checked as any others
            p = self.pinned
            study = p.get("study") if isinstance(p.get("study"), str) else cal.study
            return study, cal.paper, p.get("fit"), p.get("values")
        return cal.study, cal.paper, [dict(f) for f in cal.fit], dict(cal.values)

    def not_reset(self, calib: Calibration, dflt: dict, out_tab: dict, conditions: list[Condition]) -> None:
        """A fitted value is set once: [defaults], [outcome] and the conditions may not set it again."""
        for table, tab, i in [("defaults", dflt, 0), ("outcome", out_tab, 0),
                              *(("conditions", c.values, c.index) for c in conditions)]:
            for k in tab:
                if k in calib.values:
                    self.fail(f"{table}.{k}", f"set by [calibration] (study {calib.study}); to run another value, "
                              "use a protocol without that calibration", table, i)

    def physics(self, tab: dict) -> PhysicsSpec:
        spec = {"timestep_s": Param(0.001, "", lo=1e-5, hi=0.1),
                "control_timestep_s": Param(0.002, "", lo=1e-5, hi=1.0),
                "solver_iterations": Param(20, "", lo=1, hi=1000),
                "gravity_m_s2": Param(9.81, "", lo=0.0, hi=100.0),
                "friction": Param("cone", "", choices=("cone", "pyramid"))}
        self.values(tab, spec, "physics")
        phys = PhysicsSpec(**{k: tab.get(k, p.default) for k, p in spec.items()})
        ratio = phys.control_timestep_s / phys.timestep_s
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            self.fail("physics.control_timestep_s", f"expected a whole multiple of timestep_s "
                      f"({phys.timestep_s}), got {phys.control_timestep_s}", "physics")
        return phys

    def values(self, tab: dict, spec: dict[str, Param], table: str, index: int = 0, lists: bool = False,
               fixed: tuple[str, ...] = (), controller: str = "", listed: bool = False):
        """Check each key of `tab` against `spec` (the parameters valid where it is written; `fixed`: that
        table's other keys, for suggestions). In a condition block, `controller` is the block's controller and
        `listed` says it is one of a list."""
        for k, v in tab.items():
            if k not in spec:
                self.fail(f"{table}.{k}", _unknown(k, spec, fixed, controller, listed), table, index)
            items = v if (lists and isinstance(v, list)) else [v]
            if lists and isinstance(v, list) and not v:
                self.fail(f"{table}.{k}", "expected a non-empty list", table, index)
            for item in items:
                problem = spec[k].check(item)
                if problem:
                    self.fail(f"{table}.{k}", problem, table, index)

    def noise(self, tab: dict, spec: dict[str, Param]) -> list[Noise]:
        out = []
        for k, v in tab.items():
            if k not in spec:
                self.fail(f"noise.{k}", "unknown parameter" + _suggest(k, spec), "noise")
            if not isinstance(spec[k].default, float):
                self.fail(f"noise.{k}", "noise applies to numeric (float) parameters only", "noise")
            if not isinstance(v, dict) or len(v) != 1 or next(iter(v)) not in ("normal", "uniform"):
                self.fail(f"noise.{k}", "expected { normal = [mean, sd] } or { uniform = [low, high] }", "noise")
            kind, args = next(iter(v.items()))
            if (not isinstance(args, list) or len(args) != 2
                    or not all(finite_number(a) for a in args)):
                self.fail(f"noise.{k}", f"expected {kind} = [two finite numbers]", "noise")
            a, b = float(args[0]), float(args[1]) + 0.0  # + 0.0: numpy's normal refuses an sd of -0.0
            if (kind == "normal" and b < 0) or (kind == "uniform" and b < a):
                self.fail(f"noise.{k}", "expected sd >= 0" if kind == "normal" else "expected low <= high",
                          "noise")
            if kind == "uniform" and not math.isfinite(b - a):  # numpy's uniform raises OverflowError on each draw
                self.fail(f"noise.{k}", "expected high - low below 1.8e308", "noise")
            out.append(Noise(k, kind, a, b))
        return out

    def conditions(self, conds: Any, scene: str, criterion: str) -> list[Condition]:
        if conds is None:
            raise ProtocolError(self.path, "no [[conditions]]: a protocol needs at least one", key="conditions")
        if not isinstance(conds, list) or not all(isinstance(c, dict) for c in conds):
            self.fail("conditions", "expected [[conditions]] tables")
        out = []
        fitting = controllers.for_scene(scene)
        for i, c in enumerate(conds):
            c = dict(c)
            ctrl = c.pop("controller", None)
            # a list of controllers is a factor like any other list: one block per controller, in list order
            names = ctrl if isinstance(ctrl, list) else [ctrl]
            if not names:
                self.fail("conditions.controller", f"expected a controller name or a non-empty list of them "
                          f"(one of {', '.join(fitting)})", "conditions", i)
            for name in names:
                if not isinstance(name, str) or name not in fitting:  # a list or table is not even hashable
                    known = isinstance(name, str) and name in controllers.REGISTRY
                    self.fail("conditions.controller", f"controller {_show(name)}"
                              f"{f' does not drive scene {scene}' if known else ' is unknown'}; expected one of "
                              f"{', '.join(fitting)}", "conditions", i)
            reps = c.pop("repetitions", 1)
            if isinstance(reps, bool) or not isinstance(reps, int) or not 1 <= reps <= 100_000:
                self.fail("conditions.repetitions", "expected an integer in 1 .. 100000", "conditions", i)
            for name in names:
                self.values(c, all_params(scene, name, criterion), "conditions", i, lists=True, fixed=BLOCK_KEYS,
                            controller=name, listed=isinstance(ctrl, list))
            for k, v in c.items():
                for item in v if isinstance(v, list) else [v]:
                    if isinstance(item, str) and not _fits_a_file_name(item):
                        self.fail(f"conditions.{k}", "a condition's values name its trials' files (trials/<trial "
                                  "id>.mcap): expected no '/', '\\' or non-printable characters (a path belongs "
                                  "in [defaults])", "conditions", i)
            out.extend(Condition(name, dict(c), reps, i) for name in names)
        return out

    def count(self, protocol: Protocol) -> None:
        total = combinations = 0
        for c in protocol.conditions:
            n = math.prod(len(v) if isinstance(v, list) else 1 for v in c.values.values())
            combinations += n
            total += n * c.repetitions
            if total > MAX_TRIALS:
                self.fail("conditions", f"expands to more than {MAX_TRIALS} trials", "conditions", c.index)
            if combinations > MAX_COMBINATIONS:  # before any is built
                self.fail("conditions", f"expands to more than {MAX_COMBINATIONS} distinct parameter combinations "
                          "(before repetitions)", "conditions", c.index)
        ids: dict[str, int] = {}
        for c, _, stem, params in protocol.combinations():
            if stem in ids:
                shown = stem if len(stem) <= 200 else stem[:200] + "..."  # a value may be megabytes long
                self.fail("conditions", f"the same trial ({shown}) appears twice (also in block "
                          f"{ids[stem] + 1})", "conditions", c.index)
            ids[stem] = c.index
            # a controller rejects what it cannot do (an unreachable fingertip set point) when it is built: say
            # so now, at the condition's line, rather than as an error in every one of its trials
            try:
                controllers.make(c.controller, params)
            except ValueError as e:
                self.fail("conditions", f"{c.controller} cannot run this condition: {e}", "conditions", c.index)


def check_calibration(name: str) -> calibrations.ShippedCalibration:
    """The shipped calibration `name`, checked as a protocol on its scene would check it (its fit rows against
    its paper's Table I; each value a declared assumed constant of the scene, inside its plausible range).
    Raises ProtocolError (one line, naming the calibration's file)."""
    try:
        cal = calibrations.load(name)
    except calibrations.CalibrationError as e:
        raise ProtocolError(calibrations.path_of(name), str(e)) from None
    if cal.scene not in sim.SCENES:
        raise ProtocolError(cal.path, f"unknown scene {_show(cal.scene)}; expected one of {', '.join(sim.SCENES)}",
                            key="scene")
    if cal.paper not in registry.papers():
        known = ", ".join(f'"{k}"' for k in registry.papers())
        raise ProtocolError(cal.path, f"expected one of the installed papers ({known})", key="paper")
    criterion = outcome.default_criterion(cal.scene)
    spec = {k: v for c in controllers.for_scene(cal.scene).values() for k, v in c.PARAMS.items()}
    spec.update(all_params(cal.scene, None, criterion))
    text = cal.path.read_text(encoding="utf-8")
    v = _Validator(cal.path, text)
    v.calibration({"use": name}, "", cal.scene, spec, [])
    return cal


def _fits_a_file_name(value: str) -> bool:
    """A condition's string value can go into a trial id, which names the trial's files: one path component."""
    return value.isprintable() and "/" not in value and "\\" not in value


def _suggest(key: str, candidates: Iterable[str]) -> str:
    """"; did you mean 'x'?" for the closest of `candidates` (the keys valid where `key` was written), or ""."""

    candidates = list(candidates)
    if len(key) > 2 * max(map(len, candidates), default=0):  # too long to be close (and slow to compare, if huge)
        return ""
    close = difflib.get_close_matches(key, candidates, n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def _unknown(key: str, spec: dict[str, Param], fixed: tuple[str, ...], controller: str, listed: bool) -> str:
    """Why `key` is not accepted here: in a condition block, a parameter of another controller says whose it
    is (a guess among this block's keys would mislead); otherwise the closest key valid here."""
    if controller:
        scenes = set(controllers.REGISTRY[controller].SCENES)  # owners that could drive this block's scene
        owners = [n for n, c in controllers.REGISTRY.items()
                  if n != controller and key in c.PARAMS and scenes & set(c.SCENES)]
        if owners:
            fix = ("every parameter of a block with a list of controllers must be each one's: write one "
                   "[[conditions]] block per controller") if listed else f"set it in a block of {owners[0]}"
            return f"not a parameter of controller {controller} (it is {' and '.join(owners)}'s); {fix}"
        return f"unknown parameter for controller {controller}" + _suggest(key, [*fixed, *spec])
    return "unknown parameter" + _suggest(key, [*fixed, *spec])


def _shipped_hint(scene: str) -> str:
    """"; shipped for <scene>: use = ..." naming the shipped calibrations of `scene`, or ""."""
    try:
        names = calibrations.for_scene(scene)
    except calibrations.CalibrationError:
        return ""
    return f"; shipped for {scene}: " + " or ".join(f'use = "{n}"' for n in names) if names else ""
