"""Paper B's report (Lynch & McGinn, tactile sensing for grasping a rolling ball): Table I side by side
with the paper, the discussion's claims checked on the run, and Fig. 3 / Fig. 5 style figures.

Table I semantics. Rows are the paper's: offsets 0, 11, 23, 34, 46, 57, 69 mm (printed rounded down; a
run offset maps to ``floor(offset)`` when that is one of them, negative offsets are left out; the numeric
table keeps these keys, the printed one shows the run's offsets as its protocol gives them, 11.5), x speed
x delay. ``delay_ms`` is the grasp time minus the optimum, grasp times being leads before contact: a
predictive lead within 5 ms of 0.30 / 0.17 / 0.04 s gives +133 (early) / 0 / -133 (late); other leads (a sweep) do not
enter Table I. Control = predictive trials at that delay; reactive = reactive trials at that offset
and speed, the same group compared with each of the three delays (as in the paper). ``n`` counts
success + failure; error / aborted trials are counted in ``*_errors``. Rows without any trial in the
run are left out; a row with trials on one side only has NaN on the other.

Only the paper's conditions: Table I has rows only at the paper's speeds and Table I's offsets, and the
figures and findings take only the trials at the paper's speeds and offsets within its +-69 mm; every
other trial is in the generic report (`scooplab.report.generic`). A reactive group without any predictive
trial at its offset and speed is one row (under delay 0, ``lead_s`` NaN, the paper's reactive values only),
not three rows of empty predictive columns.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from scooplab.experiments.tactile.report.reference import TACTILE_TABLE1_COLUMNS, tactile_table1
from scooplab.report import render
from scooplab.report.calibration import is_fit, run_calibration, summary_line
from scooplab.report.constants import evidence_line
from scooplab.report.figure_cache import cached
from scooplab.report.parts import Finding, Part
from scooplab.report.stats import chi2_2x2

from .tactile_data import (
    DELAY_READING,
    PAPER_OFFSET_RUN_MM,
    PAPER_OFFSETS_MM,
    PAPER_SPEEDS_M_S,
    TABLE_LEADS_S,
    Counts,
    counts,
    lead_for_delay,
    prepare,
)
from .tactile_display import LATEX_HEADERS, display_table
from .tactile_figures import figures
from .tactile_findings import findings

__all__ = ["Finding", "TABLE1_COLUMNS", "display_table", "figures", "findings", "table1", "tactile_part",
           "tactile_report"]

_SIM_COLUMNS = TACTILE_TABLE1_COLUMNS  # the simulated values carry the paper CSV's names
_PAPER_COLUMNS = tuple(f"paper_{c}" for c in _SIM_COLUMNS[4:]) + ("paper_p_text",)
#: Columns of :func:`table1`, in order.
TABLE1_COLUMNS = (
    _SIM_COLUMNS
    + ("control_ci_low_pct", "control_ci_high_pct", "reactive_ci_low_pct", "reactive_ci_high_pct")
    + ("control_errors", "reactive_errors")
    + _PAPER_COLUMNS
    + ("control_role", "reactive_role")
)
_COUNT_COLUMNS = ("control_n", "reactive_n", "control_errors", "reactive_errors", "paper_control_n")
_COUNT_COLUMNS += ("paper_reactive_n",)


def _side(c: Counts | None, prefix: str) -> dict[str, float]:
    if c is None:
        keys = ("n", "success_pct", "ci_low_pct", "ci_high_pct", "errors")
        return {f"{prefix}_{k}": math.nan for k in keys}
    lo, hi = c.wilson_pct()
    return {
        f"{prefix}_n": c.n,
        f"{prefix}_success_pct": c.pct,
        f"{prefix}_ci_low_pct": lo,
        f"{prefix}_ci_high_pct": hi,
        f"{prefix}_errors": c.errors,
    }


def _paper_lookup() -> dict[tuple[int, float, int], dict]:
    ref = tactile_table1()
    keys = zip(ref["offset_mm"], ref["speed_m_s"], ref["delay_ms"], strict=True)
    return {
        (int(o), round(float(s), 4), int(dl)): row
        for (o, s, dl), row in zip(keys, ref.to_dict("records"), strict=True)
    }


def table1(trials: pd.DataFrame) -> pd.DataFrame:
    """Table I of paper B computed on a run, with the paper's values alongside.

    Args:
        trials: the runner's trial index (one row per trial; see the module docstring).

    Returns:
        One row per (offset_mm, speed_m_s, delay_ms) with trials in the run, sorted like the paper, with
        the columns :data:`TABLE1_COLUMNS`: the simulated ``control_n`` ... ``p_value`` (named like the
        paper's CSV; percentages 0..100; chi-square with Yates' correction), Wilson 95 % bounds in
        percent, error counts, then ``paper_*`` (the published values; ``paper_p_value`` is NaN where the
        paper prints only ``<0.001`` or ``NA``, the printed string is in ``paper_p_text``). Count columns
        are nullable integers.
    """
    d = prepare(trials)
    d = d[d["table_offset"].isin(PAPER_OFFSETS_MM) & _at_paper_speed(d["speed"])]
    pred = d[(d["controller"] == "predictive") & d["delay_ms"].notna()]
    reac = d[d["controller"] == "reactive"]
    pred_groups = {k: counts(g) for k, g in pred.groupby(["table_offset", "speed", "delay_ms"])}
    reac_groups = {k: counts(g) for k, g in reac.groupby(["table_offset", "speed"])}
    keys = set(pred_groups)
    with_control = {(off, spd) for off, spd, _ in pred_groups}
    for off, spd in reac_groups:
        # the paper's layout (the group under each delay) where the run has a predictive group to compare
        # it with; else the group once, under delay 0
        delays = TABLE_LEADS_S.values() if (off, spd) in with_control else (0,)
        keys.update((off, spd, float(dl)) for dl in delays)
    paper = _paper_lookup()
    fit = (run_calibration(trials)[0] or {}).get("fit")
    rows = []
    for off, spd, dl in sorted(keys):
        c, r = pred_groups.get((off, spd, dl)), reac_groups.get((off, spd))
        alone = (off, spd) not in with_control  # a reactive group with no predictive trial beside it
        chi2, p = (
            chi2_2x2(c.successes, c.n, r.successes, r.n)
            if c is not None and r is not None
            else (math.nan,) * 2
        )
        row: dict[str, object] = {
            "offset_mm": off,
            "speed_m_s": spd,
            "delay_ms": dl,
            "lead_s": math.nan if alone else lead_for_delay(dl),
            "chi2": chi2,
            "p_value": p,
        }
        row |= _side(c, "control") | _side(r, "reactive")
        ref = paper.get((int(off), round(spd, 4), int(dl)))
        for col in _SIM_COLUMNS[4:]:
            shown = ref is not None and (not alone or col.startswith("reactive_"))
            row[f"paper_{col}"] = ref[col] if shown else math.nan
        row["paper_p_text"] = None if ref is None or alone else str(ref["p_text"])
        for side, group, delay in (("control", "predictive", dl), ("reactive", "reactive", None)):
            cell = {"offset_mm": off, "speed_m_s": spd, "group": group, "delay_ms": delay}
            none = not fit or (side == "control" and alone)
            row[f"{side}_role"] = "" if none else ("fit" if is_fit(fit, cell) else "held out")
        rows.append(row)
    out = pd.DataFrame(rows, columns=list(TABLE1_COLUMNS))
    for col in TABLE1_COLUMNS:
        if col not in ("paper_p_text", "control_role", "reactive_role"):
            out[col] = pd.to_numeric(out[col], errors="coerce").astype(float)
    if len(out) and np.all(np.mod(out["offset_mm"], 1) == 0):
        out["offset_mm"] = out["offset_mm"].astype("int64")
    out["delay_ms"] = out["delay_ms"].astype("int64")
    for col in _COUNT_COLUMNS:
        out[col] = out[col].round().astype("Int64")
    out["paper_p_text"] = out["paper_p_text"].astype(object)
    out = out.reset_index(drop=True)
    out.attrs["run_offsets"] = _run_offsets(d)
    return out


def _run_offsets(d: pd.DataFrame) -> dict[int, str]:
    """Table I row offset -> the run's offset(s) in it, as the protocol gives them (11 -> "11.5")."""
    out = {}
    for key, g in d.groupby("table_offset"):
        values = sorted({float(v) for v in g["offset"].dropna()})
        out[int(key)] = ", ".join(f"{v:g}" for v in values) or f"{key:g}"
    return out


