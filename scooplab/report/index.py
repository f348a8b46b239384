"""The run index: one row per finished trial, read from the MCAP files' metadata alone.

This is what the report, notebooks and comparisons stand on. Bad files are named and skipped, never
counted and never fatal.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from scooplab.log.mcap_io import LogError, read_meta

META_COLUMNS = ("trial_id", "protocol_name", "paper", "scene", "controller", "rep", "seed", "outcome",
                "reason", "t_contact_s", "t_grasp_s", "t_hold_s", "wall_time_s", "sim_time_s", "n_ticks")


def trial_files(run_dir: Path) -> list[Path]:
    """The run's finished-trial files (final names only, not temporaries or quarantined files)."""
    return sorted((Path(run_dir) / "trials").glob("*.mcap"))


def load_index(run_dir: str | Path) -> tuple[pd.DataFrame, list[str]]:
    """(trials DataFrame, problems): every parameter of a trial is a column beside META_COLUMNS.

    Raises:
        FileNotFoundError: when `run_dir` has no trials/ folder.
    """
    run_dir = Path(run_dir)
    if not (run_dir / "trials").is_dir():
        raise FileNotFoundError(f"{run_dir}: not a run directory (no trials/ folder)")
    rows, problems = [], []
    for path in trial_files(run_dir):
        try:
            meta = read_meta(path)
        except LogError as e:
            problems.append(str(e))
            continue
        if "outcome" not in meta:
            problems.append(f"{path}: no outcome in its metadata; not counted")
            continue
        row = {k: meta.get(k) for k in META_COLUMNS}
        params = meta.get("params") or {}
        if isinstance(params, dict):
            for k, v in params.items():
                row.setdefault(k, v)
        row["path"] = str(path)
        rows.append(row)
    df = pd.DataFrame(rows)
    if df.empty:
        df = pd.DataFrame(columns=[*META_COLUMNS, "path"])
    if "lead_time_s" in df.columns:
        df.loc[df["controller"] != "predictive", "lead_time_s"] = float("nan")
    return df, problems


def load_trials(run_dir: str | Path) -> pd.DataFrame:
    """For notebooks: the run's trials as a DataFrame (problems are ignored here; see load_index)."""
    return load_index(run_dir)[0]
