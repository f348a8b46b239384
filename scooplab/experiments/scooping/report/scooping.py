"""Paper A's report (high-speed scooping with a direct-drive hand): Table I side by side with the paper, the
paired comparisons, the interaction duration and the claims of Sec. IV-B checked on the run, as text,
Markdown, CSV or LaTeX. The numbers: scooping_data.py (trials -> rows -> Table I, comparisons); the claims:
scooping_findings.py; the figures: scooping_figures.py. Every number comes from the trial index (MCAP
metadata); nothing is re-simulated.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from scooplab.report import render
from scooplab.report.parts import Finding, Part
from scooplab.report.stats import counts, format_p

from .scooping_comparisons import COMPARISON_COLUMNS, comparisons
from .scooping_constants import constants_line, model_constants
from .scooping_data import (
    ALPHA,
    INTERACTION_LIMIT_S,
    METHOD_NAMES,
    OBJECT_NAMES,
    PAPER_GAINS,
    READINGS_COLUMNS,
    TABLE1_COLUMNS,
    _gains_text,
    _same_gains,
    _table,
    assign_rows,
    fisher_p,
    not_in_table,
    prepare,
    reading_text,
    readings_table,
    row_labels,
    table1,
)
from .scooping_findings import _findings, findings

__all__ = [
    "ALPHA",
    "COMPARISON_COLUMNS",
    "READINGS_COLUMNS",
    "TABLE1_COLUMNS",
    "Finding",
    "assign_rows",
    "comparisons",
    "findings",
    "fisher_p",
    "model_constants",
    "prepare",
    "readings_table",
    "row_labels",
    "scooping_part",
    "scooping_report",
    "table1",
]

# --------------------------------------------------------------------------------------------------- display
def _f(x: object, fmt: str) -> str:
    return "-" if x is None or pd.isna(x) else format(float(x), fmt)


def _rate_cell(s: object, n: object, lo: float, hi: float) -> str:
    if pd.isna(n) or not int(n):
        return "-"
    return f"{int(s)}/{int(n)} {100 * int(s) / int(n):.0f}% [{lo:.0f}, {hi:.0f}]"


def _gains_cell(r: pd.Series) -> str:
    sim = tuple(r[c] for c in PAPER_GAINS)
    pap = tuple(r[f"paper_{c}"] for c in PAPER_GAINS)
    if any(pd.isna(v) for v in sim):
        return _gains_text(pap) + " (paper)"
    return _gains_text(sim) if _same_gains(sim, pap) else f"{_gains_text(sim)} [paper {_gains_text(pap)}]"


def _problems_cell(r: pd.Series) -> str:
    parts = [f"{int(r[k])} {k}" for k in ("aborted", "errors", "broken") if not pd.isna(r[k]) and int(r[k])]
    return ", ".join(parts)


def _reading_cell(key: object, role: object, used: bool = True) -> str:
    if key is None or (isinstance(key, float) and pd.isna(key)):
        return ""
    who = "alternative, not used by the findings"
    if used:
        who = "primary" if role == "primary" else "only reading"
    return f"{reading_text(str(key))} ({who})"


def display_table(table: pd.DataFrame, readings: pd.DataFrame | None = None) -> pd.DataFrame:
    """Table I as strings in the paper's layout: object, method, thumb speed, slamming speed (m/s) of the sim
    and of the paper, P-gains (finger, thumb) initial -> final, attack angle (deg) of the sim and of the paper,
    successes/trials of the sim and of the paper with Wilson 95 % intervals (%), and the aborted / error /
    broken trials where the run has any.

    With ``readings`` (:func:`readings_table`) holding declared readings, a ``reading`` column names the one
    filling each such row, and every alternative reading gets its own line right below its paper row, beside
    the same paper numbers."""
    t = table
    disp = _display_rows(t)
    if readings is None or not len(readings):
        return disp
    declared = set(readings["row"])
    disp.insert(3, "reading", [_reading_cell(r["reading"], r["reading_role"]) if i + 1 in declared else ""
                               for i, r in t.iterrows()])
    out = []
    for (i, _), (_, line) in zip(t.iterrows(), disp.iterrows(), strict=True):
        out.append(line)
        for _, alt in readings[(readings["row"] == i + 1) & ~readings["used_for_findings"]].iterrows():
            extra = line.copy()
            extra["reading"] = _reading_cell(alt["reading"], alt["role"], used=False)
            for col in ("slam m/s sim", "slam m/s paper", "psi deg sim", "psi deg paper"):
                extra[col] = ""
            extra["success sim [95% CI]"] = _rate_cell(alt["successes"], alt["trials"], alt["ci_low_pct"],
                                                       alt["ci_high_pct"])
            if "not success" in extra.index:
                extra["not success"] = _problems_cell(alt)
            out.append(extra)
    return pd.DataFrame(out).reset_index(drop=True)


def _display_rows(t: pd.DataFrame) -> pd.DataFrame:
    disp = pd.DataFrame({
        "object": [OBJECT_NAMES.get(o, o) for o in t["object"]],
        "method": [METHOD_NAMES.get(m, m) for m in t["method"]],
        "thumb": [s or "" for s in t["thumb_speed"]],
        "slam m/s sim": [_f(a, ".2f") for a in t["slamming_speed_m_s"]],
        "slam m/s paper": [f"{b:.2f}" for b in t["paper_slamming_speed_m_s"]],
        "P-gains (f, t) initial -> final": [_gains_cell(r) for _, r in t.iterrows()],
        "psi deg sim": ["N/A" if pd.isna(b) else _f(a, ".1f")
                        for a, b in zip(t["attack_angle_deg"], t["paper_attack_angle_deg"], strict=True)],
        "psi deg paper": ["N/A" if pd.isna(b) else f"{b:.0f}" for b in t["paper_attack_angle_deg"]],
        "success sim [95% CI]": [_rate_cell(r["successes"], r["trials"], r["ci_low_pct"], r["ci_high_pct"])
                                 for _, r in t.iterrows()],
        "success paper [95% CI]": [_rate_cell(r["paper_successes"], r["paper_trials"], r["paper_ci_low_pct"],
                                              r["paper_ci_high_pct"]) for _, r in t.iterrows()],
    })
    problems = [_problems_cell(r) for _, r in t.iterrows()]
    if any(problems):
        disp["not success"] = problems
    return disp


def display_readings(readings: pd.DataFrame) -> pd.DataFrame:
    """The declared readings beside their one paper row: row, reading, role, whether the findings use it,
    sim successes [Wilson 95 %], broken, the paper's row, and the sim against the row the paper compares it with
    (two-sided Fisher p)."""
    r = readings
    return pd.DataFrame({
        "row": [f"{int(i)} {lab}" for i, lab in zip(r["row"], r["label"], strict=True)],
        "reading": list(r["reading_text"]),
        "role": [x or "-" for x in r["role"]],
        "findings": ["used" if u else "not used" for u in r["used_for_findings"]],
        "success sim [95% CI]": [_rate_cell(a, n, lo, hi) for a, n, lo, hi in
                                 zip(r["successes"], r["trials"], r["ci_low_pct"], r["ci_high_pct"], strict=True)],
        "broken": [str(int(b)) for b in r["broken"]],
        "paper": [f"{int(a)}/{int(n)}" for a, n in zip(r["paper_successes"], r["paper_trials"], strict=True)],
        "vs row (sim)": ["-" if pd.isna(v) else f"{int(v)}: {int(a)}/{int(n)}, p {format_p(p)}"
                         for v, a, n, p in zip(r["versus_row"], r["versus_successes"], r["versus_trials"],
                                               r["versus_p"], strict=True)],
    })


def display_comparisons(comp: pd.DataFrame) -> pd.DataFrame:
    """The comparisons as strings: groups, sim and paper counts, two-sided Fisher p (``*`` < 0.05, ``**`` < 0.01)."""
    return pd.DataFrame({
        "object": [OBJECT_NAMES.get(o, o) for o in comp["object"]],
        "a vs b": [f"{a} vs {b}" for a, b in zip(comp["group_a"], comp["group_b"], strict=True)],
        "sim a": [f"{s}/{n}" for s, n in zip(comp["sim_a_successes"], comp["sim_a_trials"], strict=True)],
        "sim b": [f"{s}/{n}" for s, n in zip(comp["sim_b_successes"], comp["sim_b_trials"], strict=True)],
        "p sim": [format_p(p) for p in comp["sim_p"]],
        "paper a": [f"{s}/{n}" for s, n in zip(comp["paper_a_successes"], comp["paper_a_trials"], strict=True)],
        "paper b": [f"{s}/{n}" for s, n in zip(comp["paper_b_successes"], comp["paper_b_trials"], strict=True)],
        "p paper": [format_p(p) for p in comp["paper_p"]],
    })


def display_interaction(table: pd.DataFrame) -> pd.DataFrame:
    """Interaction duration (lift start - collision, s) per scoop row: trials that reached the lift, their
    median and max, and the successful ones under 0.3 s."""
    labels = row_labels()
    keep = [i for i in range(len(table)) if table.iloc[i]["method"] != "direct_pinch"]
    t = table.iloc[keep]
    return pd.DataFrame({
        "row": [labels[i] for i in keep],
        "n lifted": [str(int(n)) for n in t["interaction_n"]],
        "median s": [_f(v, ".3f") for v in t["interaction_median_s"]],
        "max s": [_f(v, ".3f") for v in t["interaction_max_s"]],
        f"successes < {INTERACTION_LIMIT_S:g} s": [
            f"{int(u)}/{int(n)}" if int(n) else "-"
            for u, n in zip(t["interaction_success_under_n"], t["interaction_success_n"], strict=True)],
    })


LATEX_HEADERS = {
    "slam m/s sim": r"slam (m/s) sim",
    "slam m/s paper": r"slam (m/s) paper",
    "P-gains (f, t) initial -> final": r"P-gains (f, t) initial $\to$ final",
    "psi deg sim": r"$\psi$ ($^\circ$) sim",
    "psi deg paper": r"$\psi$ ($^\circ$) paper",
    "success sim [95% CI]": r"success sim [95\% CI]",
    "success paper [95% CI]": r"success paper [95\% CI]",
    "p sim": r"$p$ sim",
    "p paper": r"$p$ paper",
}


# ---------------------------------------------------------------------------------------------------- report
def _title(d: pd.DataFrame, run_name: str | None) -> str:
    protos = sorted({str(p) for p in d["protocol_name"].dropna()}) if "protocol_name" in d.columns else []
    label = " / ".join(x for x in [run_name or d.attrs.get("run_name") or "", ", ".join(protos)] if x)
    c = counts(d)
    return (f"Paper A (high-speed scooping with a direct-drive hand) - {label or 'unnamed run'}: {len(d)} trials "
            f"({c.successes} success, {c.n - c.successes} failure, {int(d['is_aborted'].sum())} aborted, "
            f"{c.errors - int(d['is_aborted'].sum())} error; {int(d['broken'].sum())} with the object broken)")


NOTE_DEFINITIONS = (
    "Success = held between the digits, off the table and unbroken 0.2 s after the lift; successes/trials, "
    "trials = successes + failures (aborted / error trials apart). Slamming speed: sim mean |TCP z speed| at the "
    "collision detection; psi: sim mean thumb attack angle there; Wilson 95 % intervals in %.")


def _short_notes(d: pd.DataFrame, table: pd.DataFrame) -> list[str]:
    """The notes the terminal's short report shows too: rows without trials, trials in no row, alternative
    readings, the rig's control loop."""
    lines = []
    empty = [lab for lab, n in zip(row_labels(), table["trials"], strict=True) if not int(n)]
    if empty:
        lines.append(f"Rows without valid trials in this run: {'; '.join(empty)}.")
    rest = not_in_table(d)
    outside = int(((d["table_row"] < 0) & (d["variant_of"] < 0)).sum())
    lines.append("Trials not in Table I: " + ("none." if not rest else f"{outside}"))
    lines += [f"  {x}" for x in rest]
    alt = int((d["variant_of"] >= 0).sum())
    if alt:
        lines.append(f"Alternative readings: {alt} trials, shown beside their paper row (the protocol's "
                     "fragile_reading_role), in no comparison or finding.")
    if "loop_hz_mean" in d.columns and d["loop_hz_mean"].notna().any():  # trials of a real-time (rig) plant
        hz = pd.to_numeric(d["loop_hz_mean"], errors="coerce").dropna()
        p99 = pd.to_numeric(d["loop_dt_p99_s"], errors="coerce").dropna()
        late = pd.to_numeric(d["loop_late_max_s"], errors="coerce").dropna()
        lines.append(f"Rig control loop over {len(hz)} trials: {hz.mean():.0f} Hz mean (min {hz.min():.0f}), period "
                     f"p99 {1e3 * p99.max():.2f} ms, worst lateness {1e3 * late.max():.1f} ms.")
    return lines


