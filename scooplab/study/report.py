"""`scooplab report STUDY_DIR`: a study's evaluations, its best values, and for a calibration the fit and the
held-out rows reported apart.

Read from the study's Optuna storage (values, parameters, states) and the evaluations' own logs (a
calibration's rows are recomputed from each evaluation's trials, with the report's Table I code). Figures
with optuna.visualization.matplotlib: the optimisation history and the slice plot of each search.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import Any

import pandas as pd

from scooplab.report import render


class StudyReportError(Exception):
    """Not a study directory, or its storage cannot be read; one line."""


def is_study_dir(path: Path) -> bool:
    return (Path(path) / "study.json").is_file()


def _manifest(study_dir: Path) -> dict:
    try:
        return json.loads((Path(study_dir) / "study.json").read_text())
    except (OSError, ValueError) as e:
        raise StudyReportError(f"{study_dir}/study.json: unreadable ({e})") from None


def _load_studies(manifest: dict, storage_url: str | None):
    import optuna

    from scooplab.study.storage import open_storage

    url = storage_url or manifest.get("storage", "")
    if "***" in url:
        raise StudyReportError("the study's storage URL has a password that study.json does not keep: give it "
                               "with --storage URL")
    try:
        storage = open_storage(url)
        return [(g, optuna.load_study(study_name=name, storage=storage))
                for g, name in zip(manifest["groups"], manifest["studies"], strict=True)]
    except KeyError as e:
        raise StudyReportError(f"{url}: no study {e} in this storage (has the study started?)") from None
    except Exception as e:
        if type(e).__module__.startswith(("sqlalchemy", "optuna")):
            raise StudyReportError(f"the study's storage {url}: {type(e).__name__}: "
                                   f"{str(e).splitlines()[0][:200]}") from None
        raise


def evaluations_table(study, space: list[str]) -> pd.DataFrame:
    """One row per evaluation (a retried evaluation once, its last attempt): number, state, the values, the
    objective, the trials it ran, its wall time and directory."""
    from scooplab.study.storage import root_number

    last: dict[int, Any] = {}
    for t in study.get_trials(deepcopy=False):
        last[root_number(t)] = t
    rows = []
    for number, t in sorted(last.items()):
        state = "infeasible" if "infeasible" in t.user_attrs else t.state.name.lower()
        row = {"evaluation": number, "state": state}
        row.update({k: t.params.get(k, math.nan) for k in space})
        value = t.value if t.value is not None else (
            t.intermediate_values[max(t.intermediate_values)] if t.intermediate_values else math.nan)
        row["objective"] = value
        row["trials"] = t.user_attrs.get("trials", math.nan)
        row["successes"] = t.user_attrs.get("successes", math.nan)
        row["wall_time_s"] = t.user_attrs.get("wall_time_s", math.nan)
        row["eval_dir"] = t.user_attrs.get("eval_dir", "")
        rows.append(row)
    return pd.DataFrame(rows)


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


def _display(table: pd.DataFrame, kind: str) -> pd.DataFrame:
    hidden = {"eval_dir"} | ({"successes"} if kind != "tune" else set())  # a calibration's are per row, below
    out = pd.DataFrame({c: [_fmt(v) for v in table[c]] for c in table.columns if c not in hidden})
    if kind == "tune" and len(table):
        out["objective"] = [_fmt(v) if not isinstance(v, float) or math.isnan(v) else f"{100 * v:.1f} %"
                            for v in table["objective"]]
    out["wall_time_s"] = [_fmt(v, 3) for v in table["wall_time_s"]]
    return out


def _importances(study, space: list[str]) -> dict[str, float] | str:
    import optuna

    complete = [t for t in study.get_trials(deepcopy=False) if t.state.name == "COMPLETE"]
    if len(space) < 2:
        return "one searched parameter: importance 1"
    if len(complete) < 4:
        return f"{len(complete)} finished evaluations: too few for importances"
    finite = [t for t in complete if t.value is not None and math.isfinite(t.value)]
    if len({t.value for t in finite}) < 2:
        return "every finished evaluation has the same objective: importances undefined"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return optuna.importance.get_param_importances(study)
        except (ValueError, RuntimeError) as e:
            return f"not computed ({e})"


def _figures(study, out_dir: Path, stem: str, space: list[str], title: str, ylabel: str) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import optuna.visualization.matplotlib as ovm
    from matplotlib.ticker import MaxNLocator

    paths = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # optuna.visualization.matplotlib is experimental
        for name, plot in (("history", ovm.plot_optimization_history), ("slice", ovm.plot_slice)):
            try:
                ax = plot(study, params=space) if name == "slice" else plot(study)
            except (ValueError, RuntimeError):
                continue
            axes = list(ax.flat) if hasattr(ax, "flat") else [ax]
            for a in axes:
                a.set_ylabel("")
                a.set_title("")
            axes[0].set_ylabel(ylabel)
            fig = axes[0].figure
            fig.suptitle(f"{title}: {'optimisation history' if name == 'history' else 'objective against each value'}")
            if name == "history":
                axes[0].set_xlabel("evaluation")
                axes[0].xaxis.set_major_locator(MaxNLocator(integer=True))
            if name == "history" or len(space) == 1:  # optuna places a multi-panel slice plot's colour bar
                fig.set_size_inches(7.0, 4.0)           # itself: resizing would lay the panels over it
                fig.tight_layout()
            path = out_dir / f"{stem}{name}.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            paths.append(path)
    return paths


def calibration_rows(manifest: dict, study_dir: Path, eval_dir: str) -> pd.DataFrame:
    """The best evaluation's Table I rows beside the reference, each marked fit or held out (from its logs)."""
    from scooplab.report.index import load_index
    from scooplab.study.objective import compare_rows
    from scooplab.study.reference import reference_rows, rows_of_trials
    from scooplab.study.spec import Reference

    paper = manifest["paper"]
    ref_spec = Reference(manifest["reference"]["source"], tuple(manifest["reference"]["fit"]))
    trials, _ = load_index(Path(study_dir) / eval_dir)
    sim = rows_of_trials(paper, trials)
    ref = reference_rows(paper, ref_spec.source)
    rows = compare_rows(paper, sim, ref, ref_spec)
    return pd.DataFrame([r for r in rows if r["sim_n"] or r["fit"]])


