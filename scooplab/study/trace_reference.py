"""Calibration on traces: `[reference] source = "traces"`, a run directory of imported (real) trials.

    [reference]
    source = "traces"
    run = "runs/authors-scoops"           # imported trials (scooplab import ... -o), relative to the working directory
    align = "collision_detected"          # the event every trial is aligned at (default)
    window = [-0.05, 0.4]                 # s around it
    channels = { "L0 angle" = 2.0, ... }  # series (scooplab traces' names) -> declared spread, in its unit
    fit = [{ source = ["*673301a*", ...] }]   # globs on each trial's --source label (or path, or id)
    ignore = [{ source = "*8d4838b*", series = ["tcp.vz"] }]  # series a log must not be judged on (say why)

The objective of an evaluation: for every fit trial and declared channel, the RMS difference between the log
and the evaluation's simulated median over the window (`scooplab.traces.compare.trace_error`, on the coarser
clock), divided by the channel's spread, squared, summed. Held-out trials (every imported trial no fit filter
matches) enter no objective, sampler or pruner: the report alone scores them, on the best evaluation.

Each simulated trial runs at its log's own settings: every setting a log shows (`meta["imported"]
["settings_from_log"]`: gains, speeds) must equal the base protocol's value for the conditions the study runs,
checked when the study file is read.
"""

from __future__ import annotations

import fnmatch
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scooplab.params import finite_number


class TraceReferenceError(Exception):
    """A trace reference that cannot be used; one line."""


@dataclass(frozen=True)
class TraceReference:
    run: str
    channels: tuple[tuple[str, float], ...]
    fit: tuple[str, ...]
    window: tuple[float, float] = (-0.05, 0.4)
    align: str = "collision_detected"
    ignore: tuple[tuple[str, tuple[str, ...]], ...] = ()

    def record(self) -> dict:
        return {"run": self.run, "channels": dict(self.channels), "fit": list(self.fit), "window": list(self.window),
                "align": self.align, "ignore": [{"source": g, "series": list(s)} for g, s in self.ignore]}


def label_of(meta: dict) -> str:
    imp = meta.get("imported") or {}
    return str(imp.get("source") or imp.get("source_path") or meta.get("trial_id", ""))


def _matches(globs, meta: dict) -> bool:
    names = (label_of(meta), str((meta.get("imported") or {}).get("source_path", "")), str(meta.get("trial_id")))
    return any(fnmatch.fnmatch(n, g) for g in globs for n in names)


def logs(ref: TraceReference) -> tuple[list, list]:
    """(fit, held-out) trials of the reference run, aligned (`scooplab.traces.compare.Trial`), with meta."""
    from scooplab.log.mcap_io import LogError
    from scooplab.report.index import trial_files
    from scooplab.traces.compare import load_trial

    run = Path(ref.run)
    if not (run / "trials").is_dir():
        raise TraceReferenceError(f"{run}: not a run directory of imported logs (no trials/): make it with "
                                  "`scooplab import FORMAT SOURCE... -o RUN_DIR`")
    fit, held = [], []
    for path in trial_files(run):
        try:
            trial = load_trial(path, run.name, ref.align, ref.window)
        except (LogError, ValueError) as e:
            raise TraceReferenceError(f"{path}: {e}") from None
        if not trial.real:
            raise TraceReferenceError(f"{path}: not an imported trial (a trace reference is a rig's own logs)")
        (fit if _matches(ref.fit, trial.meta) else held).append(trial)
    if not fit:
        raise TraceReferenceError(f"{run}: no trial matches the fit filters {list(ref.fit)}")
    return fit, held


def check_settings(trials: list, values: dict[str, Any]) -> str | None:
    """A problem line if a log's own settings differ from the values the study's simulated trials run at."""
    for tr in trials:
        for k, v in ((tr.meta.get("imported") or {}).get("settings_from_log") or {}).items():
            if k not in values:
                return f"log {label_of(tr.meta)} shows {k} = {v:g}, which the base protocol does not declare"
            mine = values[k]
            if not isinstance(mine, (int, float)) or not math.isclose(float(mine), float(v), rel_tol=1e-6,
                                                                       abs_tol=1e-9):
                return (f"log {label_of(tr.meta)} ran at {k} = {v:g}, the base protocol's conditions at {mine!r}: "
                        "the simulated trial for a log must run at the log's own settings")
    return None


def _ignored(ref: TraceReference, meta: dict) -> set[str]:
    return {s for glob, series in ref.ignore if _matches((glob,), meta) for s in series}


def errors(ref: TraceReference, trials: list, sim_run: Path) -> tuple[list[dict], dict]:
    """Per trial and channel: RMS error against the simulated run's median and it over the spread; and the
    simulated run's bands."""
    from scooplab.traces.compare import load_run, trace_error

    run = load_run(Path(sim_run), ref.align, ref.window)
    rows = []
    for tr in trials:
        skip = _ignored(ref, tr.meta)
        for name, spread in ref.channels:
            s, b = tr.series.get(name), run.bands.get(name)
            if name in skip or s is None:
                continue
            err, n = trace_error((s.t, s.v), (b.t, b.median), ref.window) if b is not None else (math.nan, 0)
            rows.append({"trial": label_of(tr.meta), "channel": name, "unit": s.unit, "rms_error": err, "n": n,
                         "spread": spread, "scaled": err / spread if math.isfinite(err) else math.inf})
    return rows, run.bands