def _notes(d: pd.DataFrame, table: pd.DataFrame, model: str = "", calibration: str = "") -> str:
    lines = [NOTE_DEFINITIONS, *_short_notes(d, table), model, calibration, constants_line(d)]
    return "\n".join(x for x in lines if x)


READINGS_HEAD = ("Declared readings of a Table I row beside the paper's one row (the fragile objects' low gains: "
                 "\"lowering both the P-gains and D-gains\"); the findings use the protocol's primary only")


def _sections(table: pd.DataFrame, readings: pd.DataFrame | None = None) -> list[tuple[str, pd.DataFrame]]:
    """The displayed tables, with only the Table I rows the run has trials in (all 13 for a full run; the
    notes name the others) and the comparisons touching one of them; the CSV keeps all 13 rows. With declared
    readings, Table I shows each alternative below its row and a section lists them all."""
    readings = readings if readings is not None and len(readings) else None
    has = ((table["trials"] + table["aborted"] + table["errors"]) > 0).to_numpy()
    if readings is not None:
        has[readings["row"].to_numpy() - 1] = True
    comp = comparisons(table)
    comp = comp[has[comp["paper_row_a"] - 1] | has[comp["paper_row_b"] - 1]]
    inter = display_interaction(table)
    inter = inter[inter["row"].isin([lab for lab, h in zip(row_labels(), has, strict=True) if h])]
    extra = [] if readings is None else [(READINGS_HEAD, display_readings(readings))]
    return [
        ("Table I", display_table(table[has], readings)),
        *extra,
        ("Paired comparisons (two-sided Fisher exact test; a = the paper's better group)",
         display_comparisons(comp)),
        (f"Interaction duration: collision -> pinch grasp (object between the digits, off the table); paper < "
         f"{INTERACTION_LIMIT_S:g} s",
         inter),
    ]


