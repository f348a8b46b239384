"""The report every run gets, whatever its protocol: success per condition of the protocol's factors.

Factors. A trial id names its condition (``gate__drop_m=0.3__delay_s=0.02__r000``: the
controller, then each key of its ``[[conditions]]`` block with its value). The factors are the condition
keys, and ``controller``, whose value varies across the run's trials; the keys that do not vary are stated
once as held fixed. Noise draws are parameters too, but never condition keys, so they are never factors.
An index whose trial ids name no condition (a hand-made one) falls back on every parameter column that
varies. A factor's value is the trial's parameter column when that is one value per condition (exact, with
its type), else the text of the id (a condition key that also has noise drawn on it).

Counting, as in the paper reports (`scooplab.report.stats.Counts`): ``n`` = successes + failures;
``error`` (and any outcome other than success, failure and aborted) and ``aborted`` trials are counted apart
and left out of every rate. Intervals are Wilson 95 % (`scooplab.report.stats.wilson_interval`), in percent.

Tests. For each factor with exactly two levels, each pair of conditions that differ only in that factor is
compared with a two-sided Fisher exact test (`scooplab.report.stats.fisher_p`). A factor that one
level has no value for (a controller's own parameter, beside a controller that has none) does not keep a pair
apart, so such a controller is compared with the other at each of that parameter's levels. The tests are uncorrected;
the summary gives how many stay significant after Holm's correction.

Failure reasons. Per condition, the trials that did not succeed, tallied by the kind of their logged reason
(`scooplab.report.reasons`): the three commonest in the report, every kind in ``generic_reasons.csv``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from . import render
from .figure_cache import cached
from .generic_figures import _is_number, _show, success_figures  # noqa: F401 (_show: re-exported)
from .index import META_COLUMNS
from .parts import Part
from .reasons import reasons_table, tally_text, top_text
from .stats import ALPHA, Counts, counts, fisher_p, format_p, holm

__all__ = ["CONDITION_COLUMNS", "FISHER_COLUMNS", "condition_table", "condition_values", "factor_names",
           "factor_rates", "fisher_tests", "generic_part", "generic_report", "success_figures"]

#: Columns of :func:`condition_table` after the factor columns, in order.
CONDITION_COLUMNS = ("trials", "successes", "failures", "n", "success_pct", "ci_low_pct", "ci_high_pct",
                     "errors", "aborted")
#: Columns of :func:`fisher_tests`, in order.
FISHER_COLUMNS = ("factor", "level_a", "level_b", "condition", "a_successes", "a_n", "b_successes", "b_n",
                  "diff_pct", "p_value")
_NOT_PARAMS = {*META_COLUMNS, "path", "calibration"}
_ID_SEP = "__"


# ---------------------------------------------------------------------------------------------- factors
def _id_conditions(trial_ids: pd.Series) -> pd.DataFrame:
    """The ``key=value`` parts of each trial id (controller first, repetition last) as text columns."""
    stems = trial_ids.astype(str).str.rsplit(_ID_SEP, n=1).str[0]  # without the repetition
    unique = list(dict.fromkeys(stems))  # each condition parsed once, not each of its repetitions
    parsed = pd.DataFrame([dict(p.split("=", 1) for p in s.split(_ID_SEP)[1:] if "=" in p) for s in unique],
                          index=unique)
    return parsed.reindex(stems.to_numpy()).set_axis(trial_ids.index)


def _as_numbers(text: pd.Series) -> pd.Series:
    """Numbers where every value given is one, else the text as it is."""
    num = pd.to_numeric(text, errors="coerce")
    return num if num.notna().sum() == text.notna().sum() else text


def condition_values(trials: pd.DataFrame) -> pd.DataFrame:
    """Each trial's condition: ``controller`` and every condition key, in the protocol's order.

    Args:
        trials: the run index (`scooplab.report.load_index`); at least ``controller``.

    Returns:
        One row per trial (the index of ``trials``), one column per condition key; NaN where a trial's
        condition has no such key (a key of another ``[[conditions]]`` block).
    """
    out = pd.DataFrame({"controller": trials["controller"].astype(str)}, index=trials.index)
    ids = _id_conditions(trials["trial_id"]) if "trial_id" in trials.columns else pd.DataFrame(index=trials.index)
    if ids.shape[1]:
        for key in ids.columns:
            text = ids[key]
            named = text.notna()
            col = trials[key] if key in trials.columns else None
            # the column where it is one value per named condition; a block that does not name the key ran
            # with its default, which the column holds too
            exact = (col is not None and col[named].notna().all()
                     and col[named].groupby(text[named]).nunique().max() <= 1)
            out[key] = col if exact else _as_numbers(text)
        return out
    for key in trials.columns:  # ids that name no condition: every parameter column stands for one
        if key not in _NOT_PARAMS and "." not in key and key not in out:  # "kind.field": first-event columns
            out[key] = trials[key]
    return out


def factor_names(values: pd.DataFrame) -> list[str]:
    """The columns of :func:`condition_values` with more than one value (NaN aside)."""
    return [c for c in values.columns if values[c].nunique(dropna=True) > 1]


def _fixed(values: pd.DataFrame, factors: list[str]) -> str:
    """"k = v, ..." for the condition keys with one value throughout the trials that have them."""
    parts = []
    for c in values.columns:
        if c not in factors and values[c].notna().any():
            v = values[c].dropna().iloc[0]
            partial = "" if values[c].notna().all() else " (where set)"
            parts.append(f"{c} = {_show(v)}{partial}")
    return ", ".join(parts)


# ------------------------------------------------------------------------------------------------ counts
def _outcomes(trials: pd.DataFrame) -> pd.DataFrame:
    """``success``, ``valid`` and ``is_error`` as `scooplab.report.stats.counts` reads them, and ``aborted``."""
    outcome = trials["outcome"].astype(str).str.strip().str.lower()
    valid = outcome.isin(["success", "failure"])
    return pd.DataFrame({"success": outcome.eq("success"), "valid": valid, "is_error": ~valid,
                         "aborted": outcome.eq("aborted")}, index=trials.index)


def _count_row(g: pd.DataFrame) -> dict[str, float]:
    c: Counts = counts(g)
    lo, hi = c.wilson_pct()
    aborted = int(g["aborted"].sum())
    return {"trials": c.total, "successes": c.successes, "failures": c.n - c.successes, "n": c.n,
            "success_pct": c.pct, "ci_low_pct": lo, "ci_high_pct": hi, "errors": c.errors - aborted,
            "aborted": aborted}


def condition_table(trials: pd.DataFrame, factors: list[str] | None = None,
                    values: pd.DataFrame | None = None) -> pd.DataFrame:
    """Success per condition, one row per combination of the factors' levels that the run has.

    Args:
        trials: the run index.
        factors: the factors to group by (default :func:`factor_names` of :func:`condition_values`).
        values: :func:`condition_values` of ``trials``, when already at hand.

    Returns:
        The factor columns (NaN where a condition has no such key), then :data:`CONDITION_COLUMNS`:
        ``trials`` (all), ``successes``, ``failures``, ``n`` (successes + failures), ``success_pct`` and the
        Wilson 95 % bounds ``ci_low_pct`` / ``ci_high_pct`` (percent; NaN when n = 0), ``errors`` (error and
        other outcomes) and ``aborted``. Sorted by the factors; without factors, one row for the whole run.
        ``attrs["factors"]`` holds the factor names.
    """
    values = condition_values(trials) if values is None else values
    factors = factor_names(values) if factors is None else list(factors)
    d = pd.concat([values[factors], _outcomes(trials)], axis=1)
    if factors:
        rows = [dict(zip(factors, key if isinstance(key, tuple) else (key,), strict=True)) | _count_row(g)
                for key, g in d.groupby(factors, dropna=False, sort=True)]
    else:
        rows = [_count_row(d)]
    out = pd.DataFrame(rows, columns=[*factors, *CONDITION_COLUMNS])
    for col in ("trials", "successes", "failures", "n", "errors", "aborted"):
        out[col] = out[col].astype("int64")
    out.attrs["factors"] = factors
    return out


# ------------------------------------------------------------------------------------------------- tests
def _first(a: object, b: object) -> object:
    return b if pd.isna(a) else a


def fisher_tests(table: pd.DataFrame) -> pd.DataFrame:
    """Two-sided Fisher exact tests for the factors with exactly two levels (see the module docstring).

    Args:
        table: :func:`condition_table` (its ``attrs["factors"]``).

    Returns:
        :data:`FISHER_COLUMNS`, one row per pair of conditions: the factor, its two levels (``a`` the first
        in sort order), the other factors' values (``condition``), each side's successes and n, ``diff_pct``
        (b's rate minus a's, percentage points) and ``p_value`` (NaN when a side has no valid trial).
    """
    factors = list(table.attrs.get("factors", []))
    rows = []
    for f in factors:
        levels = sorted(table[f].dropna().unique())
        if len(levels) != 2:
            continue
        side_a, side_b = table[table[f] == levels[0]], table[table[f] == levels[1]]
        others = [k for k in factors if k != f]
        # a key one level never has (another controller's own parameter) does not tell conditions apart
        keys = [k for k in others if side_a[k].notna().any() and side_b[k].notna().any()]
        pairs = side_a.merge(side_b, on=keys, how="inner", suffixes=("_a", "_b")) if keys else \
            side_a.merge(side_b, how="cross", suffixes=("_a", "_b"))  # merge pairs NaN keys with NaN keys
        for r in pairs.to_dict("records"):
            at = [(k, r[k] if k in keys else _first(r[f"{k}_a"], r[f"{k}_b"])) for k in others]
            sa, na, sb, nb = (int(r[c]) for c in ("successes_a", "n_a", "successes_b", "n_b"))
            diff = (100.0 * sb / nb if nb else math.nan) - (100.0 * sa / na if na else math.nan)
            rows.append([f, levels[0], levels[1], ", ".join(f"{k}={_show(v)}" for k, v in at if not pd.isna(v))
                         or "all", sa, na, sb, nb, diff, fisher_p(sa, na, sb, nb)])
    return pd.DataFrame(rows, columns=list(FISHER_COLUMNS))


def _tests_line(tests: pd.DataFrame, table: pd.DataFrame) -> str:
    two = [f for f in table.attrs.get("factors", []) if table[f].nunique(dropna=True) == 2]
    if not two:
        return "Fisher exact tests: none (no factor has exactly two levels)."
    if tests.empty:
        return f"Fisher exact tests ({', '.join(two)}): none, no two conditions differ in one of them alone."
    ps = [p for p in tests["p_value"] if np.isfinite(p)]
    sig = sum(p < ALPHA for p in ps)
    return (f"Fisher exact tests ({', '.join(two)}; two-sided, per pair of conditions, uncorrected): {sig} of "
            f"{len(ps)} with p < {ALPHA:g}, {holm(ps)} after Holm's correction"
            + (f"; {len(tests) - len(ps)} not testable (a side without valid trials)." if len(ps) < len(tests)
               else "."))


# ------------------------------------------------------------------------------------------------ report
def _display_conditions(table: pd.DataFrame) -> pd.DataFrame:
    disp = pd.DataFrame({f: [_show(v) for v in table[f]] for f in table.attrs["factors"]})
    disp["trials"] = [str(v) for v in table["trials"]]
    disp["success/n"] = [f"{s}/{n}" for s, n in zip(table["successes"], table["n"], strict=True)]
    disp["success % [95% CI]"] = ["-" if not n else f"{p:.1f} [{lo:.1f}, {hi:.1f}]" for p, lo, hi, n in
                                  zip(table["success_pct"], table["ci_low_pct"], table["ci_high_pct"], table["n"],
                                      strict=True)]
    disp["error"] = [str(v) for v in table["errors"]]
    disp["aborted"] = [str(v) for v in table["aborted"]]
    return disp


def _display_tests(tests: pd.DataFrame) -> pd.DataFrame:
    return pd.DataFrame({
        "factor": tests["factor"],
        "a vs b": [f"{_show(a)} vs {_show(b)}" for a, b in zip(tests["level_a"], tests["level_b"], strict=True)],
        "at": tests["condition"],
        "a s/n": [f"{s}/{n}" for s, n in zip(tests["a_successes"], tests["a_n"], strict=True)],
        "b s/n": [f"{s}/{n}" for s, n in zip(tests["b_successes"], tests["b_n"], strict=True)],
        "b - a pp": ["-" if pd.isna(v) else f"{v:+.1f}" for v in tests["diff_pct"]],
        "p": [format_p(p) for p in tests["p_value"]],
    }, columns=["factor", "a vs b", "at", "a s/n", "b s/n", "b - a pp", "p"])


def _display_reasons(reasons: pd.DataFrame, factors: list[str], top: int = 3) -> pd.DataFrame:
    """Per condition with a trial that did not succeed: how many did not, and the `top` commonest reasons."""
    rows = []
    groups = reasons.groupby(factors, dropna=False, sort=False) if factors else [((), reasons)]
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        pairs = list(zip(g["reason"], g["count"].astype(int), strict=True))
        rows.append([*(_show(v) for v in key), str(sum(n for _, n in pairs)), top_text(pairs, top)])
    return pd.DataFrame(rows, columns=[*factors, "not success", "commonest reasons (trials)"])


def _title(trials: pd.DataFrame, table: pd.DataFrame, run_name: str | None) -> str:
    protos = sorted({str(p) for p in trials["protocol_name"].dropna()}) if "protocol_name" in trials else []
    label = " / ".join(x for x in [run_name or "", ", ".join(protos)] if x) or "unnamed run"
    return f"All conditions - {label}: {_counts_text(trials, table)}"


def _counts_text(trials: pd.DataFrame, table: pd.DataFrame) -> str:
    s, f, e, a = (int(table[c].sum()) for c in ("successes", "failures", "errors", "aborted"))
    factors = table.attrs["factors"]
    levels = ", ".join(f"{k} ({table[k].nunique(dropna=True)})" for k in factors) or "none (one condition)"
    return (f"{len(trials)} trials ({s} success, {f} failure, {e} error, {a} aborted); factors (levels): "
            f"{levels}")


def _align(disp: pd.DataFrame, left: tuple[str, ...]) -> str:
    return "".join("l" if c in left else "r" for c in disp.columns)


def _check_input(trials: pd.DataFrame, fmt: str) -> None:
    """ValueError, one line, for an unknown format or an index without the columns every report needs."""
    if fmt not in render.FORMATS:
        raise ValueError(f"unknown format {fmt!r}; expected one of {render.FORMATS}")
    missing = [c for c in ("controller", "outcome") if c not in trials.columns]
    if missing:
        raise ValueError(f"trials lack required columns {missing}")


#: Levels of a factor shown one by one in the terminal's rates; a factor with more: its best and worst.
MAX_LEVELS_SHOWN = 13


def _rate(s: int, n: int) -> str:
    return f"{s}/{n} {100.0 * s / n:.1f} %" if n else f"{s}/{n}"


def factor_rates(trials: pd.DataFrame, values: pd.DataFrame, factors: list[str]) -> pd.DataFrame:
    """Success per level of each factor, the others pooled: one display row per factor.

    Returns:
        Columns ``factor`` and ``successes/n per level`` (``"0.04 16/21 76.2 %; 0.17 ..."``, levels in order;
        a factor of more than :data:`MAX_LEVELS_SHOWN` levels shows its best and worst level). A factor some
        trials have no value of (a parameter their controller does not declare) counts the others only.
    """
    o = _outcomes(trials)
    rows = []
    for f in factors:
        d = pd.concat([values[f], o], axis=1)
        d = d[d[f].notna()]
        per = [(lv, int(g["success"].sum()), int(g["valid"].sum())) for lv, g in d.groupby(f, sort=True)]
        if len(per) > MAX_LEVELS_SHOWN:
            rated = [x for x in per if x[2]]
            best = max(rated, key=lambda x: x[1] / x[2], default=None)
            worst = min(rated, key=lambda x: x[1] / x[2], default=None)
            text = (f"{len(per)} levels; best {_show(best[0])} {_rate(*best[1:])}, worst {_show(worst[0])} "
                    f"{_rate(*worst[1:])}" if best is not None else f"{len(per)} levels, no valid trial")
        else:
            text = "; ".join(f"{_show(lv)} {_rate(s, n)}" for lv, s, n in per)
        where = "" if len(d) == len(trials) else f" ({len(d)} trials that have it)"
        rows.append([f + where, text])
    return pd.DataFrame(rows, columns=["factor", "successes/n per level"])


def model_line(trials: pd.DataFrame) -> str:
    """The model the trials ran on (`scooplab.calibrations.describe_model`), one line per distinct model."""
    from .headline import model_lines

    return "\n".join(model_lines(trials))


NOTE_COUNTS = ("n = success + failure; error and aborted trials are counted apart, out of every rate; Wilson "
               "95 % intervals in percent.")
NOTE_REASONS = ("Reasons: each trial's logged outcome reason with its numbers replaced by #, the commonest "
                "first; generic_reasons.csv has every kind per condition, with one logged reason as example.")


def generic_part(trials: pd.DataFrame, out_dir: Path | None, fmt: str = "table", *,
                 run_name: str | None = None, model: str | None = None) -> Part:
    """:func:`generic_report` and the pieces of it the terminal's short report shows (`scooplab.report.parts`).

    Args:
        model: the model line(s) to state (default: :func:`model_line` of the trials).
    """
    _check_input(trials, fmt)
    values = condition_values(trials)
    factors = factor_names(values)
    table = condition_table(trials, factors, values)
    tests = fisher_tests(table)
    reasons = reasons_table(trials, values, factors)
    title = _title(trials, table, run_name)
    conds, tdisp, rdisp = _display_conditions(table), _display_tests(tests), _display_reasons(reasons, factors)
    calign = _align(conds, tuple(f for f in factors if not _is_number(table[f])))
    talign = _align(tdisp, ("factor", "a vs b", "at"))
    ralign = _align(rdisp, (*(f for f in factors if not _is_number(table[f])), "commonest reasons (trials)"))
    fixed = _fixed(values, factors)
    model = model_line(trials) if model is None else model
    tests_line = _tests_line(tests, table)
    notes = "\n".join(x for x in [NOTE_COUNTS, f"Held fixed: {fixed}." if fixed else "", model, tests_line] if x)
    head_c = "Success per condition"
    head_r = "Failure reasons per condition (trials that did not succeed)"
    head_t = "Fisher exact tests, factors of two levels (b - a: percentage points)"
    md_tests = render.render_markdown(tdisp, align=talign) if len(tests) else "none"
    md_reasons = (render.render_markdown(rdisp, align=ralign) + "\n\n" + NOTE_REASONS) if len(rdisp) else "none"
    md = "\n\n".join([f"# {title}", f"## {head_c}", render.render_markdown(conds, align=calign), notes,
                      f"## {head_r}", md_reasons, f"## {head_t}", md_tests])
    tex = "\n\n".join([f"% {title}", render.render_latex(conds, align=calign, caption=f"{title}. {notes}",
                                                         label="tab:generic")]
                      + ([render.render_latex(tdisp, align=talign, caption=head_t, label="tab:generic_fisher")]
                         if len(tests) else []))
    files = [("generic.md", "success per condition, failure reasons per condition, Fisher tests")]
    if out_dir is not None:
        render.write_outputs(out_dir, ("generic.csv", render.render_csv(table)), ("generic.md", md),
                             ("generic.tex", tex))
        (Path(out_dir) / "generic_fisher.csv").write_text(render.render_csv(tests), encoding="utf-8")
        (Path(out_dir) / "generic_reasons.csv").write_text(render.render_csv(reasons), encoding="utf-8")
        cached(out_dir, "generic", (table,), lambda: success_figures(table, out_dir), code_of=success_figures)
        files += [("generic_reasons.csv", "every failure reason per condition"),
                  ("generic_fisher.csv", "the Fisher tests")]
    text = "\n".join([title, "", head_c, render.render_text(conds, align=calign), notes]
                     + (["", head_r, render.render_text(rdisp, align=ralign), NOTE_REASONS] if len(rdisp) else [])
                     + (["", head_t, render.render_text(tdisp, align=talign)] if len(tests) else []))
    out = render.pick_format(fmt, table=text, md=md, csv=render.render_csv(table), latex=tex)
    lines = [f"Held fixed: {fixed}." if fixed else "", tests_line, tally_text(trials)]
    rates = factor_rates(trials, values, factors) if factors else None
    return Part(heading=f"All conditions: {_counts_text(trials, table)}", text=out,
                rates_title="Success per factor level, the other factors pooled (successes/n)", rates=rates,
                rates_align="ll", lines=[x for x in lines if x], files=files)


def generic_report(trials: pd.DataFrame, out_dir: Path | None, fmt: str = "table", *,
                   run_name: str | None = None, model: str | None = None) -> str:
    """The report of any run: success per condition, the failure reasons per condition, the Fisher tests of
    two-level factors, the figures.

    Args:
        trials: the run index (`scooplab.report.load_index`); at least ``controller`` and ``outcome``.
        out_dir: when given, also writes ``generic.csv`` (:func:`condition_table`), ``generic_fisher.csv``
            (:func:`fisher_tests`), ``generic_reasons.csv`` (`scooplab.report.reasons.reasons_table`),
            ``generic.md``, ``generic.tex`` and the figures (:func:`success_figures`) there.
        fmt: ``table`` (aligned text), ``md``, ``csv`` (the condition table, machine-readable) or ``latex``.
        run_name: the name shown in the title.
        model: the model line(s) to state (default: from the trials' scene and calibration).

    Returns:
        The text to print.

    Raises:
        ValueError: on an unknown format or an index without ``controller`` / ``outcome``.
    """
    return generic_part(trials, out_dir, fmt, run_name=run_name, model=model).text
