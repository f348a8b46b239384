"""An imported log as a scooplab trial: what every format's reader returns, and the trial it becomes.

A reader turns one source file into an `Imported`: channels on the log's own clock (irregular samples kept,
integer ticks of `tick_s`), the events it can show (a collision detection, with the `source` it was read from),
the scene, controller and paper whose channel names it uses, and what the log itself says about the settings
(gains, speeds: `settings`, the trial's params as read from the log). `imported_log` adds the identity, the
declared conditions and the provenance, so the trial carries where it came from: the source path, its
SHA-256, the `--source` label (e.g. repository@commit:path), the format and the importer's version.

A field the log lacks is absent from the trial, never zero: channels hold only what was logged.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scooplab.log.provenance import provenance
from scooplab.log.trial_log import Channel, Event, TrialLog

IMPORTER_VERSION = 1  # bump when an importer's mapping changes what a trial holds

#: Declared keys that label the trial rather than describe its condition.
LABEL_KEYS = ("outcome", "reason", "paper")
OUTCOMES = ("success", "failure", "aborted", "unlabelled")


class ImportProblem(Exception):
    """A source that cannot be imported; `str(e)` is one line saying what was expected (the caller names the file)."""


@dataclass
class Imported:
    """What a format's reader makes of one source file.

    Attributes:
        layout: which of the format's layouts the file was (e.g. "columns+arm"), for the provenance.
        tick_s: seconds per tick of every channel (the log's clock resolution, e.g. 0.001 for ms stamps).
        channels: name -> Channel, ticks on that clock, `time_s = tick * tick_s`.
        events: in time order (kind "collision_detected" with detail "source": where it was read from).
        scene, controller, paper: whose channel names and report the trial uses ("" when none).
        criterion: the experiment's criterion of a labelled rig trial, under which the declared outcome stands.
        options: the declared keys that were the reader's options (e.g. rosbag2's `mapping`), kept apart from the
            trial's condition.
        settings: the trial's parameters as the log shows them (e.g. {"finger_prescoop_stiffness": 30.0}).
        notes: what the reader inferred and how, one line each (kept in the trial's metadata).
        start_unix_s: the log's absolute start time, when it has one.
    """

    layout: str
    tick_s: float
    channels: dict[str, Channel]
    events: list[Event] = field(default_factory=list)
    scene: str = ""
    controller: str = ""
    paper: str = ""
    settings: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    start_unix_s: float | None = None
    criterion: str = ""  # the rig's labelling criterion, if its experiment declares one
    options: tuple[str, ...] = ()  # declared keys the reader took as its own options (a mapping file), not conditions


#: A format's reader: (the file's bytes, its name, the declared conditions) -> Imported, or raise ImportProblem.
Reader = Callable[[bytes, str, dict[str, Any]], Imported]


def channel(fields, ticks, values, tick_s: float, declared=None) -> Channel:
    """A Channel on an imported clock. `declared`: a `scooplab.log.units.Fields` whose units and labels the
    named fields take (the rig's own declarations), so an imported field reads like the one the rig logs."""
    ticks = np.asarray(ticks, dtype=np.int64)
    values = np.asarray(values, dtype=np.float64).reshape(len(ticks), len(fields))
    units = labels = ()
    if declared is not None:
        by_name = dict(zip(declared, zip(declared.units, declared.labels, strict=True), strict=True))
        units = tuple(by_name.get(f, ("", ""))[0] for f in fields)
        labels = tuple(by_name.get(f, ("", ""))[1] for f in fields)
    return Channel(fields=tuple(fields), tick=ticks, time_s=ticks * tick_s, values=values, units=units,
                   labels=labels)


def check_clock(name: str, ticks: np.ndarray) -> None:
    """A clock must be strictly increasing (ImportProblem naming `name` otherwise)."""
    if len(ticks) and np.any(np.diff(ticks) <= 0):
        i = int(np.flatnonzero(np.diff(ticks) <= 0)[0])
        raise ImportProblem(f"clock {name!r} is not strictly increasing (sample {i + 1}: {ticks[i + 1]} after "
                            f"{ticks[i]})")


def _slug(text: str, most: int = 72) -> str:
    """A file-name-safe form of a label, its extension dropped, its head and tail kept when long."""
    text = re.sub(r"\.(json|mcap|db3|bag|csv)$", "", text)
    slug = re.sub(r"[^A-Za-z0-9_.=-]+", "-", text).strip("-") or "log"
    return slug if len(slug) <= most else f"{slug[:most // 2 - 1]}--{slug[-(most // 2 - 1):]}"


def trial_id(fmt: str, source: str, digest: str) -> str:
    """`<format>__<source label or file stem>__<sha256[:12]>`: the same file imported twice is the same trial."""
    return f"{fmt}__{_slug(source)}__{digest[:12]}"


def split_declared(declared: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(the trial's condition, its labels): `outcome`, `reason`, `paper` label the trial, the rest is condition."""
    labels = {k: declared[k] for k in LABEL_KEYS if k in declared}
    condition = {k: v for k, v in declared.items() if k not in LABEL_KEYS}
    if "outcome" in labels and labels["outcome"] not in OUTCOMES:
        raise ImportProblem(f"outcome = {labels['outcome']!r}: expected one of {', '.join(OUTCOMES)}")
    return condition, labels


def imported_log(imp: Imported, *, fmt: str, path: Path, data: bytes, declared: dict[str, Any],
                 source: str | None, run_name: str) -> TrialLog:
    """The TrialLog of an imported source: its channels and events, identity, conditions and provenance.

    Its outcome is the declared label (`--set outcome=success`: a person's, as a rig's operator labels a trial;
    criterion: the reader's, else "declared at import"), else "unlabelled"; an outcome event closes the log as a
    run's trial is closed."""
    digest = hashlib.sha256(data).hexdigest()
    condition, labels = split_declared({k: v for k, v in declared.items() if k not in imp.options})
    outcome = str(labels.get("outcome", "unlabelled"))
    reason = str(labels.get("reason", "labelled at import" if "outcome" in labels else "not labelled at import"))
    ticks = [int(c.tick[-1]) for c in imp.channels.values() if len(c)]
    last = max(ticks) if ticks else 0
    events = sorted(imp.events, key=lambda e: e.tick)
    events.append(Event(tick=last, time_s=last * imp.tick_s, kind="outcome", detail={"outcome": outcome,
                                                                                     "reason": reason}))
    first: dict[str, dict[str, float]] = {}
    for e in events:
        if e.kind not in first:
            nums = {k: float(v) for k, v in e.detail.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
            first[e.kind] = {"t": float(e.time_s), **nums}
    meta = {
        "trial_id": trial_id(fmt, source or path.stem, digest), "protocol_name": run_name,
        "paper": str(labels.get("paper", imp.paper)), "scene": imp.scene, "controller": imp.controller,
        "condition": condition, "rep": 0, "seed": 0,
        "params": {**imp.settings, **condition}, "noise": {},
        "outcome": outcome, "reason": reason, "criterion": imp.criterion or "declared at import",
        "control_timestep_s": imp.tick_s, "physics_timestep_s": None, "n_ticks": last + 1,
        "sim_time_s": last * imp.tick_s, "t_contact_s": None, "t_grasp_s": None, "t_hold_s": None,
        "first_events": first, "wall_time_s": 0.0,
        "imported": {"format": fmt, "layout": imp.layout, "source_path": str(path), "source": source or "",
                     "sha256": digest, "bytes": len(data), "importer_version": IMPORTER_VERSION,
                     "declared": dict(declared), "options": {k: declared[k] for k in imp.options if k in declared},
                     "settings_from_log": dict(imp.settings), "notes": list(imp.notes),
                     "start_unix_s": imp.start_unix_s},
        **provenance(),
    }
    return TrialLog(meta=meta, channels=dict(imp.channels), events=events)
