"""A run's calibration, from its logs: which reference-table cells were fitted, and how the others compare.

A protocol's ``[calibration]`` table (`scooplab.protocol.Calibration`) names the study that fitted some assumed
constants, the rows of a paper's reference table it was fitted on (``fit``: filters over the paper's condition
keys, `scooplab.report.paper.condition_keys`) and the values. Each trial logs it (metadata ``calibration``; the
index column holds it as JSON). A cell is one success rate of the paper's table (`Paper.conditions`: a row may
hold several, one per compared group).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import pandas as pd

from .paper import condition_keys, paper_conditions, plain_key, table1_conditions

__all__ = ["WITHIN_PP", "cells", "fit_problem", "is_fit", "match_line", "run_calibration", "summary_line"]

WITHIN_PP = 15.0  # "matches the paper": |simulated - paper| success rate within 15 percentage points


def is_fit(fit: Iterable[Mapping[str, Any]], row: Mapping[str, Any]) -> bool:
    """Whether a Table I row (its condition keys) matches any of the filters (every key of one filter)."""
    from scooplab.selection import Selection

    return any(all(Selection(f).accepts(k, row.get(k)) for k in f) for f in fit)


def fit_problem(paper: str, fit: Any, rows: Sequence[Mapping[str, Any]]) -> str | None:
    """None when `fit` is a usable list of row filters over `rows` (the reference table), else what is wrong:
    not a list of non-empty tables, an unknown key, a filter matching no row, or every row fitted."""
    from scooplab.text import show

    cols = condition_keys(paper)
    if not isinstance(fit, list) or not fit or not all(isinstance(f, dict) and f for f in fit):
        return (f"expected a list of row filters, e.g. [{{ {cols[0]} = ... }}]: the rows fitted (every other row "
                "is held out)")
    for f in fit:
        for k in f:
            if k not in cols:
                return f"unknown row key {show(k)}; expected one of {', '.join(cols)}"
        if not any(is_fit([f], r) for r in rows):
            return f"the filter {show(f)} matches no row of the reference table"
    if all(is_fit(fit, r) for r in rows):
        return "every reference row is fitted: leave some rows out, they are the test"
    return None


def paper_rows(paper: str) -> list[dict[str, Any]]:
    """The paper's Table I cells as rows: the condition keys, then ``successes`` and ``n``."""
    cols = condition_keys(paper)
    return [{**dict(zip(cols, key, strict=True)), "successes": s, "n": n}
            for key, (s, n) in paper_conditions(paper).items()]


def _filter_text(f: Mapping[str, Any]) -> str:
    text = "{ " + ", ".join(f"{k} = {json.dumps(v)}" for k, v in f.items()) + " }"
    return text if len(text) <= 120 else text[:120] + "..."


def run_calibration(trials: pd.DataFrame) -> tuple[dict | None, str]:
    """(the run's calibration record or None, a problem): the problem is "" when every trial logged the same
    record or none did, else one line (a run mixing calibrations has no single held-out set)."""
    if trials.empty or "calibration" not in trials.columns:
        return None, ""
    col = trials["calibration"]
    texts = set(col.dropna())
    if not texts:
        return None, ""
    if len(texts) > 1 or col.isna().any():
        return None, "the run's trials carry different calibrations (or some none): no held-out figure"
    try:
        rec = json.loads(next(iter(texts)))
    except ValueError:
        return None, "the trials' calibration record is not readable"
    if not isinstance(rec, dict) or not isinstance(rec.get("fit"), list):
        return None, "the trials' calibration record is not readable"
    return rec, ""


def cells(paper: str, trials: pd.DataFrame, fit: Sequence[Mapping[str, Any]] | None,
          conditions: pd.DataFrame | None = None) -> pd.DataFrame:
    """Every paper cell the run has trials in: condition keys, ``sim_successes``, ``sim_n``, ``paper_successes``,
    ``paper_n``, ``diff_pp`` (simulated minus paper rate), ``within`` (|diff| <= WITHIN_PP) and ``fit`` (True
    for a fitted cell; all False without a calibration). ``conditions``: the run's
    `scooplab.report.compare.table1_conditions`, when already at hand."""
    cols = condition_keys(paper)
    ref = paper_conditions(paper)
    rows = []
    conditions = table1_conditions(paper, trials) if conditions is None else conditions
    for r in conditions.to_dict("records"):
        key = plain_key(r[c] for c in cols)
        if key not in ref or not r["n"]:
            continue
        ps, pn = ref[key]
        diff = 100.0 * r["successes"] / r["n"] - 100.0 * ps / pn
        row = dict(zip(cols, key, strict=True))
        rows.append({**row, "sim_successes": int(r["successes"]), "sim_n": int(r["n"]), "paper_successes": ps,
                     "paper_n": pn, "diff_pp": diff, "within": abs(diff) <= WITHIN_PP,
                     "fit": bool(fit) and is_fit(fit, row)})
    return pd.DataFrame(rows, columns=[*cols, "sim_successes", "sim_n", "paper_successes", "paper_n", "diff_pp",
                                       "within", "fit"])


def _count(part: pd.DataFrame) -> str:
    n, k = len(part), int(part["within"].sum())
    return f"{k} of {n} ({100.0 * k / n:.0f} %)" if n else "0 of 0"


def summary_line(paper: str, trials: pd.DataFrame, conditions: pd.DataFrame | None = None) -> str:
    """One line for a report's notes: the calibration (study, fit rows, values) and how many held-out and fit
    cells are within WITHIN_PP of the paper; or, without one, how many cells are."""
    rec, problem = run_calibration(trials)
    if problem:
        return f"Calibration: {problem}."
    table = cells(paper, trials, rec["fit"] if rec else None, conditions)
    if rec is None:
        return (f"Uncalibrated (no [calibration] in the run's protocol): {_count(table)} cells within "
                f"{WITHIN_PP:g} percentage points of the paper.")
    values = ", ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}"
                       for k, v in (rec.get("values") or {}).items())
    fit = "; ".join(_filter_text(f) for f in rec["fit"])
    fit_mask = table["fit"].astype(bool) if "fit" in table else pd.Series(False, index=table.index)
    held, fitted = table[~fit_mask], table[fit_mask]
    return (f"Calibrated by study {rec.get('study', '?')} ({values}) on the fit rows {fit}; every other cell is "
            f"held out. Within {WITHIN_PP:g} percentage points of the paper: held out {_count(held)}, "
            f"fit {_count(fitted)}.")


def match_line(table: pd.DataFrame, rec: Mapping[str, Any] | None, problem: str = "") -> str:
    """The terminal's line on how close the run is to the paper: of :func:`cells`' `table`, the held-out and the
    fit cells within WITHIN_PP (a calibrated run, `rec`), or all cells (an uncalibrated one)."""
    if problem:
        return f"Calibration: {problem}."
    if not len(table):
        return ""
    head = f"Cells (Table I success rates) within {WITHIN_PP:g} percentage points of the paper:"
    if rec is None:
        return f"{head} {_count(table)} (no calibration: every cell is a test)."
    held, fitted = table[~table["fit"]], table[table["fit"]]
    fit = "; ".join(_filter_text(f) for f in rec.get("fit") or [])
    return f"{head} held out {_count(held)}, fit {_count(fitted)} (fit rows: {fit})."
