"""The papers' published numbers, shipped as package data (``scooplab/report/data/*.csv``).

Parsed here: paper B's Table I (Lynch & McGinn, tactile sensing for grasping a rolling ball) and paper A's
Table I (high-speed scooping with a direct-drive hand).
"""

from __future__ import annotations

import functools
import io
import math
import re
from importlib import resources

import pandas as pd

__all__ = [
    "SCOOPING_TABLE1_COLUMNS",
    "TACTILE_TABLE1_COLUMNS",
    "parse_p_value",
    "read_data_text",
    "scooping_table1",
    "tactile_table1",
]

#: The columns of ``tactile_table1.csv``, in file order.
TACTILE_TABLE1_COLUMNS = (
    "offset_mm",
    "speed_m_s",
    "delay_ms",
    "lead_s",
    "control_n",
    "control_success_pct",
    "reactive_n",
    "reactive_success_pct",
    "chi2",
    "p_value",
)

_P_RE = re.compile(r"^\s*(<)?\s*([0-9]*\.?[0-9]+)\s*(\**)\s*$")


def read_data_text(name: str) -> str:
    """The text of one file in ``scooplab/report/data``.

    Args:
        name: file name, e.g. ``"tactile_table1.csv"``.

    Returns:
        The file's content (UTF-8).
    """
    return resources.files("scooplab").joinpath("report", "data", name).read_text(encoding="utf-8")


def parse_p_value(text: str) -> tuple[float, float, str]:
    """Split a printed p-value such as ``"<0.001**"``, ``"0.030*"`` or ``"NA"``.

    Args:
        text: the string as printed in the paper.

    Returns:
        ``(p, p_upper, stars)``: ``p`` is the value when it is printed as a number (NaN when it is only
        a bound like ``<0.001`` or ``NA``); ``p_upper`` is the number printed (the bound for ``<``
        values; NaN for ``NA``); ``stars`` the asterisks.

    Raises:
        ValueError: when the string is neither ``NA`` nor a (bounded) number.
    """
    s = str(text).strip()
    if s.upper() in {"NA", "NAN", ""}:
        return (math.nan, math.nan, "")
    m = _P_RE.match(s)
    if not m:
        raise ValueError(f"unparseable p-value {text!r}")
    bound, number, stars = m.groups()
    value = float(number)
    return (math.nan if bound else value, value, stars)


def tactile_table1() -> pd.DataFrame:
    """Paper B's Table I as published (a fresh copy on every call; the file is parsed once).

    Returns:
        See :func:`_tactile_table1_parsed`.
    """
    return _tactile_table1_parsed().copy()


@functools.lru_cache(maxsize=1)
def _tactile_table1_parsed() -> pd.DataFrame:
    """Paper B's Table I as published.

    Returns:
        One row per (offset, speed, delay), in the paper's order, with the CSV's columns
        ``offset_mm`` (int, printed rounded down), ``speed_m_s``, ``delay_ms`` (int: -133, 0, 133), ``lead_s``
        (the grasp's lead before contact it stands for: 0.04, 0.17, 0.30 s),
        ``control_n``, ``control_success_pct``, ``reactive_n``, ``reactive_success_pct`` (numbers),
        ``chi2`` (float, NaN where printed ``NA``), ``p_value`` (float where printed as a number; NaN
        for ``<0.001`` and ``NA``), plus ``p_upper`` (the printed number: the bound for ``<0.001``),
        ``p_text`` (the printed string, e.g. ``"<0.001**"``), ``control_successes`` and
        ``reactive_successes`` (``round(n * pct / 100)``, the counts the paper's test used).
    """
    raw = pd.read_csv(
        io.StringIO(read_data_text("tactile_table1.csv")),
        dtype={"p_value": str, "chi2": str},
        keep_default_na=False,
    )
    missing = set(TACTILE_TABLE1_COLUMNS) - set(raw.columns)
    if missing:
        raise ValueError(f"tactile_table1.csv lacks columns {sorted(missing)}")
    out = pd.DataFrame(
        {
            "offset_mm": raw["offset_mm"].astype("int64"),
            "speed_m_s": raw["speed_m_s"].astype(float),
            "delay_ms": raw["delay_ms"].astype("int64"),
            "lead_s": raw["lead_s"].astype(float),
            "control_n": raw["control_n"].astype("int64"),
            "control_success_pct": raw["control_success_pct"].astype(float),
            "reactive_n": raw["reactive_n"].astype("int64"),
            "reactive_success_pct": raw["reactive_success_pct"].astype(float),
            "chi2": pd.to_numeric(raw["chi2"].replace({"NA": None}), errors="raise").astype(float),
        }
    )
    from .tactile_data import TABLE_LEADS_S

    pairs = zip(out["lead_s"], out["delay_ms"], strict=True)
    wrong = [(lead, dl) for lead, dl in pairs if TABLE_LEADS_S.get(lead) != dl]
    if wrong:  # the file and the report's reading of "Delay" must agree
        raise ValueError(f"tactile_table1.csv: lead_s and delay_ms disagree with the reading in use: {wrong[:3]}")
    parsed = [parse_p_value(t) for t in raw["p_value"]]
    out["p_value"] = [p for p, _, _ in parsed]
    out["p_upper"] = [u for _, u, _ in parsed]
    out["p_text"] = raw["p_value"].astype(str).str.strip()
    for side in ("control", "reactive"):
        n = out[f"{side}_n"].to_numpy(dtype=float)
        pct = out[f"{side}_success_pct"].to_numpy(dtype=float)
        out[f"{side}_successes"] = [int(round(a * b / 100.0)) for a, b in zip(n, pct, strict=True)]
    return out


#: The columns of ``scooping_table1.csv`` (paper A), in file order.
SCOOPING_TABLE1_COLUMNS = (
    "object",
    "method",
    "thumb_speed",
    "slamming_speed_m_s",
    "pgain_finger_initial",
    "pgain_thumb_initial",
    "pgain_finger_final",
    "pgain_thumb_final",
    "attack_angle_deg",
    "successes",
    "trials",
)


def scooping_table1() -> pd.DataFrame:
    """Paper A's Table I as published (a fresh copy on every call; the file is parsed once).

    Returns:
        The 13 rows in the paper's order with the CSV's columns: ``object``, ``method`` (``direct_pinch``,
        ``scoop``, ``scoop_wall``) and ``thumb_speed`` (``low`` / ``high``, ``""`` where not given) as
        strings; ``slamming_speed_m_s`` (m/s), the four P-gains, ``attack_angle_deg`` (deg, NaN for the
        direct pinch's N/A) as floats; ``successes`` and ``trials`` as ints.
    """
    return _scooping_table1_parsed().copy()


@functools.lru_cache(maxsize=1)
def _scooping_table1_parsed() -> pd.DataFrame:
    raw = pd.read_csv(io.StringIO(read_data_text("scooping_table1.csv")), dtype=str, keep_default_na=False)
    missing = set(SCOOPING_TABLE1_COLUMNS) - set(raw.columns)
    if missing:
        raise ValueError(f"scooping_table1.csv lacks columns {sorted(missing)}")
    out = raw[list(SCOOPING_TABLE1_COLUMNS)].copy()
    for col in ("object", "method", "thumb_speed"):
        out[col] = out[col].str.strip()
    for col in SCOOPING_TABLE1_COLUMNS[3:9]:
        out[col] = pd.to_numeric(out[col].replace({"": None}), errors="raise").astype(float)
    for col in ("successes", "trials"):
        out[col] = out[col].astype("int64")
    return out
