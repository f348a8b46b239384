"""The compact side-by-side (run vs paper) view of paper B's Table I, for text / Markdown / LaTeX."""

from __future__ import annotations

import pandas as pd

from .stats import format_p

__all__ = ["LATEX_HEADERS", "display_table"]


def _num(x: float, fmt: str) -> str:
    return "" if x is None or pd.isna(x) else format(float(x), fmt)


def _rate_ci(pct: float, lo: float, hi: float) -> str:
    if pd.isna(pct):
        return "-"
    return f"{pct:.1f} [{lo:.1f}, {hi:.1f}]"


def _n_pair(sim: object, paper: object) -> str:
    s = "-" if pd.isna(sim) else str(int(sim))
    return s if pd.isna(paper) else f"{s}/{int(paper)}"


def display_table(table: pd.DataFrame) -> pd.DataFrame:
    """The compact side-by-side view of :func:`table1` used by the text / Markdown / LaTeX formats.

    Columns: offset, speed, delay, ``n`` as sim/paper, success % as ``rate [Wilson 95 %]`` and the
    paper's rate, chi-square sim and paper, p with the paper's asterisks (``*`` < 0.05, ``**`` < 0.01)
    sim and paper, for a calibrated run whether the control / reactive cells were fitted or held out
    (``fit/held``), and the error trials of the row (control/reactive) when the run has any.

    Args:
        table: output of :func:`table1`.

    Returns:
        A DataFrame of strings.
    """
    t = table
    disp = pd.DataFrame(
        {
            "offset mm": [str(v) for v in t["offset_mm"]],
            "speed m/s": [f"{v:.4f}" for v in t["speed_m_s"]],
            "delay ms": [f"{int(v):+d}" if v else "0" for v in t["delay_ms"]],
            "ctrl n sim/pap": [
                _n_pair(a, b) for a, b in zip(t["control_n"], t["paper_control_n"], strict=True)
            ],
            "ctrl % sim [95% CI]": [
                _rate_ci(*v)
                for v in zip(
                    t["control_success_pct"], t["control_ci_low_pct"], t["control_ci_high_pct"], strict=True
                )
            ],
            "ctrl % pap": [_num(v, ".2f") for v in t["paper_control_success_pct"]],
            "reac n sim/pap": [
                _n_pair(a, b) for a, b in zip(t["reactive_n"], t["paper_reactive_n"], strict=True)
            ],
            "reac % sim [95% CI]": [
                _rate_ci(*v)
                for v in zip(
                    t["reactive_success_pct"],
                    t["reactive_ci_low_pct"],
                    t["reactive_ci_high_pct"],
                    strict=True,
                )
            ],
            "reac % pap": [_num(v, ".2f") for v in t["paper_reactive_success_pct"]],
            "chi2 sim": [_num(v, ".4g") if not pd.isna(v) else "NA" for v in t["chi2"]],
            "chi2 pap": [_num(v, ".4g") if not pd.isna(v) else "" for v in t["paper_chi2"]],
            "p sim": [format_p(v) for v in t["p_value"]],
            "p pap": ["" if pd.isna(v) else str(v) for v in t["paper_p_text"]],
        }
    )
    if "control_role" in t and (t["control_role"] != "").any():  # a calibrated run: which cells were fitted
        short = {"fit": "fit", "held out": "held", "": "-"}
        disp["role c/r"] = [f"{short[a]}/{short[b]}" for a, b in zip(t["control_role"], t["reactive_role"],
                                                                      strict=True)]
    ce, re_ = t["control_errors"], t["reactive_errors"]
    if int(ce.fillna(0).sum()) or int(re_.fillna(0).sum()):
        disp["err c/r"] = [
            f"{'-' if pd.isna(a) else int(a)}/{'-' if pd.isna(b) else int(b)}"
            for a, b in zip(ce, re_, strict=True)
        ]
    return disp


LATEX_HEADERS = {
    "offset mm": r"offset (mm)",
    "speed m/s": r"speed (m/s)",
    "delay ms": r"delay (ms)",
    "ctrl n sim/pap": r"ctrl $n$ sim/pap",
    "ctrl % sim [95% CI]": r"ctrl \% sim [95\% CI]",
    "ctrl % pap": r"ctrl \% pap",
    "reac n sim/pap": r"reac $n$ sim/pap",
    "reac % sim [95% CI]": r"reac \% sim [95\% CI]",
    "reac % pap": r"reac \% pap",
    "chi2 sim": r"$\chi^2$ sim",
    "chi2 pap": r"$\chi^2$ pap",
    "p sim": r"$p$ sim",
    "p pap": r"$p$ pap",
    "role c/r": r"role c/r",
    "err c/r": r"err c/r",
}
