"""A run's report as a whole: the headline, each paper's report and the generic one, in the format asked for.

The terminal report (``table``) gives the answer first and fits a screen or two: the headline (the run, the
trials counted, the trial files skipped, the model it ran on), then per paper its findings, its headline rates
and short notes, then the generic report's success per factor level, its tests and the failure reasons, and
last where the long tables are. The long tables (Table I, success per condition, failure reasons per
condition, the Fisher tests) are in the report's files, and printed with ``full=True`` (``--full``). ``md``
and ``latex`` are always the full report; ``csv`` is one table (the paper's when the run is a paper's).

Skipped files (unreadable or truncated trial files, `scooplab.report.index.load_index`'s problems) are
counted in the headline, listed by :func:`skipped_notice` (the caller prints it on stderr, never into the
report's text), and written to ``skipped.txt`` in the report directory.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import click
import pandas as pd

from scooplab import registry

from . import render, stats_memo
from .headline import headline, model_lines
from .index import load_index
from .parts import Part

__all__ = ["SKIPPED_FILE", "RunReport", "run_report", "skipped_notice"]

SKIPPED_FILE = "skipped.txt"  # in the report directory: the files skipped, one "path: why" a line


@dataclass
class RunReport:
    """A run's report: its text, the trials it counts and the trial files it skipped ("path: why" each)."""

    text: str
    trials: int
    problems: list[str] = field(default_factory=list)


def skipped_notice(problems: list[str]) -> str:
    """The notice naming every skipped trial file, one a line (empty when none)."""
    if not problems:
        return ""
    return (f"{len(problems)} file(s) skipped, not counted (unreadable or truncated; the report goes on without "
            "them):\n" + "\n".join(f"  {p}" for p in problems))


def _write_skipped(out_dir: Path, problems: list[str]) -> None:
    path = Path(out_dir) / SKIPPED_FILE
    if problems:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("\n".join(problems) + "\n", encoding="utf-8")
    else:
        path.unlink(missing_ok=True)  # a list from an earlier report no longer holds


def _paper_parts(df: pd.DataFrame, out_dir: Path | None, fmt: str, run_name: str, model: str) -> list[Part]:
    parts = []
    for paper in sorted(set(df["paper"].dropna()) - {""}) if "paper" in df.columns else []:
        sub = df[df["paper"] == paper]
        declared = registry.paper(paper)  # the experiment that declares the paper gives its report
        if declared is not None:
            parts.append(declared.part(sub, out_dir, fmt, run_name=run_name, model=model))
        elif fmt != "csv":
            line = f"paper {paper!r}: no report of its own; {len(sub)} trials, in the report of all conditions"
            parts.append(Part(heading=line, text=line))
    return parts


def _files_block(parts: list[Part], out_dir: Path | None, run_dir: Path, skipped: int, shown: bool) -> str:
    """Where the long tables are (`shown`: they were printed, so no pointer to --full)."""
    full = "" if shown else f" On the terminal: scooplab report {run_dir} --full"
    if out_dir is None:
        return f"The long tables (Table I, success per condition, failure reasons, Fisher tests): not written.{full}"
    files = [f"{name} ({what})" for p in parts for name, what in p.files]
    if skipped:
        files.append(f"{SKIPPED_FILE} (the {skipped} trial file{'s' if skipped > 1 else ''} skipped)")
    return (f"The long tables are in {out_dir}: " + "; ".join(files) + "; each table also as .csv and .tex, "
            f"the figures as .png.{full}")


def _short(part: Part) -> str:
    lines = [part.heading]
    if part.findings:
        lines += ["", "Findings", render.render_findings(part.findings, "table")]
    if part.rates is not None and len(part.rates):
        lines += ["", part.rates_title, render.render_text(part.rates, align=part.rates_align)]
    if part.lines:
        lines += [""] + part.lines if part.findings or part.rates is not None else part.lines
    return "\n".join(lines)


def run_report(run_dir: str | Path, fmt: str = "table", out_dir: Path | None = None, *,
               full: bool = False) -> RunReport:
    """The report of a run (and its files in `out_dir`); see the module docstring for the layout.

    Args:
        run_dir: the run directory.
        fmt: ``table`` (the terminal's), ``md``, ``csv`` or ``latex``.
        out_dir: where to write the tables, findings and figures (none written when None).
        full: with ``table``: print the long tables too.

    Raises:
        FileNotFoundError: when `run_dir` has no trials/ folder.
    """
    run_dir = Path(run_dir)
    df, problems = load_index(run_dir)
    if out_dir is not None:
        _write_skipped(out_dir, problems)
    if df.empty:
        return RunReport(f"{run_dir}: no finished trials", 0, problems)
    run_name = run_dir.name
    model = "\n".join(model_lines(df))
    with stats_memo.kept_in(out_dir):  # the tests' results of an earlier report: no scipy import when all kept
        parts = _paper_parts(df, out_dir, fmt, run_name, model)
        from .generic import generic_part

        generic = generic_part(df, out_dir, fmt, run_name=run_name, model=model)
    head = headline(run_name, df, len(problems))
    if fmt == "csv":  # one CSV: the paper's table when the run is a paper's (the generic one is in out_dir)
        text = "\n\n".join(p.text for p in parts) if parts else generic.text
    elif fmt == "md":
        text = "\n\n".join(["\n\n".join(head), *(p.text for p in parts), generic.text])
    elif fmt == "latex":
        text = "\n\n".join(["\n".join(f"% {x}" for x in head), *(p.text for p in parts), generic.text])
    elif full:
        text = "\n\n".join(["\n".join(head), *(p.text for p in parts), generic.text,
                            _files_block([*parts, generic], out_dir, run_dir, len(problems), True)])
    else:
        text = "\n\n".join(["\n".join(head), *(_short(p) for p in parts), _short(generic),
                            _files_block([*parts, generic], out_dir, run_dir, len(problems), False)])
    return RunReport(text, len(df), problems)


FORMATS = ("table", "md", "csv", "latex")


def build(run_dir: Path, fmt: str = "table", out_dir: Path | None = None, *, full: bool = False) -> str:
    """The report text for a run (and its files in `out_dir`): the report of each paper its trials name, for
    the conditions that match the paper's, then the generic report of every condition
    (`scooplab.report.generic`).

    With ``fmt == "table"`` the short terminal report: the headline (trials counted, files skipped, the model),
    each paper's findings and headline rates, the generic report's rates, tests and failure reasons, and where
    the long tables are; ``full=True`` prints the long tables too. With ``fmt == "csv"`` a paper run prints only
    the paper's table, so that the output stays one CSV; the generic CSV is then in `out_dir`. Trial files that
    cannot be read are counted in the headline and named on stderr (never in the returned text).
    """
    report = run_report(run_dir, fmt, out_dir, full=full)
    if report.problems:
        click.echo(skipped_notice(report.problems), err=True)
    return report.text