def _at_paper_speed(speed: pd.Series) -> pd.Series:
    """Speeds (m/s) within 0.05 mm/s of one of the paper's three."""
    return pd.Series(np.isclose(speed.to_numpy(float)[:, None], PAPER_SPEEDS_M_S, rtol=0.0, atol=5e-5).any(axis=1),
                     index=speed.index)


_PAPER_OFFSET_MAX_MM = max(PAPER_OFFSET_RUN_MM.values())


def paper_condition_trials(trials: pd.DataFrame) -> pd.DataFrame:
    """The trials in the paper's conditions, those its figures and findings are about: the predictive and
    reactive controllers at the paper's speeds, offsets within its +-69 mm (all leads: Fig. 3 is a sweep)."""
    d = prepare(trials)
    keep = d.index[_at_paper_speed(d["speed"]) & (d["offset"].abs() <= _PAPER_OFFSET_MAX_MM + 1e-6)]
    return trials.loc[keep]


# ---------------------------------------------------------------------------------------------- report
def _run_counts(trials: pd.DataFrame) -> tuple[int, int, int, int]:
    d = prepare(trials)
    c = counts(d)
    return (len(d), c.successes, c.n - c.successes, c.errors)


def _title(trials: pd.DataFrame, run_name: str | None, run_counts: tuple[int, int, int, int]) -> str:
    protos = []
    if "protocol_name" in trials.columns:
        protos = sorted({str(p) for p in trials["protocol_name"].dropna()})
    name = run_name or trials.attrs.get("run_name") or trials.attrs.get("run") or ""
    label = " / ".join(x for x in [str(name), ", ".join(protos)] if x) or "unnamed run"
    total, s, f, e = run_counts
    return (
        f"Paper B (Lynch & McGinn, tactile grasping of a rolling ball) - {label}: "
        f"{total} trials ({s} success, {f} failure, {e} error/aborted)"
    )


