"""Import source files into a run directory: one trial file per log, bad ones named and skipped.

    RUN_DIR/run.json              {"imported": {format, sources, ...}}: an import, not a protocol's run
    RUN_DIR/trials/<trial-id>.mcap one per imported log, written atomically (a run's trial format)

Each source is read whole (at most `MAX_BYTES`), handed to its format's reader, and written only if it reads
whole: a truncated, foreign or inconsistent file gets one line (`Outcome.problem`) and nothing is written for
it; the others go on. Importing the same file again rewrites the same trial (its id holds the file's hash).
"""

from __future__ import annotations

import fnmatch
import hashlib
import json
import os
import time
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scooplab import __version__
from scooplab.importing.trials import ImportProblem, Reader, imported_log
from scooplab.log.mcap_io import LogError
from scooplab.log.mcap_write import write_trial

MAX_BYTES = 512 * 1024 * 1024  # a log larger than this is refused, not read into memory


@dataclass
class Outcome:
    """One source's result: the trial file written, or the one-line problem (nothing written)."""

    source: Path
    trial: Path | None = None
    trial_id: str = ""
    problem: str = ""
    layout: str = ""
    sha256: str = ""
    duplicate_of: str = ""  # a source with the same bytes, imported once: its trial id


def formats() -> dict[str, str]:
    """Format name -> "module:reader": the core's and every installed experiment's (`importers`)."""
    from scooplab import registry

    return {"rosbag2": "scooplab.importing.rosbag2:read", **registry.importers()}


def reader(fmt: str) -> Reader:
    from scooplab import registry

    known = formats()
    if fmt not in known:
        raise ImportProblem(f"unknown format {fmt!r}: one of {', '.join(sorted(known))}")
    return registry.load_object(known[fmt])


def read_conditions(path: Path) -> list[tuple[str, dict[str, Any]]]:
    """A --conditions file: TOML with `[[source]]` tables, each `match = "GLOB"` (on the source's path or its
    --source label) and the keys to declare for the sources it matches, e.g.::

        [[source]]
        match = "*21c0f80*"
        object = "domino_block"
        outcome = "success"

    Raises ImportProblem (one line) for an unreadable or malformed file."""
    try:
        doc = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ImportProblem(f"{path}: not a readable TOML conditions file ({e})") from None
    entries = doc.get("source", [])
    unknown = set(doc) - {"source"}
    if unknown or not isinstance(entries, list) or not all(isinstance(t, dict) for t in entries):
        raise ImportProblem(f"{path}: expected only [[source]] tables (match = \"GLOB\" and the keys to declare)")
    out = []
    for i, t in enumerate(entries, 1):
        match = t.get("match")
        if not isinstance(match, str) or not match:
            raise ImportProblem(f"{path}: [[source]] number {i} has no match = \"GLOB\"")
        out.append((match, {k: v for k, v in t.items() if k != "match"}))
    return out


def declared_for(path: Path, label: str | None, sets: dict[str, Any],
                 conditions: list[tuple[str, dict[str, Any]]]) -> dict[str, Any]:
    """--set values, then every matching [[source]] table in order (a later one wins)."""
    out = dict(sets)
    for pattern, values in conditions:
        if fnmatch.fnmatch(str(path), pattern) or (label and fnmatch.fnmatch(label, pattern)):
            out.update(values)
    return out


def _manifest(run_dir: Path, fmt: str, outcomes: list[Outcome], labels: dict[Path, str]) -> None:
    path = run_dir / "run.json"
    try:
        old = json.loads(path.read_text()) if path.exists() else {}
    except (OSError, ValueError):
        old = {}
    entries = {e.get("trial_id"): e for e in (old.get("imported") or {}).get("sources", []) if isinstance(e, dict)}
    for o in outcomes:
        if o.trial is not None and not o.duplicate_of:
            entries[o.trial_id] = {"trial_id": o.trial_id, "format": fmt, "layout": o.layout, "sha256": o.sha256,
                                   "source_path": str(o.source), "source": labels.get(o.source, "")}
        elif o.duplicate_of and o.duplicate_of in entries:
            entries[o.duplicate_of].setdefault("same_bytes_as", []).append(labels.get(o.source) or str(o.source))
    manifest = {"protocol_name": old.get("protocol_name", run_dir.name), "scooplab_version": __version__,
                "created_utc": old.get("created_utc", time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())),
                "imported": {"sources": sorted(entries.values(), key=lambda e: e["trial_id"])}}
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(manifest, indent=2))
    os.replace(tmp, path)


