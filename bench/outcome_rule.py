"""Did a change move the outcomes? Two runs of the same protocol (same trial ids and seeds), before and after
(a check, not a test).

Issue 24's rule for a change that is not bit for bit: >= 30 repetitions per condition before and after, and no
condition whose success rate differs significantly: a two-sided Fisher exact test per condition, Holm's step-down
over the conditions at alpha = 0.05. Also printed: per condition the successes before and after, how many paired
trials (same id, same seed) changed outcome, and the errors.

    python bench/outcome_rule.py BEFORE_RUN AFTER_RUN [--out FILE]
"""

from __future__ import annotations

import argparse
import math
from collections import defaultdict
from pathlib import Path

from scipy.stats import fisher_exact

from scooplab.log.mcap_io import read_meta

ALPHA = 0.05


def outcomes(run: Path) -> dict[str, tuple[str, str]]:
    """trial id -> (condition label, outcome) for every trial file of a run directory."""
    out = {}
    for path in sorted((run / "trials").glob("*.mcap")):
        meta = read_meta(path)
        cond = meta["trial_id"].rsplit("__r", 1)[0]
        out[meta["trial_id"]] = (cond, meta["outcome"])
    return out


def holm_rejected(ps: list[float], alpha: float = ALPHA) -> int:
    """How many of the p-values Holm's step-down procedure rejects at `alpha`."""
    finite = sorted(p for p in ps if math.isfinite(p))
    for i, p in enumerate(finite):
        if p > alpha / (len(finite) - i):
            return i
    return len(finite)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--out", type=Path)
    a = ap.parse_args()
    before, after = outcomes(a.before), outcomes(a.after)
    common = sorted(set(before) & set(after))
    if not common:
        raise SystemExit("Error: the two runs share no trial id")
    rows: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for tid in common:
        (cond, o1), (_, o2) = before[tid], after[tid]
        r = rows[cond]
        r["n"] += 1
        r["s1"] += o1 == "success"
        r["s2"] += o2 == "success"
        r["e1"] += o1 not in ("success", "failure")
        r["e2"] += o2 not in ("success", "failure")
        r["flips"] += o1 != o2
    lines = [f"before: {a.before} ({len(before)} trials), after: {a.after} ({len(after)} trials), "
             f"{len(common)} paired by trial id", "",
             f"{'condition':90s} {'n':>4s} {'before':>7s} {'after':>7s} {'flips':>6s} {'errors':>7s} {'Fisher p':>9s}"]
    ps = []
    for cond, r in sorted(rows.items()):
        n1, n2 = r["n"] - r["e1"], r["n"] - r["e2"]
        p = fisher_exact([[r["s1"], n1 - r["s1"]], [r["s2"], n2 - r["s2"]]])[1] if n1 and n2 else math.nan
        ps.append(p)
        lines.append(f"{cond[:90]:90s} {r['n']:4d} {r['s1']:7d} {r['s2']:7d} {r['flips']:6d} "
                     f"{r['e1']:3d}/{r['e2']:<3d} {p:9.3f}")
    reps = min(r["n"] for r in rows.values())
    rejected = holm_rejected(ps)
    flips = sum(r["flips"] for r in rows.values())
    lines += ["", f"{len(rows)} conditions, >= {reps} paired trials each; {flips} of {len(common)} trials changed "
              f"outcome; smallest Fisher p {min(p for p in ps if math.isfinite(p)):.3f}; "
              f"Holm at {ALPHA}: {rejected} condition(s) differ",
              f"rule (>= 30 repetitions, no condition differs): "
              f"{'HOLDS' if rejected == 0 and reps >= 30 else 'DOES NOT HOLD'}"]
    text = "\n".join(lines) + "\n"
    print(text)
    if a.out:
        a.out.write_text(text)


if __name__ == "__main__":
    main()