def trace_section(traces: dict, eval_dir: Path, out_dir: Path | None, stem: str) -> tuple[list, list, list[str]]:
    """The best evaluation against the logs: fit and held-out trace errors apart, per log and channel; with
    `out_dir` also trace_errors.csv and the traces' figures (each log a line, the evaluation's median and band)."""
    from scooplab.study.trace_reference import TraceReference, logs, summary
    from scooplab.traces.compare import load_run
    from scooplab.traces.figures import plot_groups
    from scooplab.traces.series import spec_for

    ref = TraceReference(run=traces["run"], channels=tuple(traces["channels"].items()), fit=tuple(traces["fit"]),
                         window=tuple(traces["window"]), align=traces["align"],
                         ignore=tuple((i["source"], tuple(i["series"])) for i in traces.get("ignore", [])))
    fit, held = logs(ref)
    rows, lines = summary(ref, fit, held, eval_dir)
    table = pd.DataFrame(rows)
    disp = pd.DataFrame({"role": table["role"], "log": [t.split("@")[-1] for t in table["trial"]],
                         "channel": table["channel"],
                         "RMS error": [f"{e:.3g} {u}" for e, u in zip(table["rms_error"], table["unit"], strict=True)],
                         "spread": [f"{s:g}" for s in table["spread"]],
                         "error / spread": [f"{v:.2f}" for v in table["scaled"]]})
    for role in ("fit", "held out"):
        part = table[table["role"] == role]
        for ch in dict.fromkeys(part["channel"]):
            one = part[part["channel"] == ch]
            lines.append(f"{role} {ch}: median RMS error {one['rms_error'].median():.3g} {one['unit'].iloc[0]} over "
                         f"{len(one)} log(s)")
    md = ["### The best evaluation against the logs", render.render_markdown(disp)]
    txt = ["", "The best evaluation against the logs", render.render_text(disp)]
    if out_dir is not None:
        (out_dir / f"{stem}trace_errors.csv").write_text(render.render_csv(table), encoding="utf-8")
        runs = [load_run(Path(ref.run), ref.align, ref.window), load_run(eval_dir, ref.align, ref.window)]
        groups = spec_for(str(fit[0].meta.get("scene", ""))).GROUPS
        for p in plot_groups(runs, groups, out_dir, ref.align, ref.window):
            md.append(f"![{p.stem}]({p.name})")
    return md, txt, lines


