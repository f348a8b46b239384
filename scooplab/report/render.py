"""Formatting of report tables and findings: aligned plain text, Markdown, CSV and LaTeX (booktabs).

The table functions take a *display* DataFrame whose cells are already strings (what to show is the
paper report's business); :func:`render_csv` takes the numeric table itself. Findings are any objects
with ``claim``, ``statistic``, ``reproduced`` (True / False / None) and optionally ``detail``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, Protocol

import pandas as pd

__all__ = [
    "FORMATS",
    "latex_escape",
    "render_csv",
    "render_findings",
    "render_latex",
    "render_markdown",
    "render_table",
    "render_text",
    "status_label",
]

#: Output formats understood by :func:`render_table` and :func:`render_findings`.
FORMATS = ("table", "md", "csv", "latex")


class _FindingLike(Protocol):
    claim: str
    statistic: str
    reproduced: bool | None


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float) and math.isnan(value):
        return ""
    try:
        if pd.isna(value):
            return ""
    except (TypeError, ValueError):
        pass
    return str(value)


def _cells(df: pd.DataFrame) -> tuple[list[str], list[list[str]]]:
    header = [str(c) for c in df.columns]
    rows = [[_cell(v) for v in row] for row in df.itertuples(index=False, name=None)]
    return header, rows


def _aligns(n: int, align: str | None) -> str:
    if align is None:
        return "r" * n
    if len(align) != n or set(align) - {"l", "r", "c"}:
        raise ValueError(f"align must be {n} characters of l/r/c, got {align!r}")
    return align


def render_text(df: pd.DataFrame, *, align: str | None = None, sep: str = "  ") -> str:
    """An aligned plain-text table with a dashed rule under the header.

    Args:
        df: display DataFrame (cells converted with ``str``; NaN / None shown empty).
        align: one of ``l``, ``r``, ``c`` per column (default all right-aligned).
        sep: column separator.

    Returns:
        The table, lines joined by newlines, without a trailing newline.
    """
    header, rows = _cells(df)
    al = _aligns(len(header), align)
    widths = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(header)]

    def fmt(cells: Sequence[str]) -> str:
        out = []
        for c, w, a in zip(cells, widths, al, strict=True):
            out.append(c.ljust(w) if a == "l" else c.center(w) if a == "c" else c.rjust(w))
        return sep.join(out).rstrip()

    lines = [fmt(header), sep.join("-" * w for w in widths)]
    lines += [fmt(r) for r in rows]
    return "\n".join(lines)


def _md_escape(text: str, pipes: bool = True) -> str:
    text = text.replace("*", "\\*")  # the paper's significance stars, not emphasis
    return text.replace("|", "\\|") if pipes else text


def render_markdown(df: pd.DataFrame, *, align: str | None = None) -> str:
    """A GitHub-flavoured Markdown pipe table.

    Args:
        df: display DataFrame.
        align: one of ``l``, ``r``, ``c`` per column (default all right-aligned).

    Returns:
        The table without a trailing newline.
    """
    header, rows = _cells(df)
    al = _aligns(len(header), align)
    rule = {"l": ":---", "r": "---:", "c": ":---:"}
    lines = ["| " + " | ".join(_md_escape(h) for h in header) + " |"]
    lines.append("|" + "|".join(rule[a] for a in al) + "|")
    lines += ["| " + " | ".join(_md_escape(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def render_csv(df: pd.DataFrame) -> str:
    """Machine-readable CSV: header of column names, plain numbers, missing values empty.

    Args:
        df: the (numeric) table.

    Returns:
        CSV text with ``\\n`` line endings.
    """
    return df.to_csv(index=False, na_rep="", lineterminator="\n")


_LATEX_SPECIAL = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
    "<": r"$<$",
    ">": r"$>$",
}


def latex_escape(text: str) -> str:
    """Escape LaTeX's special characters in plain text (``<`` and ``>`` become math symbols).

    Args:
        text: plain text.

    Returns:
        Text safe inside a LaTeX tabular cell.
    """
    return "".join(_LATEX_SPECIAL.get(ch, ch) for ch in text)


def render_latex(
    df: pd.DataFrame,
    *,
    align: str | None = None,
    headers: Sequence[str] | None = None,
    caption: str | None = None,
    label: str | None = None,
) -> str:
    """A booktabs ``tabular`` (inside a ``table`` float when a caption is given).

    Args:
        df: display DataFrame; cells are escaped.
        align: one of ``l``, ``r``, ``c`` per column (default all right-aligned).
        headers: raw LaTeX header cells (not escaped), e.g. ``r"$\\chi^2$"``; default the escaped
            column names.
        caption: plain-text caption (escaped); wraps the tabular in a ``table`` environment.
        label: ``\\label`` for the float.

    Returns:
        LaTeX source needing ``\\usepackage{booktabs}``.
    """
    header, rows = _cells(df)
    al = _aligns(len(header), align)
    if headers is not None:
        if len(headers) != len(header):
            raise ValueError("headers must have one entry per column")
        head = list(headers)
    else:
        head = [latex_escape(h) for h in header]
    body = [r"\begin{tabular}{" + al + "}", r"\toprule", " & ".join(head) + r" \\", r"\midrule"]
    body += [" & ".join(latex_escape(c) for c in r) + r" \\" for r in rows]
    body += [r"\bottomrule", r"\end{tabular}"]
    if caption is None and label is None:
        return "\n".join(body)
    out = [r"\begin{table}[htbp]", r"\centering", r"\small"] + body
    if caption is not None:
        out.append(r"\caption{" + latex_escape(caption) + "}")
    if label is not None:
        out.append(r"\label{" + label + "}")
    out.append(r"\end{table}")
    return "\n".join(out)


def status_label(reproduced: bool | None) -> str:
    """``"reproduced"``, ``"NOT reproduced"`` or ``"not measured"``.

    Args:
        reproduced: the finding's verdict.

    Returns:
        The label.
    """
    if reproduced is None:
        return "not measured"
    return "reproduced" if reproduced else "NOT reproduced"


def render_findings(findings: Iterable[_FindingLike], fmt: str = "table", *, details: bool = False) -> str:
    """Findings as a list ``[status] claim — statistic``.

    Args:
        findings: objects with ``claim``, ``statistic``, ``reproduced`` (and ``detail``).
        fmt: ``table`` (plain text), ``md``, ``latex`` (itemize) or ``csv``.
        details: append each finding's ``detail`` (indented / as a sub-item).

    Returns:
        The list without a trailing newline (empty string for no findings, except CSV's header).

    Raises:
        ValueError: on an unknown format.
    """
    items = list(findings)
    if fmt == "csv":
        frame = pd.DataFrame(
            {
                "status": [status_label(f.reproduced) for f in items],
                "claim": [f.claim for f in items],
                "statistic": [f.statistic for f in items],
                "detail": [getattr(f, "detail", "") for f in items],
            }
        )
        return render_csv(frame).rstrip("\n")
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r}; expected one of {FORMATS}")
    lines: list[str] = []
    if fmt == "latex" and items:
        lines.append(r"\begin{itemize}")
    for f in items:
        label = status_label(f.reproduced)
        detail = getattr(f, "detail", "") if details else ""
        if fmt == "md":
            lines.append(f"- **[{label}]** {_md_escape(f.claim, False)} — {_md_escape(f.statistic, False)}")
            if detail:
                lines.append(f"  - {_md_escape(detail, False)}")
        elif fmt == "latex":
            lines.append(
                rf"\item \textbf{{[{label}]}} {latex_escape(f.claim)} --- {latex_escape(f.statistic)}"
            )
            if detail:
                lines.append(r"  \\ \emph{" + latex_escape(detail) + "}")
        else:
            lines.append(f"[{label}] {f.claim} — {f.statistic}")
            if detail:
                lines.append(f"    {detail}")
    if fmt == "latex" and items:
        lines.append(r"\end{itemize}")
    return "\n".join(lines)


def render_table(df: pd.DataFrame, fmt: str, *, align: str | None = None) -> str:
    """Dispatch to one of the table formats.

    Args:
        df: display DataFrame (for ``csv`` pass the numeric table).
        fmt: one of :data:`FORMATS`.
        align: column alignment for text / Markdown / LaTeX.

    Returns:
        The rendered table.

    Raises:
        ValueError: on an unknown format.
    """
    if fmt == "table":
        return render_text(df, align=align)
    if fmt == "md":
        return render_markdown(df, align=align)
    if fmt == "csv":
        return render_csv(df)
    if fmt == "latex":
        return render_latex(df, align=align)
    raise ValueError(f"unknown format {fmt!r}; expected one of {FORMATS}")


def write_outputs(out_dir: Path | str, csv: tuple[str, str], md: tuple[str, str], tex: tuple[str, str]) -> None:
    """Write a report's (file name, text) CSV, Markdown and LaTeX into `out_dir` (made if missing)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / csv[0]).write_text(csv[1], encoding="utf-8")
    (out / md[0]).write_text(md[1] + "\n", encoding="utf-8")
    (out / tex[0]).write_text(tex[1] + "\n", encoding="utf-8")


def pick_format(fmt: str, *, table: str, md: str, csv: str, latex: str) -> str:
    """The text of `fmt` among a report's renderings (one of FORMATS)."""
    return {"table": table, "md": md, "csv": csv, "latex": latex}[fmt]