def _error_line(table: pd.DataFrame, run_errors: int) -> str:
    """The error / aborted trials, explaining the error columns only when the table prints them."""
    ce = int(table["control_errors"].fillna(0).sum()) if len(table) else 0
    # a reactive group is repeated under its three delays: count it once
    re_ = (
        int(table.drop_duplicates(["offset_mm", "speed_m_s"])["reactive_errors"].fillna(0).sum())
        if len(table)
        else 0
    )
    whole = f"{run_errors} in the whole run (negative offsets and sweep leads included)"
    if not (ce or re_):
        return f"Error/aborted trials: none in Table I rows; {whole}." if run_errors else \
            "Error/aborted trials: none."
    return (
        f"Error/aborted trials (excluded from n; per row in the columns ctrl err and reac err): {ce} control "
        f"and {re_} reactive in Table I rows; {whole}."
    )


CELLS_NOTE = ("Cells: successes/n (n = success + failure) and the rate in %, the run's with its Wilson 95 % "
              "interval; the paper's n with its printed rate (successes = n x rate, rounded).")


def _offsets_note(table: pd.DataFrame) -> str:
    """Said only when the printed offsets are not the paper's row keys (11.5 where the paper prints 11)."""
    shown = {k: v for k, v in (table.attrs.get("run_offsets") or {}).items() if v != f"{k:g}"}
    if not shown:
        return ""
    pairs = ", ".join(f"{v} ({k})" for k, v in sorted(shown.items()))
    return (f"Offsets as the protocol gives them, the paper's printed row offset in brackets: {pairs}; "
            "table1.csv keys its rows by the paper's.")


def _outside_note(trials: pd.DataFrame, matching: pd.DataFrame) -> str:
    """Which of the run's trials are in none of the paper's conditions, and where they are reported."""
    d = prepare(trials)
    rest = d[~d.index.isin(matching.index)]
    paper_b = trials["paper"].astype(str).str.strip().str.upper().eq("B").sum() if "paper" in trials else len(trials)
    others = int(paper_b) - len(d)
    if not len(rest) and not others:
        return ""
    what = []
    speeds = sorted({float(s) for s in rest["speed"].dropna()} - set(PAPER_SPEEDS_M_S))
    if speeds:
        what.append("speeds " + ", ".join(f"{s:g}" for s in speeds) + " m/s")
    if (rest["offset"].abs() > _PAPER_OFFSET_MAX_MM + 1e-6).any():
        what.append(f"offsets beyond +-{_PAPER_OFFSET_MAX_MM:g} mm")
    if others:
        what.append(f"{others} trials of other controllers")
    return (f"Not in the paper's conditions ({'; '.join(what)}): {len(rest) + others} trials, left out of "
            "Table I, the figures and the findings; the report of all conditions below has them.")


def _notes(trials, matching, table, run_counts, conditions, model) -> tuple[str, list[str]]:
    """(the notes under Table I, the short lines of them the terminal shows)."""
    outside = _outside_note(trials, matching)
    notes = [DELAY_READING, CELLS_NOTE, _offsets_note(table), model,
             summary_line("B", trials, conditions), _error_line(table, run_counts[3]), outside,
             evidence_line(trials)]
    if not len(table):
        notes.insert(0, "No trial falls in a Table I row (offsets >= 0 at lead 0.30/0.17/0.04 s or reactive).")
    short = [x for x in (outside, _error_line(table, run_counts[3]) if run_counts[3] else "") if x]
    return "\n".join(x for x in notes if x), short


FILES = [("table1.md", "Table I beside the paper"), ("findings.md", "the findings with their criteria and the "
                                                                     "paper's numbers")]