def _align(disp: pd.DataFrame) -> str:
    left = ("object", "method", "thumb", "row", "a vs b", "reading", "role", "findings")
    return "".join("l" if c in left else "r" for c in disp.columns)


def _markdown(title: str, notes: str, sections, found) -> str:
    parts = [f"# {title}"]
    for i, (head, disp) in enumerate(sections):
        parts += [f"## {head}", render.render_markdown(disp, align=_align(disp))]
        if i == 0:
            parts.append(notes.replace("\n  ", "\n- "))
    return "\n\n".join(parts + ["## Findings", render.render_findings(found, "md")])


def _latex(title: str, notes: str, sections, found) -> str:
    out = [f"% {title}"]
    for i, (head, disp) in enumerate(sections):
        heads = [LATEX_HEADERS.get(c, render.latex_escape(c)) for c in disp.columns]
        caption = f"{title}. {notes}" if i == 0 else head
        tab = render.render_latex(disp, align=_align(disp), headers=heads, caption=caption,
                                  label=f"tab:scooping{i + 1}")
        out.append(tab.replace("-$>$", r"$\to$"))  # the escaped "->" of the gains and the caption
    return "\n\n".join(out + [render.render_findings(found, "latex")])


def _text(title: str, notes: str, sections, found) -> str:
    parts = [title]
    for i, (head, disp) in enumerate(sections):
        parts += ["", head, render.render_text(disp, align=_align(disp))]
        if i == 0:
            parts.append(notes)
    return "\n".join(parts + ["", "Findings", render.render_findings(found, "table")])


