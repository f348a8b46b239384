"""What a study optimises, from an evaluation's Table I rows or trial index.

* tune: the success rate over every trial the evaluation ran; broken, aborted and error trials count as not
  successful (a setting that breaks the object or faults the controller is a bad setting).
* calibrate: the two-sample binomial deviance between the simulation and the reference on the fit rows:
  per row the G statistic of the 2x2 table (simulation / reference x successes / failures), summed, so a row
  with 30 trials weighs what its data support. Rows are counted as the report counts them (n = successes +
  failures). Held-out rows are dropped before anything is computed: they never reach the objective.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import pandas as pd

from scooplab.report.calibration import WITHIN_PP
from scooplab.study.reference import row_key
from scooplab.study.spec import Reference


def g_statistic(s1: int, n1: int, s2: int, n2: int) -> float:
    """G = 2 sum O ln(O / E) of the 2x2 table [[s1, n1 - s1], [s2, n2 - s2]] (0 ln 0 = 0); 0.0 when a side
    has no trials. Asymptotically chi-square with 1 degree of freedom when the two rates are equal."""
    if n1 <= 0 or n2 <= 0:
        return 0.0
    table = ((s1, n1 - s1), (s2, n2 - s2))
    total = n1 + n2
    cols = (s1 + s2, total - s1 - s2)
    g = 0.0
    for i, row_n in enumerate((n1, n2)):
        for j in range(2):
            o = table[i][j]
            if o > 0:
                g += o * math.log(o * total / (row_n * cols[j]))
    return 2.0 * g


def success_rate(trials: pd.DataFrame) -> tuple[float, dict]:
    """(successes / trials, counts): every trial counts, whatever its outcome."""
    n = len(trials)
    counts = trials["outcome"].value_counts().to_dict() if n else {}
    s = int(counts.get("success", 0))
    return (s / n if n else 0.0), {"successes": s, "trials": n, **{f"n_{k}": int(v) for k, v in counts.items()}}


def fit_rows(paper: str, rows: Iterable[dict], reference: Reference) -> list[dict]:
    """Only the rows the study fits (the held-out ones dropped)."""
    return [r for r in rows if reference.is_fit(r)]


def compare_rows(paper: str, sim: Iterable[dict], ref: Iterable[dict], reference: Reference) -> list[dict]:
    """Every reference row beside the simulation's: key columns, ref/sim successes and n, G, whether it is fit,
    and whether the rates are within WITHIN_PP (None where the simulation has no trial in it)."""
    sim_by_key = {row_key(paper, r): r for r in sim}
    out = []
    for r in ref:
        key = row_key(paper, r)
        s = sim_by_key.get(key)
        ss, sn = (s["successes"], s["n"]) if s else (0, 0)
        within = None if not sn or not r["n"] else abs(100.0 * ss / sn - 100.0 * r["successes"] / r["n"]) <= WITHIN_PP
        out.append({**{k: v for k, v in r.items() if k not in ("successes", "n", "errors")},
                    "ref_successes": r["successes"], "ref_n": r["n"], "sim_successes": ss, "sim_n": sn,
                    "g": g_statistic(ss, sn, r["successes"], r["n"]) if sn else math.nan,
                    "fit": reference.is_fit(r), "within_15pp": within})
    return out


def deviance(paper: str, sim: Iterable[dict], ref: Iterable[dict], reference: Reference) -> tuple[float, dict]:
    """The calibration objective: the summed G over the fit rows only, and its breakdown. A fit row the
    evaluation has no valid trial in makes the objective infinite (nothing to compare is not a good fit)."""
    fit_ref = fit_rows(paper, ref, reference)
    fit_keys = {row_key(paper, r) for r in fit_ref}
    fit_sim = [r for r in sim if row_key(paper, r) in fit_keys]  # the held-out rows dropped first
    rows = compare_rows(paper, fit_sim, fit_ref, reference)
    missing = [r for r in rows if not r["sim_n"]]
    total = math.inf if missing else sum(r["g"] for r in rows)
    within = sum(1 for r in rows if r["within_15pp"])
    ran = {row_key(paper, r) for r in fit_sim}
    unselected = [k for k in (row_key(paper, r) for r in fit_ref) if k not in ran]  # not even an error trial
    detail = {"fit_rows": len(rows), "fit_rows_within_15pp": within, "fit_rows_missing": len(missing),
              "fit_sim_trials": sum(r["sim_n"] for r in rows)}
    if unselected:
        detail.update(fit_rows_unselected=len(unselected), unselected_example=str(unselected[0]))
    return total, detail