def tactile_part(
    trials: pd.DataFrame, out_dir: Path | None, fmt: str = "table", *, run_name: str | None = None,
    model: str | None = None,
) -> Part:
    """:func:`tactile_report` and the pieces of it the terminal's short report shows (`scooplab.report.parts`):
    the findings, the headline rates (`scooplab.report.headline.paper_rates`) and the short notes."""
    from scooplab.report.generic import model_line
    from scooplab.report.headline import paper_rates

    from .tactile_data import conditions_of as tactile_conditions_of

    if fmt not in render.FORMATS:
        raise ValueError(f"unknown format {fmt!r}; expected one of {render.FORMATS}")
    matching = paper_condition_trials(trials)
    table = table1(matching)
    found = findings(matching, table)
    run_counts = _run_counts(trials)
    title = _title(trials, run_name, run_counts)
    total, s, f, e = run_counts
    heading = (f"Paper B (Lynch & McGinn, tactile grasping of a rolling ball): {total} trials ({s} success, {f} "
               f"failure, {e} error/aborted)")
    if matching.empty:  # nothing of the paper's to show: say so in one paragraph, write no empty tables
        line = ("No trial of this run is in paper B's conditions (the predictive or reactive controller at "
                f"{' / '.join(f'{s:g}' for s in PAPER_SPEEDS_M_S)} m/s, offsets within +-{_PAPER_OFFSET_MAX_MM:g} "
                f"mm): no Table I, figures or findings; the report of all conditions below has its {len(trials)} "
                "trials.")
        text = render.pick_format(fmt, table=f"{title}\n{line}", md=f"# {title}\n\n{line}",
                                  csv=render.render_csv(table), latex=f"% {title}\n% {line}")
        return Part(heading=heading, text=text, lines=[line])
    conditions = tactile_conditions_of(table)
    model = model_line(trials) if model is None else model
    notes, short = _notes(trials, matching, table, run_counts, conditions, model)
    rates_title, rates, match = paper_rates("B", matching, conditions)
    disp = display_table(table)
    disp.loc[table["lead_s"].isna().to_numpy(), "delay ms"] = "-"  # a reactive group alone, listed once
    align = "r" * disp.shape[1]
    md = "\n\n".join(
        [
            f"# {title}",
            "## Table I",
            render.render_markdown(disp, align=align),
            notes,
            "## Findings",
            render.render_findings(found, "md"),
        ]
    )
    heads = [LATEX_HEADERS.get(c, render.latex_escape(c)) for c in disp.columns]
    tex = render.render_latex(
        disp, align=align, headers=heads, caption=f"{title}. {notes}", label="tab:tactile1"
    )
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "table1.csv").write_text(render.render_csv(table), encoding="utf-8")
        (out / "table1.md").write_text(md + "\n", encoding="utf-8")
        (out / "table1.tex").write_text(tex + "\n", encoding="utf-8")
        (out / "findings.md").write_text(
            f"# Findings: {title}\n\n" + render.render_findings(found, "md", details=True) + "\n",
            encoding="utf-8",
        )
        cached(out, "tactile", (matching,), lambda: figures(matching, out), code_of=figures)
    if fmt == "csv":
        text = render.render_csv(table)
    elif fmt == "md":
        text = md
    elif fmt == "latex":
        text = f"% {title}\n{tex}\n\n" + render.render_findings(found, "latex")
    else:
        text = "\n".join([title, "", "Table I", render.render_text(disp, align=align), notes, "", "Findings",
                          render.render_findings(found, "table")])
    return Part(heading=heading, text=text, findings=found, rates_title=rates_title, rates=rates,
                rates_align="l" + "r" * (rates.shape[1] - 1) if rates is not None else None,
                lines=[x for x in [match, *short] if x], files=FILES if out_dir is not None else [])


def tactile_report(
    trials: pd.DataFrame, out_dir: Path | None, fmt: str = "table", *, run_name: str | None = None,
    model: str | None = None,
) -> str:
    """Paper B's report: title, Table I (sim vs paper), the error-trial count and the findings.

    Args:
        trials: the runner's trial index.
        out_dir: when given, also writes ``table1.csv``, ``table1.md``, ``table1.tex``, ``findings.md`` and
            the PNG figures there (created if needed).
        fmt: ``table`` (aligned text), ``md``, ``csv`` (Table I only, machine-readable) or ``latex``.
        run_name: name shown in the title (default ``trials.attrs["run_name"]`` if set).
        model: the model line(s) to state (default: from the trials' scene and calibration).

    Returns:
        The text to print.

    Raises:
        ValueError: on an unknown format.
    """
    return tactile_part(trials, out_dir, fmt, run_name=run_name, model=model).text