def _write(out_dir: Path, trials: pd.DataFrame, table: pd.DataFrame, md: str, tex: str, title: str, found,
           readings: pd.DataFrame, constants: pd.DataFrame) -> None:
    from scooplab.report.figure_cache import cached

    from .scooping_figures import figures, representative_trial

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "table1.csv").write_text(render.render_csv(table), encoding="utf-8")
    (out / "comparisons.csv").write_text(render.render_csv(comparisons(table)), encoding="utf-8")
    (out / "readings.csv").write_text(render.render_csv(readings), encoding="utf-8")
    (out / "constants.csv").write_text(render.render_csv(constants), encoding="utf-8")
    (out / "table1.md").write_text(md + "\n", encoding="utf-8")
    (out / "table1.tex").write_text(tex + "\n", encoding="utf-8")
    (out / "findings.md").write_text(
        f"# Findings: {title}\n\n" + render.render_findings(found, "md", details=True) + "\n", encoding="utf-8")
    # the timeline reads a trial's channels: the candidate trial files' stamps are part of the figures' key
    cached(out, "scooping", (trials, table), lambda: figures(trials, table, out), code_of=figures,
           modules=("scooplab.robots.ddh", "scooplab.log.mcap_io"), files=representative_trial(trials))


FILES = [("table1.md", "Table I beside the paper, the paired comparisons, the interaction durations"),
         ("findings.md", "the findings with their criteria")]


