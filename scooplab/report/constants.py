"""What the run's physical constants rest on: sourced, assumed or calibrated, as their declarations say.

The values come from the run's trial index (each trial's logged parameters); the class of each constant comes
from its `Param` declaration in the scene or controller that owns it (`scooplab.params.Param.evidence`), except
that an assumed constant the run's protocol fitted ([calibration], logged by each trial) is "calibrated" here. A
constant whose value differs between trials is shown as "varies" (a swept or noise-drawn parameter); one the
trials did not log (an older run) as "(not in the logs)".
"""

from __future__ import annotations

import pandas as pd

from scooplab.params import Param

__all__ = ["EVIDENCE_CLASSES", "evidence_line", "evidence_table"]

EVIDENCE_CLASSES = ("sourced", "assumed", "calibrated")


def _declarations(trials: pd.DataFrame) -> dict[str, Param]:
    """The declarations of the scenes and controllers the trials used (unknown names are skipped)."""
    from scooplab import controllers, sim

    out: dict[str, Param] = {}
    for scene in sorted(set(trials.get("scene", pd.Series(dtype=object)).dropna())):
        if scene in sim.SCENES:
            out.update(sim.scene_params(scene))
    for name in sorted(set(trials.get("controller", pd.Series(dtype=object)).dropna())):
        if name in controllers.REGISTRY:
            out.update(controllers.REGISTRY[name].PARAMS)
    return out


def _value(trials: pd.DataFrame, name: str) -> str:
    if name not in trials.columns:
        return "(not in the logs)"
    values = trials[name].dropna().unique()
    if len(values) != 1:
        return "varies" if len(values) else "(not in the logs)"
    v = values[0]
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def evidence_table(trials: pd.DataFrame) -> pd.DataFrame:
    """One row per classified constant: ``name``, ``evidence``, ``value`` (as the trials used it) and
    ``plausible`` (an assumed or calibrated constant's declared range, else "")."""
    from .calibration import run_calibration

    fitted = (run_calibration(trials)[0] or {}).get("values") or {}
    rows = []
    for name, p in sorted(_declarations(trials).items()):
        if p.evidence in EVIDENCE_CLASSES:
            rng = f"{p.plausible[0]:g}-{p.plausible[1]:g}" if p.plausible else ""
            evidence = "calibrated" if name in fitted and p.evidence == "assumed" else p.evidence
            rows.append({"name": name, "evidence": evidence, "value": _value(trials, name), "plausible": rng})
    return pd.DataFrame(rows, columns=["name", "evidence", "value", "plausible"])


def evidence_line(trials: pd.DataFrame) -> str:
    """One paragraph for a report's notes: the classified constants by class, with the values used and, for
    the assumed ones, their plausible ranges; and how many declared constants are not yet classified."""
    decl = _declarations(trials)
    if not decl:
        return ""
    table = evidence_table(trials)
    parts = []
    for cls in EVIDENCE_CLASSES:
        sel = table[table["evidence"] == cls]
        word = "searched" if cls == "calibrated" else "plausible"
        items = [f"{r.name} {r.value}" + (f" ({word} {r.plausible})" if r.plausible else "")
                 for r in sel.itertuples()]
        parts.append(f"{cls} {len(sel)}" + (f": {', '.join(items)}" if items else ""))
    rest = len(decl) - len(table)
    return f"Constants by evidence (their declarations' docs give the sources): {'; '.join(parts)}; " \
           f"{rest} other declared parameters not classified (settings, or constants not yet reviewed)."