def import_sources(fmt: str, sources: Iterable[Path], run_dir: Path, *, sets: dict[str, Any] | None = None,
                   conditions: list[tuple[str, dict[str, Any]]] = (), labels: dict[Path, str] | None = None,
                   on_each=None) -> list[Outcome]:
    """Import every source with format `fmt` into `run_dir`; returns one Outcome per source, in order.

    Raises ImportProblem only for what concerns every source (an unknown format, a run directory that holds a
    protocol's run); a bad source is its Outcome's problem."""
    read = reader(fmt)
    run_dir = Path(run_dir)
    manifest = run_dir / "run.json"
    if manifest.exists():
        try:
            old = json.loads(manifest.read_text())
        except (OSError, ValueError):
            old = None
        if not isinstance(old, dict) or "imported" not in old:
            raise ImportProblem(f"{run_dir} holds a run of a protocol, not imported logs: use a new -o RUN_DIR")
    (run_dir / "trials").mkdir(parents=True, exist_ok=True)
    labels = labels or {}
    seen = {}  # sha256 -> trial id: a file with the same bytes as one imported is that trial, not another
    try:
        for e in (json.loads(manifest.read_text()).get("imported") or {}).get("sources", []):
            if isinstance(e, dict) and e.get("sha256"):
                seen[e["sha256"]] = e["trial_id"]
    except (OSError, ValueError, AttributeError):
        pass
    outcomes = []
    for src in sources:
        src = Path(src)
        out = Outcome(source=src)
        try:
            if src.stat().st_size > MAX_BYTES:
                raise ImportProblem(f"larger than {MAX_BYTES >> 20} MiB")
            data = src.read_bytes()
            out.sha256 = hashlib.sha256(data).hexdigest()
            if out.sha256 in seen and not (run_dir / "trials").joinpath(f"{seen[out.sha256]}.mcap").exists():
                del seen[out.sha256]  # its trial file is gone: import it again
            if out.sha256 in seen:
                out.duplicate_of = out.trial_id = seen[out.sha256]
                outcomes.append(out)
                if on_each is not None:
                    on_each(out)
                continue
            declared = declared_for(src, labels.get(src), sets or {}, list(conditions))
            imp = read(data, src.name, declared)
            log = imported_log(imp, fmt=fmt, path=src, data=data, declared=declared, source=labels.get(src),
                               run_name=run_dir.name)
            out.trial_id, out.layout = log.trial_id, imp.layout
            from scooplab.runner.run_dir import trial_path

            out.trial = trial_path(run_dir, log.trial_id)
            write_trial(out.trial, log)
            seen[out.sha256] = log.trial_id
        except ImportProblem as e:
            out.problem, out.trial = f"{src}: {e}; nothing written for it", None
        except OSError as e:
            out.problem, out.trial = f"{src}: cannot read ({e.strerror or e}); nothing written for it", None
        except LogError as e:
            out.problem, out.trial = f"{src}: the trial could not be written ({e})", None
        except Exception as e:  # a reader's own slip on hostile input: still one line, and the others go on
            out.problem, out.trial = (f"{src}: not a {fmt} log this importer can read ({type(e).__name__}: {e}); "
                                      "nothing written for it"), None
        outcomes.append(out)
        if on_each is not None:
            on_each(out)
    _manifest(run_dir, fmt, outcomes, labels)
    return outcomes
