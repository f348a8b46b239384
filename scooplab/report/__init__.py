"""Reports regenerated from a run's logs alone: tables, figures and findings per paper."""

from __future__ import annotations

from pathlib import Path

from scooplab.report.index import load_index, load_trials

FORMATS = ("table", "md", "csv", "latex")


def build(run_dir: Path, fmt: str = "table", out_dir: Path | None = None) -> str:
    """The report text for a run (and its files in `out_dir`): the report of each paper its trials name, for
    the conditions that match the paper's, then the generic report of every condition
    (`scooplab.report.generic`).

    The paper's report comes first, being what a run of a paper is for; the generic one follows and covers
    every trial, the paper's conditions and the others alike. With ``fmt == "csv"`` a paper run prints only
    the paper's table, so that the output stays one CSV; the generic CSV is then in `out_dir`.
    """
    df, problems = load_index(run_dir)
    if df.empty:
        return f"{run_dir}: no finished trials" + "".join(f"\n  skipped {p}" for p in problems)
    run_name = Path(run_dir).name
    papers = sorted(set(df["paper"].dropna()) - {""})
    parts = []
    for paper in papers:
        sub = df[df["paper"] == paper]
        if paper == "A":
            from scooplab.report.scooping import scooping_report

            parts.append(scooping_report(sub, out_dir, fmt, run_name=run_name))
        elif paper == "B":
            from scooplab.report.tactile import tactile_report

            parts.append(tactile_report(sub, out_dir, fmt))
        elif fmt != "csv":
            parts.append(f"paper {paper!r}: no report of its own; {len(sub)} trials, in the report of all "
                         "conditions")
    from scooplab.report.generic import generic_report

    generic = generic_report(df, out_dir, fmt, run_name=run_name)
    if fmt != "csv" or not parts:
        parts.append(generic)
    if problems:
        parts.append(f"{len(problems)} file(s) skipped, not counted:\n" + "\n".join(f"  {p}" for p in problems))
    return "\n\n".join(parts)


__all__ = ["FORMATS", "build", "load_index", "load_trials"]
