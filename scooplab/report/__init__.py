"""Reports regenerated from a run's logs alone: tables, figures and findings per paper."""

from __future__ import annotations

from pathlib import Path

from scooplab.report.index import load_index, load_trials

FORMATS = ("table", "md", "csv", "latex")


def build(run_dir: Path, fmt: str = "table", out_dir: Path | None = None) -> str:
    """The report text for a run (and its files in `out_dir`), chosen by the paper its trials name."""
    df, problems = load_index(run_dir)
    if df.empty:
        return f"{run_dir}: no finished trials" + "".join(f"\n  skipped {p}" for p in problems)
    papers = sorted(set(df["paper"].dropna()))
    parts = []
    for paper in papers:
        sub = df[df["paper"] == paper]
        if paper == "A":
            from scooplab.report.scooping import scooping_report

            parts.append(scooping_report(sub, out_dir, fmt, run_name=Path(run_dir).name))
        elif paper == "B":
            from scooplab.report.tactile import tactile_report

            parts.append(tactile_report(sub, out_dir, fmt))
        else:
            parts.append(f"paper {paper!r}: no report for it yet; {len(sub)} trials indexed")
    if problems:
        parts.append(f"{len(problems)} file(s) skipped, not counted:\n" + "\n".join(f"  {p}" for p in problems))
    return "\n\n".join(parts)


__all__ = ["FORMATS", "build", "load_index", "load_trials"]