def objective(ref: TraceReference, fit_trials: list, sim_run: Path) -> tuple[float, dict]:
    """The summed squared scaled error over the fit trials and channels, and its breakdown (per channel the
    median RMS error). A channel the simulation lacks makes it infinite."""
    rows, _ = errors(ref, fit_trials, sim_run)
    scaled = np.array([r["scaled"] for r in rows], dtype=float)
    total = float(np.sum(scaled**2)) if np.all(np.isfinite(scaled)) and scaled.size else math.inf
    detail: dict[str, Any] = {"fit_logs": len(fit_trials), "fit_terms": len(rows),
                              "fit_trace_error": math.sqrt(total / len(rows)) if rows and math.isfinite(total)
                              else math.inf}
    for name, _spread in ref.channels:
        errs = [r["rms_error"] for r in rows if r["channel"] == name and math.isfinite(r["rms_error"])]
        if errs:
            detail[f"rms[{name}]"] = float(np.median(errs))
    return total, detail


def summary(ref: TraceReference, fit: list, held: list, sim_run: Path) -> tuple[list[dict], list[str]]:
    """Fit and held-out trace errors apart, on one evaluation's simulated run (the report's, on the best)."""
    out, lines = [], []
    for role, trials in (("fit", fit), ("held out", held)):
        rows, _ = errors(ref, trials, sim_run)
        for r in rows:
            out.append({"role": role, **r})
        scaled = np.array([r["scaled"] for r in rows], dtype=float)
        if scaled.size and np.all(np.isfinite(scaled)):
            lines.append(f"{role}: {len(trials)} log(s), trace error {math.sqrt(np.mean(scaled**2)):.3f} (RMS of the "
                         f"errors over their spreads, {scaled.size} log-channels)")
        else:
            lines.append(f"{role}: {len(trials)} log(s), no finite trace error")
    return out, lines


def from_table(check, tab: dict) -> TraceReference:
    """The [reference] table of a trace calibration, checked; `check` is the study file's validator (its `fail` raises
    the one-line StudyError naming the key). Also checks the run: its fit logs exist and have the channels."""
    check.known_keys(tab, "reference", ("source", "run", "channels", "fit", "window", "align", "ignore"))
    run = tab.get("run")
    if not isinstance(run, str) or not run or "\x00" in run:
        check.fail("reference.run", "expected the run directory of the imported logs (a path)", "reference")
    run = str(Path(run).resolve())  # as `scooplab import -o` named it: relative to the working directory
    channels = tab.get("channels")
    if not isinstance(channels, dict) or not channels or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and finite_number(v) and v > 0
            for v in channels.values()):
        check.fail("reference.channels", "expected { series = spread, ... }: each a positive number in the "
                  "series' unit (e.g. \"L0 angle\" = 2.0)", "reference")
    fit = tab.get("fit")
    if not (isinstance(fit, list) and fit and all(isinstance(f, dict) and set(f) == {"source"} for f in fit)):
        check.fail("reference.fit", 'expected [{ source = ["GLOB", ...] }]: the fit logs by their --source '
                  "labels; every other log is held out", "reference")
    sources = [[f["source"]] if isinstance(f["source"], str) else f["source"] for f in fit]
    if not all(isinstance(s, list) and s and all(isinstance(g, str) and g for g in s) for s in sources):
        check.fail("reference.fit", "each source filter is a glob string or a list of them", "reference")
    globs = tuple(g for s in sources for g in s)
    window = tab.get("window", [-0.05, 0.4])
    if not (isinstance(window, list) and len(window) == 2 and all(
            isinstance(w, (int, float)) and not isinstance(w, bool) and finite_number(w) for w in window)
            and window[0] < window[1]):
        check.fail("reference.window", "expected [T0, T1] in s, T0 < T1", "reference")
    align = tab.get("align", "collision_detected")
    if not isinstance(align, str) or not align:
        check.fail("reference.align", "expected an event kind, e.g. \"collision_detected\"", "reference")
    ignore = []
    if not isinstance(tab.get("ignore", []), list):
        check.fail("reference.ignore", 'expected [{ source = "GLOB", series = ["name", ...] }, ...]', "reference")
    for i, item in enumerate(tab.get("ignore", [])):
        if not (isinstance(item, dict) and set(item) == {"source", "series"} and isinstance(item["source"], str)
                and isinstance(item["series"], list) and all(isinstance(x, str) for x in item["series"])):
            check.fail("reference.ignore", 'expected [{ source = "GLOB", series = ["name", ...] }, ...]',
                      "reference", i)
        ignore.append((item["source"], tuple(item["series"])))
    ref = TraceReference(run=run, channels=tuple((str(k), float(v)) for k, v in channels.items()),
                            fit=globs, window=(float(window[0]), float(window[1])), align=align,
                            ignore=tuple(ignore))
    try:
        fit_logs, _held = logs(ref)
    except TraceReferenceError as e:
        check.fail("reference.run", str(e), "reference")
    unknown = sorted({k for k, _ in ref.channels} - {k for t in fit_logs for k in t.series})
    if unknown:
        check.fail("reference.channels", f"no fit log has the series {', '.join(unknown)} (scooplab traces "
                  "names them)", "reference")
    return ref
