"""The study engine: an Optuna study whose every evaluation is an ordinary scooplab run.

    STUDY_DIR/
      study.json               what the report needs: kind, paper, reference and fit rows, storage, groups
      study.toml               a copy of the study file as run
      study.db                 Optuna's RDB storage (SQLite), unless --storage names another
      evals/[GROUP/]NNNN/      one run directory per evaluation (resumable like any run)
      best.toml                the base protocol with the best values set (rewritten at the end of a session)

An evaluation: the sampler's values go into a derived protocol (`scooplab.derived.derive`: the base with the
values in [defaults], narrowed to the selected conditions), the runner runs it into evals/NNNN (pool or Ray,
resume, progress), and the objective is computed from the run's logs (`scooplab.study.objective`). Trial
ids do not depend on the values, so every evaluation draws the same seeds (common random numbers).

Resume and sharing. The loop uses Optuna's ask-and-tell with a heartbeat of its own; an evaluation whose
process died is taken over and resumed in its own directory (`scooplab.study.storage`). Several processes,
here or on other machines, share one study through one storage; each counts the evaluations finished and
running before it asks for another, so at most one extra evaluation per process may start in a race.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from scooplab.derived import Selection, derive
from scooplab.protocol import Protocol, ProtocolError, loads
from scooplab.study.sampling import group_label, make_pruner, make_sampler, sampler_seed, suggest  # noqa: F401
from scooplab.study.spec import StudySpec, split_values
from scooplab.study.storage import (
    Heartbeat,
    best_of,
    counted,
    default_storage,
    open_storage,
    owner_here,
    recover,
    root_number,
)


class StudyRunError(Exception):
    """The study cannot go on (another study's settings in this storage, an evaluation that failed); one line."""


class EvaluationStopped(KeyboardInterrupt):
    """The runner stopped an evaluation (Ctrl-C, SIGTERM, trials that cannot be written): it stays RUNNING in the
    storage, to be resumed by the next session. `reason`: the runner's last note, if any."""

    def __init__(self, reason: str = ""):
        super().__init__(reason)
        self.reason = reason


@dataclass
class StudyOptions:
    study_dir: Path
    storage: str | None = None
    workers: int | None = None
    executor: str = "local"
    address: str | None = None
    rerun: str = "none"
    budget: int | None = None
    reps: int | None = None


@dataclass
class Evaluation:
    """One finished (or pruned) evaluation, as the CLI prints it."""

    group: Any
    number: int
    values: dict[str, Any]
    value: float
    state: str
    detail: dict = field(default_factory=dict)
    wall_time_s: float = 0.0


def optuna_study_name(spec: StudySpec, group: Any) -> str:
    label = group_label(spec.split, group)
    return f"{spec.name}[{label}]" if label else spec.name


def eval_dir(study_dir: Path, spec_split: str | None, group: Any, number: int) -> Path:
    label = group_label(spec_split, group)
    return Path(study_dir) / "evals" / (label or "") / f"{number:04d}"


def _reps_shown(rungs) -> str:
    """Repetitions per evaluation as a user reads them: "3 then 8", or "the protocol's" (None: no --reps)."""
    return " then ".join(str(r) for r in rungs if r is not None) or "the protocol's"


def _reference_record(spec: StudySpec) -> dict | None:
    ref = spec.reference
    if ref is None:
        return None
    out = {"source": ref.source, "fit": list(ref.fit)}
    return {**out, "traces": ref.traces.record()} if ref.traces is not None else out


def config_of(spec: StudySpec, group: Any, rungs: tuple) -> dict:
    """What must not change between sessions of one study (else its evaluations would not be comparable)."""
    return {"kind": spec.kind, "base_sha256": hashlib.sha256(spec.protocol.text).hexdigest(),
            "space": [d.describe() for d in spec.space], "select": {k: v for k, v in spec.select.where.items()},
            "split": spec.split, "group": group, "rungs": list(rungs),
            "reference": _reference_record(spec)}



def run_evaluation(protocol: Protocol, run_dir: Path, reps: int | None, options: StudyOptions,
                   on_start=None, on_progress=None):
    """The default evaluator: an ordinary run of the derived protocol; returns (trial index, interrupted)."""
    from scooplab.report.index import load_index
    from scooplab.runner import pool

    result = pool.run(protocol, run_dir, workers=options.workers, reps=reps, rerun=options.rerun,
                      executor=options.executor, address=options.address, on_start=on_start,
                      on_progress=on_progress)
    if result.interrupted:
        return None, result
    trials, _problems = load_index(run_dir)
    if reps is not None and not trials.empty:
        trials = trials[trials["rep"] < reps]
    return trials, result


Evaluate = Callable[..., Any]


class Study:
    """One study file run against one storage: `run()` evaluates until the budget is spent."""

    def __init__(self, spec: StudySpec, options: StudyOptions, evaluate: Evaluate = run_evaluation,
                 on_eval_start: Callable | None = None, on_eval_end: Callable | None = None,
                 on_start: Callable | None = None, on_progress: Callable | None = None):
        self.spec, self.options = spec, options
        self.evaluate = evaluate
        self.on_eval_start, self.on_eval_end = on_eval_start, on_eval_end
        self.on_start, self.on_progress = on_start, on_progress
        self.budget = options.budget or spec.budget
        self.rungs = spec.rungs(options.reps)
        self.storage_url = options.storage or default_storage(options.study_dir)
        self.groups = split_values(spec)
        self._reference_rows = None

    # -- set-up --
    def prepare(self):
        d = Path(self.options.study_dir)
        (d / "evals").mkdir(parents=True, exist_ok=True)
        (d / "study.toml").write_bytes(self.spec.text)
        manifest = {
            "study": self.spec.name, "kind": self.spec.kind, "paper": self.spec.protocol.paper,
            "direction": self.spec.direction, "study_file": str(self.spec.path.resolve()),
            "base_protocol": str(self.spec.protocol.path.resolve()),
            "storage": self.storage_url if self.options.storage is None else _masked(self.storage_url),
            "split": self.spec.split, "groups": self.groups,
            "studies": [optuna_study_name(self.spec, g) for g in self.groups],
            "space": [d_.name for d_ in self.spec.space], "rungs": list(self.rungs), "budget": self.budget,
            "reference": _reference_record(self.spec),
            "closing": None if self.spec.closing is None else {
                "repetitions": self.spec.closing.repetitions, "seed": self.spec.closing.seed,
                "baseline": self.spec.closing.baseline or "the base protocol's own values"},
        }
        tmp = d / f".study.json.tmp-{os.getpid()}"  # two processes may start one study at once
        tmp.write_text(json.dumps(manifest, indent=2, default=str))
        os.replace(tmp, d / "study.json")

    def open(self, storage, group):
        import optuna

        name = optuna_study_name(self.spec, group)
        try:
            n_before = len(optuna.load_study(study_name=name, storage=storage).get_trials(deepcopy=False))
        except KeyError:
            n_before = 0
        study = optuna.create_study(storage=storage, study_name=name, direction=self.spec.direction,
                                    sampler=make_sampler(self.spec, group, n_before), pruner=make_pruner(self.spec),
                                    load_if_exists=True)
        config = json.loads(json.dumps(config_of(self.spec, group, self.rungs), default=str))
        old = study.user_attrs.get("scooplab_config")
        if old is None:
            study.set_user_attr("scooplab_config", config)
        elif old != config:
            if [k for k in config if old.get(k) != config[k]] == ["rungs"]:  # only --reps differs: say which to use
                was, asked = old.get("rungs") or [], config["rungs"]
                raise StudyRunError(f"{study.study_name} in {_masked(self.storage_url)} was begun with "
                                    f"{_reps_shown(was)} repetitions per evaluation, and this command asks for "
                                    f"{_reps_shown(asked)}: to resume it, run the same command without --reps"
                                    f"{' (or --reps ' + str(was[-1]) + ')' if was and was[-1] else ''}; for a "
                                    "new study, give a new -o STUDY_DIR")
            changed = ", ".join(k for k in config if old.get(k) != config[k])
            raise StudyRunError(f"{study.study_name} in {_masked(self.storage_url)} was begun with other settings "
                                f"({changed} differ): use a new -o STUDY_DIR (or --storage) for this one")
        return study

    # -- the loop --
    def run(self) -> list[Evaluation]:
        """Evaluate until each group's budget is spent or the user stops (KeyboardInterrupt propagates after
        the running evaluation is left to be resumed)."""
        Path(self.options.study_dir).mkdir(parents=True, exist_ok=True)
        storage = open_storage(self.storage_url)
        studies = [(group, self.open(storage, group)) for group in self.groups]  # other settings: refused
        self.prepare()  # only then: a refused session must not rewrite study.json (the report reads it)
        done: list[Evaluation] = []
        for group, study in studies:
            while True:
                recover(study)
                n, waiting = counted(study)
                if not waiting and n >= self.budget:
                    break
                done.append(self._one(study, storage, group))
        return done

    def closing(self) -> list[dict]:
        """The closing runs (`[closing]`): per group the best values and the baseline, each on fresh seeds,
        into STUDY_DIR/closing/[GROUP/]best-eNNNN and .../baseline; returns one summary per group and arm."""
        spec, c = self.spec, self.spec.closing
        if c is None:
            return []
        from scooplab.study.objective import success_rate

        best = best_trials(open_storage(self.storage_url), spec)
        out = []
        for group in self.groups:
            if group not in best:
                continue
            where = dict(spec.select.where)
            if spec.split is not None:
                where[spec.split] = group
            number = root_number(best[group])
            arms = (("best", f"best-e{number:04d}", dict(best[group].params), c.seed),
                    ("baseline", "baseline", dict(c.baseline), (c.seed + 1) % 2**63))
            for arm, dirname, values, seed in arms:
                label = group_label(spec.split, group)
                shown = ", ".join(f"{k} = {v!r}" for k, v in values.items()) or "the base protocol's own values"
                which = f" (evaluation {number})" if arm == "best" else ""  # the baseline's text never changes
                header = (f"scooplab {spec.kind} {spec.path.name}: study {spec.name}{' ' + label if label else ''}, "
                          f"closing run, {arm}{which}\nvalues: {shown}")
                text = derive(spec.protocol, values, selection=Selection(where), name=f"{spec.name}.closing-{arm}",
                              repetitions=c.repetitions, header=header, seed=seed)
                run_dir = Path(self.options.study_dir) / "closing" / label / dirname
                protocol = loads(text.encode("utf-8"), run_dir / "protocol.toml")
                if self.on_eval_start:
                    self.on_eval_start(group, f"closing {arm}", values)
                t0 = time.perf_counter()
                trials, result = self.evaluate(protocol, run_dir, None, self.options, on_start=self.on_start,
                                               on_progress=self.on_progress)
                if trials is None:
                    raise EvaluationStopped(result.notes[-1] if result.notes else "")
                value, detail = success_rate(trials)
                ev = Evaluation(group, f"closing {arm}", values, value, "complete", detail,
                                time.perf_counter() - t0)
                if self.on_eval_end:
                    self.on_eval_end(ev, None)
                out.append({"group": group, "arm": arm, "run_dir": run_dir, **detail})
        return out

    def _one(self, study, storage, group) -> Evaluation:
        import warnings

        from optuna.trial import TrialState

        with warnings.catch_warnings():  # the heartbeat is ours (Heartbeat), not Study.optimize's
            warnings.filterwarnings("ignore", message="Heartbeat of storage")
            trial = study.ask()
        trial.set_user_attr("owner", owner_here())
        with Heartbeat(storage, trial._trial_id):
            frozen = storage.get_trial(trial._trial_id)
            number = root_number(frozen)
            values = suggest(trial, self.spec)
            if self.on_eval_start:
                self.on_eval_start(group, number, values, resumed=number != frozen.number)
            t0 = time.perf_counter()
            try:
                value, detail, state = self._evaluate(trial, group, number, values)
            except KeyboardInterrupt:
                raise  # left RUNNING: the next start resumes it (its owner is gone by then)
            except StudyRunError:
                study.tell(trial, state=TrialState.FAIL)
                raise
            except Exception as e:
                study.tell(trial, state=TrialState.FAIL)
                raise StudyRunError(f"evaluation {number} failed: {type(e).__name__}: {e}") from e
            wall = time.perf_counter() - t0 + float(frozen.user_attrs.get("wall_time_s", 0.0) or 0.0)
            trial.set_user_attr("wall_time_s", round(wall, 3))
            if state == "pruned":
                study.tell(trial, state=TrialState.PRUNED)
            else:
                study.tell(trial, value)
        ev = Evaluation(group, number, values, value, state, detail, wall)
        if self.on_eval_end:
            self.on_eval_end(ev, study)
        return ev

    def _evaluate(self, trial, group, number: int, values: dict) -> tuple[float, dict, str]:
        spec = self.spec
        where = dict(spec.select.where)
        if spec.split is not None:
            where[spec.split] = group
        label = group_label(spec.split, group)
        header = (f"scooplab {spec.kind} {spec.path.name}: study {spec.name}{' ' + label if label else ''}, "
                  f"evaluation {number}\nvalues: " + ", ".join(f"{k} = {v!r}" for k, v in values.items()))
        final = self.rungs[-1]
        text = derive(spec.protocol, values, selection=Selection(where), name=f"{spec.name}.e{number:04d}",
                      repetitions=final, header=header)
        run_dir = eval_dir(self.options.study_dir, spec.split, group, number)
        trial.set_user_attr("eval_dir", str(run_dir.relative_to(self.options.study_dir)))
        try:
            protocol = loads(text.encode("utf-8"), run_dir / "protocol.toml")
        except ProtocolError as e:
            # values the controllers refuse (a set point out of the digits' reach): no trial can run, so the
            # worst objective, which tells the sampler to look elsewhere, rather than the end of the study
            worst = 0.0 if spec.kind == "tune" else math.inf
            detail = {"infeasible": e.message[:300], "trials": 0}
            for k, v in detail.items():
                trial.set_user_attr(k, v)
            return worst, detail, "complete"
        value, detail = float("nan"), {}
        for step, reps in enumerate(self.rungs):
            trials, result = self.evaluate(protocol, run_dir, reps if reps != final else None, self.options,
                                           on_start=self.on_start, on_progress=self.on_progress)
            if trials is None:  # the runner stopped on Ctrl-C / SIGTERM / a full disk
                raise EvaluationStopped(result.notes[-1] if result.notes else "")
            value, detail = self.objective(trials, run_dir)
            if detail.get("fit_rows_unselected"):
                raise StudyRunError(f"{detail['fit_rows_unselected']} fit row(s) of the reference have no trial "
                                    f"in evaluation {number} (e.g. {detail['unselected_example']}): the study's "
                                    "[select] does not run them; narrow the fit rows or widen the selection")
            for k, v in detail.items():
                trial.set_user_attr(k, v)
            trial.set_user_attr("rungs_done", step + 1)
            if len(self.rungs) > 1:
                trial.report(value, step)
                if step < len(self.rungs) - 1 and trial.should_prune():
                    return value, detail, "pruned"
        return value, detail, "complete"

    def objective(self, trials, run_dir: Path | None = None) -> tuple[float, dict]:
        from scooplab.study.objective import deviance, success_rate

        if self.spec.kind == "tune":
            return success_rate(trials)
        traces = self.spec.reference.traces
        if traces is not None:  # the logs of a rig: only the fit ones, never the held-out
            from scooplab.study import trace_reference

            if self._reference_rows is None:
                self._reference_rows = trace_reference.logs(traces)[0]
            value, detail = trace_reference.objective(traces, self._reference_rows, run_dir)
            return value, {**detail, "trials": len(trials)}
        from scooplab.study.reference import reference_rows, rows_of_trials

        paper = self.spec.protocol.paper
        if self._reference_rows is None:
            self._reference_rows = reference_rows(paper, self.spec.reference.source)
        value, detail = deviance(paper, rows_of_trials(paper, trials), self._reference_rows, self.spec.reference)
        return value, {**detail, "trials": len(trials)}  # every trial the evaluation ran, held-out rows' too


def _masked(url: str) -> str:
    """A storage URL without its password (study.json and messages must not leak it)."""
    import re

    return re.sub(r"(://[^:/@]+):[^@/]*@", r"\1:***@", url)


def best_trials(storage, spec: StudySpec) -> dict[Any, Any]:
    """Each group's best finished evaluation (Optuna's best_trial), for the groups that have one."""
    import optuna

    out = {}
    for group in split_values(spec):
        try:
            study = optuna.load_study(study_name=optuna_study_name(spec, group), storage=storage)
        except KeyError:  # no such study yet
            continue
        best = best_of(study, spec.direction)
        if best is not None:
            out[group] = best
    return out


def write_best(spec: StudySpec, study_dir: Path, storage) -> Path | None:
    """STUDY_DIR/best.toml from the storage's best evaluations (None while no group has one)."""
    from scooplab.study.best import write_best as write

    best = best_trials(storage, spec)
    if not best:
        return None
    traces = spec.reference.traces if spec.reference is not None else None
    what = ("success rate over the selected conditions" if spec.kind == "tune" else
            "summed squared trace error over the spreads, fit logs" if traces is not None else
            "binomial deviance (summed G) on the fit rows")
    header = [f"objective: {what} ({spec.direction})"]
    if traces is not None:
        header.append(f"reference: the imported logs of {_shown(traces.run)}; fit logs {list(traces.fit)}; every "
                      "other log held out")
    elif spec.reference is not None:
        header.append(f"reference: {spec.reference.source}; fit rows: {list(spec.reference.fit)}; every other row "
                      "held out")
    for group, t in best.items():
        label = group_label(spec.split, group)
        shown = ", ".join(f"{k} = {_short(v)}" for k, v in t.params.items())
        header.append(f"{label + ': ' if label else ''}evaluation {root_number(t)} ({t.user_attrs.get('eval_dir')}), "
                      f"objective {t.value:.4g}, values {shown}")
    values = {g: dict(t.params) for g, t in best.items()}
    return write(spec, study_dir, values, header)


def _shown(path: str) -> str:
    """A path as a reader elsewhere can follow it: relative to the working directory when inside it."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _short(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else repr(v)