def scooping_part(trials: pd.DataFrame, out_dir: Path | None, fmt: str = "table", *, run_name: str | None = None,
                  model: str | None = None) -> Part:
    """:func:`scooping_report` and the pieces of it the terminal's short report shows (`scooplab.report.parts`):
    the findings, the headline rates (`scooplab.report.headline.paper_rates`) and the short notes."""
    from scooplab.report.calibration import summary_line
    from scooplab.report.generic import model_line
    from scooplab.report.headline import paper_rates

    from .scooping_data import conditions_of as scooping_conditions_of

    if fmt not in render.FORMATS:
        raise ValueError(f"unknown format {fmt!r}; expected one of {render.FORMATS}")
    d = prepare(trials)
    table = _table(d)
    readings = readings_table(d, table)
    found = _findings(d, table)
    conditions = scooping_conditions_of(table)
    model = model_line(trials) if model is None else model
    title = _title(d, run_name)
    notes = _notes(d, table, model, summary_line("A", d, conditions))
    sections = _sections(table, readings)
    md, tex = _markdown(title, notes, sections, found), _latex(title, notes, sections, found)
    if out_dir is not None:
        _write(out_dir, trials, table, md, tex, title, found, readings, model_constants(d))
    if fmt == "csv":
        text = render.render_csv(table)
    else:
        text = {"md": md, "latex": tex}.get(fmt) or _text(title, notes, sections, found)
    rates_title, rates, match = paper_rates("A", d, conditions)
    heading = "Paper A (high-speed scooping with a direct-drive hand): " + title.split(": ", 1)[1]
    return Part(heading=heading, text=text, findings=found, rates_title=rates_title, rates=rates,
                rates_align="l" + "r" * (rates.shape[1] - 1) if rates is not None else None,
                lines=[x for x in [match, *_short_notes(d, table)] if x],
                files=FILES if out_dir is not None else [])


def scooping_report(trials: pd.DataFrame, out_dir: Path | None, fmt: str = "table", *,
                    run_name: str | None = None, model: str | None = None) -> str:
    """Paper A's report: title, Table I (sim vs paper), comparisons, interaction durations and findings.

    Args:
        trials: the runner's trial index.
        out_dir: when given, also writes ``table1.csv``, ``comparisons.csv``, ``readings.csv`` (the declared
            readings beside their paper rows), ``constants.csv`` (the model's constants by evidence),
            ``table1.md``, ``table1.tex``, ``findings.md`` and the PNG figures there (created if needed).
        fmt: ``table`` (aligned text), ``md``, ``csv`` (Table I only, machine-readable) or ``latex``.
        run_name: name shown in the title.
        model: the model line(s) to state (default: from the trials' scene and calibration).

    Returns:
        The text to print.

    Raises:
        ValueError: on an unknown format.
    """
    return scooping_part(trials, out_dir, fmt, run_name=run_name, model=model).text
