"""The traces' outputs: one PNG per group (a panel per series: each simulated run's median and band, each real
trial a line) and two CSVs: per series and trial the error against each simulated run and the peak
(``traces.csv``), and the experiment's named figures per trial and per run (``figures.csv``)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from scooplab.traces.compare import Run, peak, trace_error


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text.lower()).strip("_")


def rows(runs: list[Run], window: tuple[float, float]) -> list[dict]:
    """traces.csv: per trial (real or simulated) and series, its peak, and its error against each simulated run's
    median (a simulated trial is not compared with its own run)."""
    sims = [r for r in runs if r.bands]
    out = []
    for run in runs:
        for tr in run.trials:
            for name, s in tr.series.items():
                dev, t_pk = peak(s.t, s.v, window)
                row = {"run": run.name, "trial": tr.trial_id, "kind": "real" if tr.real else "sim", "series": name,
                       "unit": s.unit, "peak_deviation": dev, "peak_t_s": t_pk}
                for sim in sims:
                    b = sim.bands.get(name)
                    if sim is run or b is None:
                        continue
                    err, n = trace_error((s.t, s.v), (b.t, b.median), window)
                    row[f"rms_error_vs_{sim.name}"], row[f"n_vs_{sim.name}"] = err, n
                out.append(row)
    return out


def figure_rows(runs: list[Run]) -> list[dict]:
    """figures.csv: each trial's named figures, and per run their median and 10 / 90 % over its trials."""
    out = []
    for run in runs:
        names = list(dict.fromkeys(k for t in run.trials for k in t.figures))
        for tr in run.trials:
            for k in names:
                if k in tr.figures:
                    v, unit = tr.figures[k]
                    out.append({"run": run.name, "trial": tr.trial_id, "kind": "real" if tr.real else "sim",
                                "figure": k, "value": v, "unit": unit, "p10": "", "p90": "", "n": 1})
        for k in names:
            vals = np.array([t.figures[k][0] for t in run.trials if k in t.figures], dtype=float)
            vals = vals[np.isfinite(vals)]
            unit = next(t.figures[k][1] for t in run.trials if k in t.figures)
            if vals.size:
                out.append({"run": run.name, "trial": "(median)", "kind": "real" if run.real else "sim", "figure": k,
                            "value": float(np.median(vals)), "unit": unit, "p10": float(np.percentile(vals, 10)),
                            "p90": float(np.percentile(vals, 90)), "n": int(vals.size)})
    return out


def write_csv(path: Path, rows: list[dict]) -> None:
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) and math.isfinite(v) else
                            ("" if isinstance(v, float) else v)) for k, v in r.items()})


def plot_groups(runs: list[Run], groups: dict[str, str], out_dir: Path, event: str,
                window: tuple[float, float]) -> list[Path]:
    """One PNG per group of series; returns the paths written."""
    from scooplab.report.figures import new_figure

    names = list(dict.fromkeys(k for r in runs for t in r.trials for k in t.series))
    by_group: dict[str, list[str]] = {}
    for n in names:
        g = next(t.series[n].group for r in runs for t in r.trials if n in t.series)
        by_group.setdefault(g, []).append(n)
    order = [g for g in groups if g in by_group] + [g for g in by_group if g not in groups]
    colours = ["tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown"]
    paths = []
    for g in order:
        series = by_group[g]
        fig = new_figure(4.2 * min(len(series), 2), 2.8 * math.ceil(len(series) / 2))
        for i, name in enumerate(series):
            ax = fig.add_subplot(math.ceil(len(series) / 2), min(len(series), 2), i + 1)
            sim_i = 0
            for run in runs:
                b = run.bands.get(name)
                if b is not None:
                    c = colours[sim_i % len(colours)]
                    sim_i += 1
                    ax.fill_between(b.t, b.lo, b.hi, color=c, alpha=0.25, linewidth=0)
                    ax.plot(b.t, b.median, color=c, linewidth=1.4, label=f"{run.name} median (n={b.n})")
            for run in runs:
                for j, tr in enumerate(t for t in run.trials if t.real):
                    s = tr.series.get(name)
                    if s is None:
                        continue
                    inw = (s.t >= window[0]) & (s.t <= window[1])
                    ax.plot(s.t[inw], s.v[inw], color="k", linewidth=0.8, alpha=0.75, marker=".", markersize=2,
                            label=f"{run.name}: real" if j == 0 else None)
            ax.axvline(0.0, color="0.5", linestyle="--", linewidth=0.8)
            unit = next(t.series[name].unit for r in runs for t in r.trials if name in t.series)
            ax.set_title(name, fontsize=8)
            ax.set_xlabel(f"t - {event} (s)", fontsize=7)
            ax.set_ylabel(unit, fontsize=7)
            ax.set_xlim(*window)
            ax.tick_params(labelsize=6)
            ax.grid(True, linewidth=0.3)
            if i == 0 and ax.get_legend_handles_labels()[1]:
                ax.legend(fontsize=5, loc="best")
        fig.suptitle(groups.get(g, g), fontsize=9)
        fig.tight_layout()
        path = out_dir / f"traces_{_slug(g)}.png"
        fig.savefig(path)
        paths.append(path)
    return paths