def _calibration_summary(rows: pd.DataFrame) -> list[str]:
    lines = []
    for fit, name in ((True, "fit rows"), (False, "held-out rows")):
        part = rows[rows["fit"] == fit]
        ran = part[part["sim_n"] > 0]
        if not len(part):
            lines.append(f"{name}: none run in this evaluation")
            continue
        dev = ran["g"].sum()
        within = int(ran["within_15pp"].fillna(False).astype(bool).sum())
        missing = len(part) - len(ran)
        lines.append(f"{name}: {len(ran)} with trials, deviance {dev:.2f} (summed G), {within} of {len(ran)} "
                     f"within 15 percentage points of the reference" + (f"; {missing} without trials" if missing
                                                                        else ""))
    return lines


def _rows_display(rows: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    def rate(s, n):
        return "-" if not n else f"{int(s)}/{int(n)} {100 * s / n:.1f}%"

    out = {k: [_fmt(v) for v in rows[k]] for k in keys}
    out["role"] = ["fit" if f else "held out" for f in rows["fit"]]
    out["simulation"] = [rate(s, n) for s, n in zip(rows["sim_successes"], rows["sim_n"], strict=True)]
    out["reference"] = [rate(s, n) for s, n in zip(rows["ref_successes"], rows["ref_n"], strict=True)]
    out["G"] = [_fmt(v, 3) for v in rows["g"]]
    out["within 15 pp"] = ["-" if w is None or (isinstance(w, float) and math.isnan(w)) else ("yes" if w else "no")
                           for w in rows["within_15pp"]]
    return pd.DataFrame(out)


def build(study_dir: Path, fmt: str = "table", out_dir: Path | None = None, storage: str | None = None) -> str:
    """The study report as text in `fmt`; with `out_dir`, also its files (evaluations.csv, report.md,
    report.tex, PNG figures, and for a calibration calibration.csv)."""
    from scooplab.study.engine import group_label

    study_dir = Path(study_dir)
    manifest = _manifest(study_dir)
    studies = _load_studies(manifest, storage)
    kind, space = manifest["kind"], manifest["space"]
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
    traces = ((manifest.get("reference") or {}).get("traces")) if kind == "calibrate" else None
    objective = ("success rate over the selected conditions (maximised; broken, aborted and error trials count "
                 "as failures)" if kind == "tune" else
                 "the summed squared trace error over the declared spreads, fit logs only (minimised)" if traces else
                 "binomial deviance, the summed G statistic of each fit row's 2x2 table (minimised)")
    head = [f"Study {manifest['study']} ({kind}): {objective}.",
            f"Base protocol {_shown_path(manifest['base_protocol'])}; searched: {', '.join(space)}; repetitions per "
            f"condition and evaluation: {manifest['rungs'][-1] or 'the protocol’s'}"
            f"{' (rungs ' + str(manifest['rungs']) + ')' if len(manifest['rungs']) > 1 else ''}; "
            f"budget {manifest['budget']}{' per ' + manifest['split'] + ' value' if manifest.get('split') else ''}."]
    if traces:
        head.append(f"Reference: the imported logs of {_shown_path(traces['run'])}; fit logs {traces['fit']}; "
                    f"channels (spread) {traces['channels']}; window {traces['window']} s around {traces['align']}; "
                    "every other log is held out (never in the objective, the sampler or the pruner).")
    elif kind == "calibrate":
        ref = manifest["reference"]
        head.append(f"Reference: {ref['source']}; fit rows {ref['fit']}; every other row is held out (never in "
                    "the objective, the sampler or the pruner). A held-out claim rests on `scooplab run "
                    "best.toml`, not on these evaluations.")
    sections_md, sections_txt, sections_tex, csv_parts = [], [], [], []
    for group, study in studies:
        label = group_label(manifest.get("split"), group)
        stem = f"{label.replace('=', '_')}_" if label else ""
        table = evaluations_table(study, space)
        title = f"Search {label}" if label else "Evaluations"
        md, txt, tex = [f"## {title}"], [title], []
        if table.empty:
            msg = "no evaluation yet"
            md.append(msg), txt.append(msg)
            sections_md.append("\n\n".join(md)), sections_txt.append("\n".join(txt))
            continue
        csv_parts.append(table.assign(group=label))
        disp = _display(table, kind)
        md.append(render.render_markdown(disp))
        txt.append(render.render_text(disp))
        tex.append(render.render_latex(disp, headers=[render.latex_escape(c) for c in disp.columns],
                                       caption=render.latex_escape(f"{manifest['study']} {label}: evaluations"),
                                       label=f"tab:study-{manifest['study']}-{stem}evals".replace("_", "-")))
        done = table[table["state"] == "complete"].copy()
        lines = []
        if len(done):
            asc = kind != "tune"
            ranked = done.sort_values("objective", ascending=asc, kind="stable")
            best = ranked.iloc[0]
            shown = (lambda v: f"{100 * v:.1f} %") if kind == "tune" else (lambda v: f"{v:.2f}")
            lines.append(f"best: evaluation {int(best['evaluation'])}, objective {shown(best['objective'])}: "
                         + ", ".join(f"{k} = {_fmt(best[k])}" for k in space))
            for _, r in ranked.iloc[1:4].iterrows():
                lines.append(f"next: evaluation {int(r['evaluation'])}, objective {shown(r['objective'])}: "
                             + ", ".join(f"{k} = {_fmt(r[k])}" for k in space))
            imp = _importances(study, space)
            lines.append("parameter importances (Optuna, fANOVA): " + (
                imp if isinstance(imp, str) else ", ".join(f"{k} {v:.2f}" for k, v in imp.items())))
            n_states = table["state"].value_counts().to_dict()
            lines.append("evaluations: " + ", ".join(f"{v} {k}" for k, v in n_states.items())
                         + f"; wall time {table['wall_time_s'].sum():.0f} s in all, "
                         f"{table['wall_time_s'].median():.1f} s median")
            if traces:
                t_md, t_txt, t_lines = trace_section(traces, study_dir / str(best["eval_dir"]), out_dir, stem)
                md += t_md
                txt += t_txt
                lines += t_lines
            elif kind == "calibrate":
                rows = calibration_rows(manifest, study_dir, str(best["eval_dir"]))
                from scooplab.study.reference import key_columns

                keys = key_columns(manifest["paper"])
                rdisp = _rows_display(rows, keys)
                cal_lines = _calibration_summary(rows)
                md += ["### The best evaluation against the reference", render.render_markdown(rdisp)]
                txt += ["", "The best evaluation against the reference", render.render_text(rdisp)]
                tex.append(render.render_latex(rdisp, headers=[render.latex_escape(c) for c in rdisp.columns],
                                               caption=render.latex_escape(" ".join(cal_lines))))
                lines += cal_lines
                if out_dir is not None:
                    (out_dir / f"{stem}calibration.csv").write_text(render.render_csv(rows), encoding="utf-8")
        md.append("\n".join(f"- {x}" for x in lines))
        txt += [""] + lines
        if out_dir is not None:
            ylabel = "success rate" if kind == "tune" else "deviance (summed G, fit rows)"
            figs = _figures(study, out_dir, stem, space, f"{manifest['study']} {label}".strip(), ylabel)
            md += [f"![{p.stem}]({p.name})" for p in figs]
        sections_md.append("\n\n".join(md))
        sections_txt.append("\n".join(txt))
        sections_tex.append("\n".join(tex))
    closing = closing_results(study_dir, manifest, studies)
    if closing:
        lines = closing_lines(closing, manifest.get("split"), (manifest.get("closing") or {}).get("baseline"))
        sections_md.append("## Closing run\n\n" + lines[0] + "\n\n" + "\n".join(f"- {x.strip()}" for x in lines[1:]))
        sections_txt.append("\n".join(lines))
        sections_tex.append("% " + " ".join(x.strip() for x in lines))
    md_text = "\n\n".join([f"# Study {manifest['study']}", "\n".join(head), *sections_md])
    csv_text = render.render_csv(pd.concat(csv_parts, ignore_index=True)) if csv_parts else ""
    tex_text = f"% Study {manifest['study']}: " + " ".join(head) + "\n" + "\n\n".join(sections_tex)
    if out_dir is not None:
        render.write_outputs(out_dir, ("evaluations.csv", csv_text), ("report.md", md_text), ("report.tex", tex_text))
    return render.pick_format(fmt, table="\n\n".join(["\n".join(head), *sections_txt]), md=md_text, csv=csv_text,
                              latex=tex_text)


def _p(p: float) -> str:
    from scooplab.report.stats import format_p

    text = format_p(p)
    return f"p {text}" if text.startswith("<") else f"p = {text}"


def _shown_path(path: str) -> str:
    """A path relative to the working directory when it is under it (reports are pasted; machines differ)."""
    try:
        return str(Path(path).relative_to(Path.cwd()))
    except ValueError:
        return path


def closing_lines(results: list[dict], split: str | None, baseline: Any = None) -> list[str]:
    """The closing runs' comparison: per group and pooled, best against baseline, Fisher exact (two-sided)."""
    from scooplab.report.stats import fisher_p
    from scooplab.study.engine import group_label

    by_group: dict = {}
    for r in results:
        by_group.setdefault(repr(r["group"]), {})[r["arm"]] = r
    if isinstance(baseline, dict):
        baseline = ", ".join(f"{k} = {v!r}" for k, v in baseline.items())
    against = f" against the baseline ({baseline})" if baseline else ""
    lines = [f"Closing run: the best values{against}, each on fresh seeds; success over every trial, Fisher "
             "exact two-sided:"]
    tot = {"best": [0, 0], "baseline": [0, 0]}
    for arms in by_group.values():
        if set(arms) != {"best", "baseline"}:
            continue
        b, a = arms["best"], arms["baseline"]
        for arm, r in (("best", b), ("baseline", a)):
            tot[arm][0] += r["successes"]
            tot[arm][1] += r["trials"]
        p = fisher_p(b["successes"], b["trials"], a["successes"], a["trials"])
        label = group_label(split, b["group"]) or "all selected conditions"
        lines.append(f"  {label}: best {_rate(b['successes'], b['trials'])} against baseline "
                     f"{_rate(a['successes'], a['trials'])}, {_p(p)}")
    if len(by_group) > 1:
        (bs, bn), (as_, an) = tot["best"], tot["baseline"]
        lines.append(f"  pooled: best {_rate(bs, bn)} against baseline {_rate(as_, an)}, "
                     f"{_p(fisher_p(bs, bn, as_, an))}")
    return lines


def _rate(s: int, n: int) -> str:
    return f"{s}/{n} ({100 * s / n:.1f} %)" if n else "0/0"


def closing_results(study_dir: Path, manifest: dict, studies) -> list[dict]:
    """The closing runs found in STUDY_DIR/closing for each group's current best (from their logs)."""
    from scooplab.report.index import load_index
    from scooplab.study.engine import group_label
    from scooplab.study.objective import success_rate
    from scooplab.study.storage import best_of, root_number

    out = []
    for group, study in studies:
        label = group_label(manifest.get("split"), group)
        base = Path(study_dir) / "closing" / label
        best = best_of(study, manifest["direction"])
        if not base.is_dir() or best is None:
            continue
        for arm, run_dir in (("best", base / f"best-e{root_number(best):04d}"), ("baseline", base / "baseline")):
            if not (run_dir / "trials").is_dir():
                continue
            trials, _ = load_index(run_dir)
            value, detail = success_rate(trials)
            out.append({"group": group, "arm": arm, "run_dir": run_dir, **detail})
    return out
