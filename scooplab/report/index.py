"""The run index: one row per finished trial, read from the MCAP files' metadata alone.

This is what the report, notebooks and comparisons stand on. Bad files are named and skipped, never
counted and never fatal.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd

from scooplab.log.mcap_io import LogError, read_meta

META_COLUMNS = ("trial_id", "protocol_name", "paper", "scene", "controller", "rep", "seed", "outcome",
                "reason", "t_contact_s", "t_grasp_s", "t_hold_s", "wall_time_s", "sim_time_s", "n_ticks",
                "loop_hz_mean", "loop_dt_p99_s", "loop_late_max_s")


def trial_files(run_dir: Path) -> list[Path]:
    """The run's finished-trial files (final names only, not temporaries or quarantined files)."""
    return sorted((Path(run_dir) / "trials").glob("*.mcap"))


CACHE_NAME = ".index-cache.json"  # in RUN_DIR; a cache of rows keyed by file, never trusted blindly
CACHE_VERSION = 3  # 2: first_events columns; 3: loop timing columns


def _row(path: Path) -> dict:
    """The index row of one trial file. Raises LogError for an unreadable or outcome-less file."""
    meta = read_meta(path)
    if "outcome" not in meta:
        raise LogError(path, "no outcome in its metadata; not counted")
    row = {k: meta.get(k) for k in META_COLUMNS}
    params = meta.get("params") or {}
    if isinstance(params, dict):
        for k, v in params.items():
            row.setdefault(k, v)
    first = meta.get("first_events") or {}
    if isinstance(first, dict):  # {"collision_detected": {"t": 1.2, "tcp_vz": -0.44}} -> collision_detected.t, ...
        for kind, detail in first.items():
            if isinstance(detail, dict):
                for k, v in detail.items():
                    if isinstance(v, (int, float)) and not isinstance(v, bool):
                        row.setdefault(f"{kind}.{k}", v)
    return row


def _load_cache(run_dir: Path) -> dict:
    try:
        cache = json.loads((run_dir / CACHE_NAME).read_text())
        if cache.get("version") == CACHE_VERSION and isinstance(cache.get("files"), dict):
            return cache["files"]
    except (OSError, ValueError, AttributeError):
        pass
    return {}


def _save_cache(run_dir: Path, files: dict) -> None:
    tmp = run_dir / f"{CACHE_NAME}.tmp-{os.getpid()}"
    try:
        tmp.write_text(json.dumps({"version": CACHE_VERSION, "files": files}))
        os.replace(tmp, run_dir / CACHE_NAME)
    except OSError:  # a read-only run directory: the index is simply rebuilt next time
        tmp.unlink(missing_ok=True)


def load_index(run_dir: str | Path, *, use_cache: bool = True) -> tuple[pd.DataFrame, list[str]]:
    """(trials DataFrame, problems): every parameter of a trial is a column beside META_COLUMNS.

    Rows are cached in RUN_DIR/.index-cache.json keyed by file name, size and modification time: a file
    that changed, appeared or vanished is re-read or dropped, so the cache only ever saves re-reading
    unchanged files (15,600 metadata reads take 16-40 s; the cache check, one stat per file).

    Raises:
        FileNotFoundError: when `run_dir` has no trials/ folder.
    """
    run_dir = Path(run_dir)
    if not (run_dir / "trials").is_dir():
        raise FileNotFoundError(f"{run_dir}: not a run directory (no trials/ folder)")
    cached = _load_cache(run_dir) if use_cache else {}
    fresh: dict = {}
    rows, problems = [], []
    for path in trial_files(run_dir):
        try:
            st = path.stat()
        except OSError as e:
            problems.append(f"{path}: {e.strerror or e}")
            continue
        stamp = [st.st_size, st.st_mtime_ns]
        entry = cached.get(path.name)
        if entry is not None and entry.get("stamp") == stamp:
            row = entry["row"]
        else:
            try:
                row = _row(path)
            except LogError as e:
                problems.append(str(e))
                continue
        fresh[path.name] = {"stamp": stamp, "row": row}
        rows.append({**row, "path": str(path)})
    if use_cache and fresh != cached:
        _save_cache(run_dir, fresh)
    df = pd.DataFrame(rows)
    if df.empty:
        df = pd.DataFrame(columns=[*META_COLUMNS, "path"])
    if "lead_time_s" in df.columns:
        df.loc[df["controller"] != "predictive", "lead_time_s"] = float("nan")
    return df, problems


def load_trials(run_dir: str | Path) -> pd.DataFrame:
    """For notebooks: the run's trials as a DataFrame (problems are ignored here; see load_index)."""
    return load_index(run_dir)[0]
