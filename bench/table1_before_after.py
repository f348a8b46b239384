"""Paper A's Table I before and after a model change, side by side, from two reports' table1.csv and findings.md.

    python bench/table1_before_after.py BEFORE_REPORT_DIR AFTER_REPORT_DIR [--out FILE.md]

Each row: the paper's rate, each run's rate, whether it is within 15 percentage points of the paper, and whether
the row was fitted (rows 1, 3, 4, 7, 9, 11: the shipped calibration's fit rows) or held out. Then the findings'
verdicts of both runs. Reads only the report files (as `scooplab report -o` writes them), not the logs.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pandas as pd

FIT_ROWS = (1, 3, 4, 7, 9, 11)
WITHIN_PP = 15.0


def _rate(s, n) -> str:
    return "-" if not n or pd.isna(n) else f"{int(s)}/{int(n)} ({100 * s / n:.0f} %)"


def _within(s, n, ps, pn) -> str:
    if not n or pd.isna(n):
        return "no trial"
    return "yes" if abs(100 * s / n - 100 * ps / pn) <= WITHIN_PP else "no"


def table(before: Path, after: Path) -> list[str]:
    a = pd.read_csv(before / "table1.csv")
    b = pd.read_csv(after / "table1.csv")
    a = a[a["reading_role"].fillna("") != "alternative"].reset_index(drop=True)
    b = b[b["reading_role"].fillna("") != "alternative"].reset_index(drop=True)
    lines = ["| row | object | method | role | paper | before | within 15 pp | after | within 15 pp |",
             "|---|---|---|---|---|---|---|---|---|"]
    counts = {"before": 0, "after": 0}
    for i, (ra, rb) in enumerate(zip(a.itertuples(), b.itertuples(), strict=True), 1):
        role = "fit" if i in FIT_ROWS else "held out"
        wa = _within(ra.successes, ra.trials, ra.paper_successes, ra.paper_trials)
        wb = _within(rb.successes, rb.trials, rb.paper_successes, rb.paper_trials)
        if role == "held out":
            counts["before"] += wa == "yes"
            counts["after"] += wb == "yes"
        method = ra.method + (f", {ra.thumb_speed} thumb" if isinstance(ra.thumb_speed, str) else "")
        lines.append(f"| {i} | {ra.object} | {method} | {role} | {_rate(ra.paper_successes, ra.paper_trials)} | "
                     f"{_rate(ra.successes, ra.trials)} | {wa} | {_rate(rb.successes, rb.trials)} | {wb} |")
    held = sum(1 for i in range(1, len(a) + 1) if i not in FIT_ROWS)
    lines += ["", f"Held out within 15 pp of the paper: before {counts['before']} of {held}, after "
              f"{counts['after']} of {held}."]
    return lines


def findings(report: Path) -> list[tuple[str, str]]:
    out = []
    for line in (report / "findings.md").read_text().splitlines():
        m = re.match(r"- \*\*\[(.+?)\]\*\* (.+?) — ", line)
        if m:
            out.append((m.group(2), m.group(1)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    lines = [f"# Paper A, Table I: {args.before} (before) and {args.after} (after)", "",
             *table(args.before, args.after), "", "| finding | before | after |", "|---|---|---|"]
    fb, fa = dict(findings(args.before)), dict(findings(args.after))
    for name in dict.fromkeys([*fb, *fa]):
        lines.append(f"| {name} | {fb.get(name, '-')} | {fa.get(name, '-')} |")
    text = "\n".join(lines) + "\n"
    if args.out:
        args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
