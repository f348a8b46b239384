"""Align trials at an event, summarise simulated runs, and measure how far each trial lies from them.

Times are relative to the alignment event (s). A simulated run becomes, per series, its median and 10-90 %
band on a common grid (its own control step); an imported (real) trial stays a line. The error of a line
against a median is the RMS difference over the window after resampling the finer of the two onto the
coarser's sample times (linear interpolation), so a 10 Hz log is not credited with samples it never took.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scooplab.log.mcap_io import LogError, read_trial
from scooplab.traces.series import Series, spec_for

BAND = (10.0, 90.0)


@dataclass
class Trial:
    """One trial's series, aligned: `series[name].t` is relative to its event time `t0` (s, its own clock)."""

    run: str
    trial_id: str
    real: bool
    series: dict[str, Series]
    t0: float
    params: dict[str, Any]
    figures: dict[str, tuple[float, str]] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)


@dataclass
class Band:
    """A simulated run's series on a common grid: median and the 10 / 90 % percentiles, over `n` trials."""

    t: np.ndarray
    median: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    unit: str
    group: str
    n: int


@dataclass
class Run:
    name: str
    trials: list[Trial]
    bands: dict[str, Band]
    real: bool
    skipped: list[str] = field(default_factory=list)


def event_time(log, kind: str) -> float | None:
    """Time (s) of the first event of `kind` in the trial, or None."""
    for e in log.events:
        if e.kind == kind:
            return float(e.time_s)
    return None


def load_trial(path: Path, run: str, event: str, window: tuple[float, float]) -> Trial:
    """Read one trial file and align it at `event`. Raises LogError (unreadable) or ValueError (no event)."""
    log = read_trial(path)
    t0 = event_time(log, event)
    if t0 is None:
        raise ValueError(f"no {event} event")
    spec = spec_for(str(log.meta.get("scene", "")))
    raw = spec.series(log)
    aligned = {k: Series(s.t - t0, s.v - _at(s.t - t0, s.v) if s.relative else s.v, s.unit, s.group, s.relative)
               for k, s in raw.items()}
    params = log.meta.get("params") if isinstance(log.meta.get("params"), dict) else {}
    trial = Trial(run, log.trial_id, "imported" in log.meta, aligned, t0, params, meta=log.meta)
    trial.figures = spec.figures(aligned, 0.0, window, params)
    return trial


def _at(t: np.ndarray, v: np.ndarray, when: float = 0.0) -> float:
    ok = np.isfinite(v)
    return float(np.interp(when, t[ok], v[ok])) if ok.any() else math.nan


def _median_dt(t: np.ndarray) -> float:
    return float(np.median(np.diff(t))) if len(t) > 1 else math.inf


def band(trials: list[Trial], name: str, window: tuple[float, float]) -> Band | None:
    """The median and 10-90 % band of series `name` over `trials` on a grid at their finest median step."""
    have = [tr.series[name] for tr in trials if name in tr.series and len(tr.series[name].t) > 1]
    if not have:
        return None
    dt = min(_median_dt(s.t) for s in have)
    grid = np.arange(window[0], window[1] + dt / 2, dt)
    rows = np.array([np.interp(grid, s.t, s.v, left=np.nan, right=np.nan) for s in have])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN column: no trial covers that time
        med = np.nanmedian(rows, axis=0)
        lo, hi = np.nanpercentile(rows, BAND, axis=0)
    return Band(grid, med, lo, hi, have[0].unit, have[0].group, len(have))


def trace_error(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray],
                window: tuple[float, float]) -> tuple[float, int]:
    """(RMS of a - b over the window, samples used): on the coarser series' samples inside the window and
    inside the other's span; (nan, 0) when they do not overlap."""
    (ta, va), (tb, vb) = a, b
    ina = (ta >= window[0]) & (ta <= window[1])
    inb = (tb >= window[0]) & (tb <= window[1])
    if ina.sum() < 1 or inb.sum() < 1:
        return math.nan, 0
    coarse_is_a = _median_dt(ta[ina]) >= _median_dt(tb[inb])
    (tc, vc), (tf, vf) = ((ta[ina], va[ina]), (tb, vb)) if coarse_is_a else ((tb[inb], vb[inb]), (ta, va))
    ok = (tc >= tf[0]) & (tc <= tf[-1])
    if not ok.any():
        return math.nan, 0
    finite = np.isfinite(vf)
    d = vc[ok] - np.interp(tc[ok], tf[finite], vf[finite])
    d = d[np.isfinite(d)]
    return (float(np.sqrt(np.mean(d * d))), int(d.size)) if d.size else (math.nan, 0)


def peak(t: np.ndarray, v: np.ndarray, window: tuple[float, float]) -> tuple[float, float]:
    """(the largest deviation from the value at t = 0, signed, and its time) inside the window."""
    inw = (t >= window[0]) & (t <= window[1]) & np.isfinite(v)
    if not inw.any():
        return math.nan, math.nan
    v0 = float(np.interp(0.0, t[np.isfinite(v)], v[np.isfinite(v)]))
    d = v[inw] - v0
    i = int(np.argmax(np.abs(d)))
    return float(d[i]), float(t[inw][i])


def load_run(run_dir: Path, event: str, window: tuple[float, float], on_trial=None) -> Run:
    """Every trial of a run directory, aligned; trials without the event or unreadable are listed, skipped."""
    from scooplab.report.index import trial_files

    name = Path(run_dir).name
    trials, skipped = [], []
    for path in trial_files(Path(run_dir)):
        try:
            trials.append(load_trial(path, name, event, window))
        except (LogError, ValueError) as e:
            skipped.append(f"{path.name}: {e}")
        if on_trial is not None:
            on_trial()
    real = bool(trials) and all(t.real for t in trials)
    names = list(dict.fromkeys(k for t in trials for k in t.series))
    bands = {} if real else {k: b for k in names if (b := band([t for t in trials if not t.real], k, window))}
    return Run(name, trials, bands, real, skipped)
