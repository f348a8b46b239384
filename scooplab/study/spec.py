"""Study files: TOML -> validated `StudySpec`, checked against the base protocol's declared parameters.

A study is data, as a protocol is. Errors are `StudyError` (a `ProtocolError`): one line naming the file,
the line where known, the key and what was expected.

    [study]      name, kind ("tune" | "calibrate"), protocol (a path, relative to this file), seed,
                 budget (evaluations), sampler ("tpe" | "cmaes" | "random" | "grid"), repetitions (per
                 selected combination and evaluation; default the protocol's), split (a condition factor:
                 one search per value of it), description
    [space]      parameter = { uniform = [lo, hi] } | { log_uniform = [lo, hi] } | { int = [lo, hi] }
                 | { choice = [a, b, ...] }; `step = s` on uniform / int (a grid needs it on uniform)
    [select]     which of the protocol's condition combinations an evaluation runs: key = value | [values]
    [fidelity]   optional: repetitions = [r1, r2, ...] (increasing rungs; the last is the evaluation's),
                 pruner = "median" | "successive_halving", startup = evaluations before any is pruned
    [closing]    optional: repetitions = N, baseline = { parameter = value, ... } (default: the base protocol's
                 own values), seed (default: the protocol's + 1): after the budget, the best values and the
                 baseline each run once more on fresh seeds, and the report tests them against each other
                 (Fisher exact, per split group and pooled). The study chose its best on its own evaluations'
                 noise; only this fresh run says how good the choice is.
    [reference]  calibrate only: source = "paper" | a run directory; fit = [{ key = value | [values] }, ...]
                 (the reference rows fitted, any filter matching; every other row is held out)

Bounds must lie inside the parameter's declared range. A calibrate study searches assumed constants only
(`Param.evidence == "assumed"`), inside their plausible range (`Param.plausible`): sourced constants are
not fitted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from scooplab import controllers
from scooplab.derived import Selection, _same
from scooplab.params import Param, finite_number
from scooplab.protocol import NAME_RE, Protocol, ProtocolError, _show, _Validator, all_params, parse_toml, read_limited
from scooplab.protocol import load as load_protocol

KINDS = ("tune", "calibrate")
SAMPLERS = ("tpe", "cmaes", "random", "grid")
PRUNERS = ("median", "successive_halving")
DISTRIBUTIONS = ("uniform", "log_uniform", "int", "choice")
MAX_BUDGET = 100_000
MAX_GRID = 100_000  # points of one stepped dimension (a grid is built in memory)


class StudyError(ProtocolError):
    """A study file that cannot be used; `str(e)` is the one line a user sees."""


@dataclass(frozen=True)
class Dimension:
    """One searched parameter: its distribution and bounds (or choices), and an optional step."""

    name: str
    kind: str                       # one of DISTRIBUTIONS
    low: float | int | None = None
    high: float | int | None = None
    choices: tuple = ()
    step: float | int | None = None

    def grid(self) -> list:
        """The values a grid sampler visits."""
        if self.kind == "choice":
            return list(self.choices)
        n = int(math.floor((self.high - self.low) / self.step + 1e-9)) + 1
        vals = [self.low + i * self.step for i in range(n)]
        return [int(v) for v in vals] if self.kind == "int" else [round(v, 12) for v in vals]

    def describe(self) -> str:
        if self.kind == "choice":
            return f"{self.name} in {{{', '.join(map(str, self.choices))}}}"
        step = f" step {self.step:g}" if self.step else ""
        return f"{self.name} {self.kind.replace('_', '-')} [{self.low:g}, {self.high:g}]{step}"


@dataclass(frozen=True)
class Fidelity:
    rungs: tuple[int, ...]
    pruner: str = "median"
    startup: int = 4


@dataclass(frozen=True)
class Reference:
    source: str                     # "paper", a run directory (resolved), or "traces"
    fit: tuple[dict[str, Any], ...]  # filters over the reference table's key columns
    traces: Any = None              # source "traces": a `scooplab.study.trace_reference.TraceReference`

    def is_fit(self, row: dict[str, Any]) -> bool:
        from scooplab.report.calibration import is_fit

        return is_fit(self.fit, row)


@dataclass(frozen=True)
class Closing:
    repetitions: int
    baseline: dict[str, Any]
    seed: int


@dataclass
class StudySpec:
    path: Path
    text: bytes
    name: str
    kind: str
    protocol: Protocol
    seed: int
    budget: int
    sampler: str
    repetitions: int | None
    split: str | None
    description: str
    space: list[Dimension]
    select: Selection
    fidelity: Fidelity | None = None
    reference: Reference | None = None
    closing: Closing | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def direction(self) -> str:
        return "maximize" if self.kind == "tune" else "minimize"

    def rungs(self, reps: int | None = None) -> tuple[int | None, ...]:
        """The repetitions of each step of an evaluation (None: the protocol's own)."""
        final = reps or self.repetitions
        if self.fidelity is None or reps is not None:
            return (final,)
        return self.fidelity.rungs


def load(path: str | Path) -> StudySpec:
    """Read and validate a study file and its base protocol. Raises StudyError (one line)."""
    path = Path(path)
    raw = read_limited(path, StudyError)
    text, doc = parse_toml(raw, path, StudyError)
    return _StudyValidator(path, text).study(doc, raw)


class _StudyValidator(_Validator):
    def fail(self, key: str, message: str, table: str = "", index: int = 0):
        raise StudyError(self.path, message, key=key, line=self._line(table, index, key.split(".")[-1]))

    def table(self, doc: dict, name: str, required: bool = False) -> dict:
        if required and doc.get(name) is None:  # the protocol validator's own raises a ProtocolError
            raise StudyError(self.path, f"missing the [{name}] table", key=name)
        return super().table(doc, name)

    def study(self, doc: dict, raw: bytes) -> StudySpec:
        known = {"study", "space", "select", "fidelity", "reference", "closing"}
        for k in doc:
            if k not in known:
                self.fail(k, f"unknown table; expected one of {', '.join(sorted(known))}")
        head = self.table(doc, "study", required=True)
        self.known_keys(head, "study", ("name", "kind", "protocol", "seed", "budget", "sampler", "repetitions",
                                        "split", "description"))
        name = head.get("name")
        if not isinstance(name, str) or not NAME_RE.fullmatch(name):
            self.fail("study.name", "expected a name of letters, digits, '_', '.', '-' (1-80 characters)", "study")
        kind = head.get("kind")
        if kind not in KINDS:
            self.fail("study.kind", f"expected one of {', '.join(KINDS)}, got {_show(kind)}", "study")
        proto_path = head.get("protocol")
        if not isinstance(proto_path, str) or not proto_path or "\x00" in proto_path:
            self.fail("study.protocol", "expected the base protocol's path (relative to this file)", "study")
        base_path = (self.path.parent / proto_path) if not Path(proto_path).is_absolute() else Path(proto_path)
        try:
            protocol = load_protocol(base_path)
        except ProtocolError as e:
            self.fail("study.protocol", f"the base protocol: {e}", "study")
        seed = self.integer(head, "study", "seed", 0, 0, 2**63 - 1)
        sampler = head.get("sampler", "tpe")
        if sampler not in SAMPLERS:
            self.fail("study.sampler", f"expected one of {', '.join(SAMPLERS)}, got {_show(sampler)}", "study")
        reps = self.integer(head, "study", "repetitions", None, 1, 100_000)
        description = head.get("description", "")
        if not isinstance(description, str):
            self.fail("study.description", "expected a string", "study")

        select = self.selection(self.table(doc, "select"), protocol)
        split = head.get("split")
        if split is not None and (not isinstance(split, str) or not self._is_factor(protocol, select, split)):
            self.fail("study.split", f"expected a key the protocol's [[conditions]] blocks set (one search per "
                      f"value of it), got {_show(split)}", "study")
        self.kind = kind
        space = self.space(self.table(doc, "space", required=True), protocol, select, kind, split)
        if sampler == "grid":
            for d in space:
                if d.kind == "log_uniform" or (d.kind == "uniform" and d.step is None):
                    self.fail(f"space.{d.name}", "a grid sampler needs step = s on a uniform (a log_uniform has "
                              "no grid: use choice)", "space")
        grid_size = math.prod(len(d.grid()) for d in space) if sampler == "grid" else None
        budget = self.integer(head, "study", "budget", grid_size, 1, MAX_BUDGET)
        if budget is None:
            self.fail("study.budget", "expected the number of evaluations (an integer >= 1)", "study")
        if grid_size is not None and budget > grid_size:
            budget = grid_size  # a grid has no more points to give
        fidelity = self.fidelity(self.table(doc, "fidelity"), reps)
        if fidelity is not None:
            reps = fidelity.rungs[-1]
        reference = None
        if kind == "calibrate":
            reference = self.reference(self.table(doc, "reference", required=True), protocol)
        elif "reference" in doc:
            self.fail("reference", "a tune study has no reference table (that is for kind = \"calibrate\")")
        closing = self.closing(self.table(doc, "closing"), protocol, space)
        spec = StudySpec(self.path, raw, name, kind, protocol, seed, budget, sampler, reps, split, description,
                         space, select, fidelity, reference, closing)
        if not _selected_combinations(spec):
            self.fail("select", "selects none of the protocol's condition combinations", "select")
        if reference is not None and reference.traces is not None:
            self.trace_settings(spec)
        return spec

    def trace_settings(self, spec: StudySpec) -> None:
        """Every log's own settings are those of every selected condition (the simulated trial for a log runs at
        the log's settings)."""
        from scooplab.study import trace_reference as tr

        fit, held = tr.logs(spec.reference.traces)
        for params in _selected_combinations(spec):
            problem = tr.check_settings(fit + held, params)
            if problem:
                self.fail("reference.run", problem, "reference")

    def _declared(self, protocol: Protocol, controller: str | None) -> dict[str, Param]:
        return all_params(protocol.scene, controller, protocol.criterion)

    def _any_param(self, protocol: Protocol) -> dict[str, Param]:
        out = dict(self._declared(protocol, None))
        for c in controllers.for_scene(protocol.scene).values():
            out.update(c.PARAMS)
        return out

    def selection(self, tab: dict, protocol: Protocol) -> Selection:
        spec = {"controller": None, **self._any_param(protocol)}
        for k, v in tab.items():
            if k not in spec:
                self.fail(f"select.{k}", "unknown parameter", "select")
            items = v if isinstance(v, list) else [v]
            if not items:
                self.fail(f"select.{k}", "expected a value or a non-empty list", "select")
            for item in items:
                problem = (None if isinstance(item, str) else "expected a controller name") if k == "controller" \
                    else spec[k].check(item)
                if problem:
                    self.fail(f"select.{k}", problem, "select")
        return Selection(dict(tab))

    def _is_factor(self, protocol: Protocol, select: Selection, key: str) -> bool:
        return any(key in c.values for c in protocol.conditions)

    def space(self, tab: dict, protocol: Protocol, select: Selection, kind: str, split: str | None
              ) -> list[Dimension]:
        if not tab:
            self.fail("space", "expected at least one searched parameter", "space")
        declared = self._any_param(protocol)
        noisy = {n.param for n in protocol.noise}
        out = []
        for k, v in tab.items():
            key = f"space.{k}"
            if k not in declared:
                self.fail(key, "unknown parameter of the base protocol's scene, controllers and criterion", "space")
            if k in noisy:
                self.fail(key, "the base protocol draws this parameter from its [noise] model; a searched "
                          "parameter cannot also be noise", "space")
            if k == split or k in select.where:
                self.fail(key, "a searched parameter cannot also be the split factor or a [select] key", "space")
            p = declared[k]
            if kind == "calibrate" and p.evidence != "assumed":
                what = p.evidence or "not declared assumed"
                self.fail(key, f"a calibration fits assumed constants only; this parameter is {what} (its "
                          "declaration says so)", "space")
            if not isinstance(v, dict):
                self.fail(key, "expected { uniform = [lo, hi] } (or log_uniform, int, choice)", "space")
            kinds = [d for d in v if d in DISTRIBUTIONS]
            extra = [x for x in v if x not in DISTRIBUTIONS and x != "step"]
            if len(kinds) != 1 or extra:
                self.fail(key, f"expected one of {', '.join(DISTRIBUTIONS)} (and optionally step)", "space")
            out.append(self.dimension(k, kinds[0], v, p, key))
        return out

    def dimension(self, name: str, kind: str, v: dict, p: Param, key: str) -> Dimension:
        args, step = v[kind], v.get("step")
        ptype = type(p.default)
        if kind == "choice":
            if not isinstance(args, list) or not args:
                self.fail(key, "expected choice = [a non-empty list of values]", "space")
            for a in args:
                problem = p.check(a)
                if problem:
                    self.fail(key, f"choice {_show(a)}: {problem}", "space")
            if len({repr(a) for a in args}) != len(args):
                self.fail(key, "expected distinct choices", "space")
            if step is not None:
                self.fail(key, "a choice takes no step", "space")
            return Dimension(name, kind, choices=tuple(args))
        if ptype not in (int, float) or (kind != "int" and ptype is int):
            want = "int or choice" if ptype is int else "choice"
            self.fail(key, f"this parameter is {ptype.__name__}-valued: expected {want}", "space")
        if not isinstance(args, list) or len(args) != 2 or not all(finite_number(a) for a in args):
            self.fail(key, f"expected {kind} = [low, high] (two finite numbers)", "space")
        lo, hi = args
        if kind == "int" and not all(isinstance(a, int) for a in args):
            self.fail(key, "expected int = [two integers]", "space")
        if not lo < hi:
            self.fail(key, f"expected low < high, got [{lo}, {hi}]", "space")
        if kind == "log_uniform" and lo <= 0:
            self.fail(key, "log_uniform needs low > 0", "space")
        if self.kind == "calibrate" and p.plausible is not None and not (p.plausible[0] <= lo and hi <= p.plausible[1]):
            self.fail(key, f"bounds [{lo:g}, {hi:g}] outside the assumed constant's plausible range "
                      f"[{p.plausible[0]:g}, {p.plausible[1]:g}] (its declaration gives the reasoning)", "space")
        if (p.lo is not None and lo < p.lo) or (p.hi is not None and hi > p.hi):
            rng = f"[{'-inf' if p.lo is None else f'{p.lo:g}'}, {'inf' if p.hi is None else f'{p.hi:g}'}]"
            self.fail(key, f"bounds [{lo:g}, {hi:g}] outside the parameter's declared range {rng}", "space")
        if step is not None:
            if kind == "log_uniform":
                self.fail(key, "log_uniform takes no step", "space")
            if not finite_number(step) or step <= 0 or (kind == "int" and not isinstance(step, int)):
                self.fail(key, "expected step > 0 (an integer for int)", "space")
            if step > hi - lo:
                self.fail(key, "expected step <= high - low", "space")
            if (hi - lo) / step >= MAX_GRID:
                self.fail(key, f"expected at most {MAX_GRID} steps between low and high", "space")
        if kind == "int":
            return Dimension(name, kind, int(lo), int(hi), step=int(step or 1))
        return Dimension(name, kind, float(lo), float(hi), step=None if step is None else float(step))

    def fidelity(self, tab: dict, reps: int | None) -> Fidelity | None:
        if not tab:
            return None
        self.known_keys(tab, "fidelity", ("repetitions", "pruner", "startup"))
        rungs = tab.get("repetitions")
        if (not isinstance(rungs, list) or len(rungs) < 2
                or not all(isinstance(r, int) and not isinstance(r, bool) and 1 <= r <= 100_000 for r in rungs)
                or any(b <= a for a, b in zip(rungs, rungs[1:], strict=False))):
            self.fail("fidelity.repetitions", "expected an increasing list of two or more repetition counts "
                      "(e.g. [2, 8])", "fidelity")
        if reps is not None and rungs[-1] != reps:
            self.fail("fidelity.repetitions", f"the last rung is the evaluation's repetitions: expected it to "
                      f"be study.repetitions ({reps})", "fidelity")
        pruner = tab.get("pruner", "median")
        if pruner not in PRUNERS:
            self.fail("fidelity.pruner", f"expected one of {', '.join(PRUNERS)}", "fidelity")
        startup = self.integer(tab, "fidelity", "startup", 4, 0, 10_000)
        return Fidelity(tuple(rungs), pruner, startup)

    def closing(self, tab: dict, protocol: Protocol, space: list[Dimension]) -> Closing | None:
        if not tab:
            return None
        self.known_keys(tab, "closing", ("repetitions", "baseline", "seed"))
        reps = self.integer(tab, "closing", "repetitions", None, 1, 100_000)
        if reps is None:
            self.fail("closing.repetitions", "expected an integer in 1 .. 100000", "closing")
        baseline = tab.get("baseline", {})
        if not isinstance(baseline, dict):
            self.fail("closing.baseline", "expected a table of searched parameters and their values", "closing")
        searched = {d.name for d in space}
        declared = self._any_param(protocol)
        for k, v in baseline.items():
            if k not in searched:
                self.fail("closing.baseline", f"{_show(k)} is not a searched parameter ([space])", "closing")
            problem = declared[k].check(v)
            if problem:
                self.fail("closing.baseline", f"{k}: {problem}", "closing")
        seed = self.integer(tab, "closing", "seed", (protocol.seed + 1) % 2**63, 0, 2**63 - 1, shown="2^63-1")
        return Closing(reps, dict(baseline), seed)

    def reference(self, tab: dict, protocol: Protocol) -> Reference:
        from scooplab.report.calibration import fit_problem
        from scooplab.study.reference import ReferenceError, reference_rows

        if tab.get("source") == "traces":
            return self.trace_reference(tab, protocol)
        self.known_keys(tab, "reference", ("source", "fit"))
        if protocol.paper not in ("A", "B"):
            self.fail("study.protocol", "a calibration compares with a paper's Table I: the base protocol "
                      "names no paper", "study")
        source = tab.get("source", "paper")
        if not isinstance(source, str) or not source or "\x00" in source:
            self.fail("reference.source", 'expected "paper" or a run directory', "reference")
        if source != "paper":
            source = str(self.path.parent / source) if not Path(source).is_absolute() else source
        try:
            rows = reference_rows(protocol.paper, source)
        except ReferenceError as e:
            self.fail("reference.source", str(e), "reference")
        fit = tab.get("fit")
        problem = fit_problem(protocol.paper, fit, rows)
        if problem:
            self.fail("reference.fit", problem, "reference")
        ref = Reference(source, tuple(dict(f) for f in fit))
        return ref

    def trace_reference(self, tab: dict, protocol: Protocol) -> Reference:
        """`source = "traces"`: imported trials, channels with spreads, fit globs (`trace_reference.from_table`)."""
        from scooplab.study import trace_reference as tr

        ref = tr.from_table(self, tab)
        return Reference("traces", tuple({"source": g} for g in ref.fit), ref)


def _selected_combinations(spec: StudySpec) -> list[dict[str, Any]]:
    """The params of each of the base protocol's combinations that the selection keeps."""
    out = []
    for cond, _values, _stem, params in spec.protocol.combinations():
        merged = {**params, "controller": cond.controller}
        if all(spec.select.accepts(k, merged.get(k)) for k in spec.select.where):
            out.append(merged)
    return out


def split_values(spec: StudySpec) -> list[Any]:
    """The split factor's values among the selected combinations, in protocol order ([None] without a split)."""
    if spec.split is None:
        return [None]
    seen: list[Any] = []
    for params in _selected_combinations(spec):
        v = params.get(spec.split)
        if not any(_same(v, s) for s in seen):
            seen.append(v)
    return seen
