"""`scooplab traces`: runs overlaid as time series, aligned at an event, with their errors and peaks."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import click

from scooplab.cli_support import fail


@click.command()
@click.argument("run_dirs", nargs=-1, required=True, type=click.Path(path_type=Path, file_okay=False))
@click.option("--align", "event", default="collision_detected", show_default=True, metavar="EVENT",
              help="The event every trial is aligned at (t = 0).")
@click.option("--window", nargs=2, type=float, default=(-0.1, 0.5), show_default=True, metavar="T0 T1",
              help="The time window around the event, s, of the figures and the errors.")
@click.option("-o", "--out", "out_dir", type=click.Path(path_type=Path, file_okay=False),
              help="Where the PNGs and CSVs go (default: the first RUN_DIR's traces/).")
def traces(run_dirs, event, window, out_dir):
    """Overlay the trials of RUN_DIRs as time series: a simulated run as its median and 10-90 % band, each real
    (imported) trial as a line, all aligned at EVENT. Writes a PNG per group of series, traces.csv (per trial and
    series: its peak deviation from the value at the event and its time, and its RMS error over the window
    against each simulated run's median, on the coarser clock) and figures.csv (the experiment's named figures,
    e.g. a scoop's tip rise relative to the hand, its attack angle's drop, the arm's zero crossing), and prints
    the per-series errors. Which series a trial has is its experiment's choice (its traces spec); without one,
    every field of its obs channel.

    \b
    Example:
      scooplab traces runs/authors-scoops runs/domino-sim
      scooplab traces runs/authors-scoops runs/domino-sim --window -0.05 0.3 -o results/traces
    """
    from scooplab.traces.compare import load_run
    from scooplab.traces.figures import figure_rows, plot_groups, rows, write_csv
    from scooplab.traces.series import ObsSpec

    if window[1] <= window[0]:
        fail(f"--window {window[0]:g} {window[1]:g}: T1 must be after T0")
    for d in run_dirs:
        if not (Path(d) / "trials").is_dir():
            fail(f"{d}: not a run directory (no trials/ folder)")
    names = [Path(d).name for d in run_dirs]
    if len(set(names)) != len(names):
        fail("two RUN_DIRs have the same name; their series would not be told apart: rename or copy one")
    from scooplab.report.index import trial_files

    total = sum(len(trial_files(Path(d))) for d in run_dirs)
    runs = []
    from rich.progress import Progress

    with Progress(transient=True, disable=not sys.stderr.isatty()) as bar:  # a log file gets no bar
        task = bar.add_task("reading trials", total=total)
        for d in run_dirs:
            runs.append(load_run(Path(d), event, tuple(window), on_trial=lambda: bar.advance(task)))
    for r in runs:
        for s in r.skipped:
            click.echo(f"note: {r.name}/{s}: skipped", err=True)
    if not any(r.trials for r in runs):
        fail(f"no trial in {', '.join(map(str, run_dirs))} has a {event} event: nothing to align (--align EVENT)")
    out = Path(out_dir) if out_dir else Path(run_dirs[0]) / "traces"
    out.mkdir(parents=True, exist_ok=True)
    table = rows(runs, tuple(window))
    write_csv(out / "traces.csv", table)
    write_csv(out / "figures.csv", figure_rows(runs))
    from scooplab.traces.series import spec_for

    groups = next((spec_for(s).GROUPS for s in _scenes(run_dirs) if spec_for(s).GROUPS), ObsSpec.GROUPS) or {}
    pngs = plot_groups(runs, groups, out, event, tuple(window))
    click.echo(summary(runs, table, event, window))
    click.echo(f"\nfigures: {', '.join(p.name for p in pngs)}; tables: traces.csv, figures.csv in {out}")


def _scenes(run_dirs) -> list[str]:
    from scooplab.log.mcap_io import LogError, read_meta
    from scooplab.report.index import trial_files

    out = []
    for d in run_dirs:
        for p in trial_files(Path(d))[:1]:
            with contextlib.suppress(LogError):  # an unreadable file: the runs' reading names it
                out.append(str(read_meta(p).get("scene", "")))
    return out


def summary(runs, table, event, window) -> str:
    """The terminal text: per run what it holds, then per series the error of each real run's trials (median
    and range) against each simulated run, and the named figures side by side."""
    import numpy as np

    from scooplab.traces.figures import figure_rows

    lines = [f"Aligned at {event}; window {window[0]:g} .. {window[1]:g} s."]
    for r in runs:
        kind = "real (imported)" if r.real else "simulated"
        lines.append(f"  {r.name}: {len(r.trials)} {kind} trial(s)" + (f", {len(r.skipped)} skipped" if r.skipped
                                                                     else ""))
    sims = [r for r in runs if r.bands]
    reals = [r for r in runs if r.real]
    for sim in sims:
        key = f"rms_error_vs_{sim.name}"
        for real in reals:
            lines.append(f"\nRMS error of {real.name}'s trials against {sim.name}'s median (median, min-max):")
            for name in dict.fromkeys(row["series"] for row in table if row["run"] == real.name):
                errs = np.array([row.get(key, np.nan) for row in table if row["run"] == real.name
                                 and row["series"] == name], dtype=float)
                errs = errs[np.isfinite(errs)]
                unit = next(row["unit"] for row in table if row["series"] == name)
                if errs.size:
                    lines.append(f"  {name:<18} {np.median(errs):9.4g} {unit}   ({errs.min():.4g}-{errs.max():.4g},"
                                 f" {errs.size} trials)")
    figs = [f for f in figure_rows(runs) if f["trial"] == "(median)"]
    if figs:
        lines.append("\nFigures (median over each run's trials, 10-90 %):")
        for name in dict.fromkeys(f["figure"] for f in figs):
            parts = [f"{f['run']} {f['value']:.4g} ({f['p10']:.4g}-{f['p90']:.4g})" for f in figs
                     if f["figure"] == name]
            unit = next(f["unit"] for f in figs if f["figure"] == name)
            lines.append(f"  {name} [{unit}]: " + "; ".join(parts))
    return "\n".join(lines)
