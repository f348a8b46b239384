"""Re-check a logged trial from its MCAP file alone.

Three checks, each a verdict:
* rejudge: the outcome criterion, fed the logged ground truth and commands, gives the logged outcome.
* controller: a fresh controller fed the logged observations gives the logged commands, bit for bit.
* resim (optional): the trial re-simulated from the protocol attached to the log and the logged identity
  and seed reproduces every channel bit for bit (gymnasium's determinism check, on a real trial).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scooplab import controllers, outcome
from scooplab.log.mcap_io import LogError, read_trial
from scooplab.log.trial_log import TrialLog
from scooplab.protocol import loads


@dataclass
class Verdict:
    check: str
    ok: bool
    detail: str
    skipped: bool = False  # the check does not apply to this trial (ok stays True: nothing failed)


def _rows(log: TrialLog, name: str) -> list[dict[str, float]]:
    ch = log.channels[name]
    return [dict(zip(ch.fields, row, strict=True)) for row in ch.values.tolist()]


def rejudge(log: TrialLog) -> Verdict:
    meta = log.meta
    if meta["outcome"] == "error":
        return Verdict("rejudge", True, f"trial ended in error ({meta['reason']}); nothing to re-judge")
    if "imported" in meta:  # scooplab.importing: the outcome is what was declared at import
        if meta["outcome"] == "unlabelled":
            return Verdict("rejudge", True, "an imported log with no outcome declared (import it with --set "
                           "outcome=...): nothing to re-judge", skipped=True)
        return Verdict("rejudge", True, f"labelled, not re-judged: {meta['outcome']} ({meta['reason']})")
    if getattr(outcome.CRITERIA[meta["criterion"]], "LABELLED", False):
        return Verdict("rejudge", True, f"labelled, not re-judged: {meta['outcome']} ({meta['reason']})")
    judge = outcome.CRITERIA[meta["criterion"]](meta["params"])
    truth, cmd = log.channels["truth"], log.channels["cmd"]
    verdict = None
    for t, tr, c in zip(truth.time_s.tolist(), _rows(log, "truth"), _rows(log, "cmd"), strict=True):
        verdict = judge.update(t, tr, c)
        if verdict is not None:
            break
    if verdict is None and len(cmd):
        verdict = ("failure", "tick budget exhausted")
    logged = (meta["outcome"], meta["reason"])
    if verdict == logged:
        return Verdict("rejudge", True, f"{verdict[0]}: {verdict[1]}")
    return Verdict("rejudge", False, f"logged {logged}, re-judged {verdict}")


def replay_controller(log: TrialLog, overrides: dict | None = None, atol: float = 0.0) -> Verdict:
    """A fresh controller (the trial's parameters, then `overrides`) fed the logged observations gives the logged
    commands: bit for bit, or within `atol` (absolute, in each field's unit). On a mismatch the detail names the
    first tick, its time, the field, both values and the replayed controller's phase there."""
    meta = log.meta
    cmd = log.channels.get("cmd")
    if "imported" in meta:  # a rig's own log: what it did not log is absent
        known = controllers.REGISTRY.get(meta["controller"])
        logged = cmd.fields if cmd is not None and len(cmd) else ()
        missing = [f for f in getattr(known, "COMMAND_FIELDS", ()) if f not in logged]
        if known is not None and not logged:
            missing = missing or ["commands"]
        if known is None or missing:
            return Verdict("controller", True, f"an imported log ({meta['imported'].get('format')}) without all of "
                           f"the controller's commands (no {_few(missing) or 'controller'}): no controller replay",
                           skipped=True)
    if cmd is None or len(cmd) == 0:  # an error trial may have none (it failed before its first tick)
        return Verdict("controller", meta["outcome"] == "error", "no commands logged")
    ctrl = controllers.make(meta["controller"], {**meta["params"], **(overrides or {})})
    fields = tuple(ctrl.COMMAND_FIELDS)
    if tuple(cmd.fields) != fields:
        extra = [f for f in fields if f not in cmd.fields]
        missing = [f for f in cmd.fields if f not in fields]
        return Verdict("controller", False, "the log's command fields are not this controller's (a log from "
                       f"another version): this version adds {', '.join(extra) or 'none'}, drops "
                       f"{', '.join(missing) or 'none'}")
    out = np.empty_like(cmd.values)
    phases = []
    for i, obs in enumerate(_rows(log, "obs")[: len(cmd)]):
        out[i] = list(ctrl.step(obs).values())
        phases.append(getattr(ctrl, "phase", None))
    both_nan = np.isnan(out) & np.isnan(cmd.values)
    same = (out == cmd.values) if atol <= 0 else np.abs(out - cmd.values) <= atol
    bad = np.argwhere(~(same | both_nan))
    how = "bit for bit" if atol <= 0 else f"within {atol:g}"
    if not len(bad):
        return Verdict("controller", True, f"{len(cmd)} commands reproduced {how}")
    i, j = bad[0]
    phase = phases[i].name.lower() if hasattr(phases[i], "name") else "?"
    return Verdict("controller", False, f"{len(bad)} values differ ({how}); first at tick {cmd.tick[i]} "
                   f"(t = {cmd.time_s[i]:.4f} s, phase {phase}) field {cmd.fields[j]}: logged "
                   f"{float(cmd.values[i, j])!r}, replayed {float(out[i, j])!r}")


def _few(names: list[str], n: int = 4) -> str:
    return ", ".join(names[:n]) + (f" and {len(names) - n} more" if len(names) > n else "")


def resimulate(log: TrialLog) -> tuple[Verdict, TrialLog | None]:
    from scooplab import registry
    from scooplab.runner.trial import run_trial

    meta = log.meta
    if "imported" in meta:
        return Verdict("resim", True, f"an imported log ({meta['imported'].get('format')}): a rig's own recording, "
                       "nothing to re-simulate (`scooplab traces` puts it beside a simulated run)", skipped=True), None
    if registry.real_time(str(meta.get("scene"))):
        return Verdict("resim", True, f"a {meta['scene']} trial ran in real time against the rig (or its "
                       "emulation): nothing to re-simulate; the controller replay is its check", skipped=True), None
    text = log.attachments.get("protocol.toml")
    if text is None:
        return Verdict("resim", False, "the log has no protocol attachment"), None
    # the values the trial ran with, even if the shipped calibration its protocol names was refitted since
    protocol = loads(text, f"{meta['trial_id']}.mcap:protocol.toml", pinned=meta.get("calibration"))
    specs = {s.trial_id: s for s in protocol.trials(reps=int(meta["rep"]) + 1)}
    spec = specs.get(meta["trial_id"])
    if spec is None or spec.seed != meta["seed"]:
        return Verdict("resim", False, "the attached protocol does not define this trial with this seed"), None
    fresh = run_trial(protocol, spec)
    problems = []
    for key in ("outcome", "reason"):
        if fresh.meta[key] != meta[key]:
            problems.append(f"{key}: logged {meta[key]!r}, re-simulated {fresh.meta[key]!r}")
    # a parameter added since the log was written runs at its default, which must leave the trial as it was: the
    # channels below say whether it did; every parameter the log has must come back with its logged value
    changed = {k: (v, fresh.meta["params"].get(k, "absent")) for k, v in meta["params"].items()
               if fresh.meta["params"].get(k, "absent") != v}
    if changed:
        problems.append("params: " + ", ".join(f"{k} logged {a!r}, re-simulated {b!r}"
                                               for k, (a, b) in changed.items()))
    for name, ch in log.channels.items():
        other = fresh.channels.get(name)
        if other is None or other.fields != ch.fields or not np.array_equal(other.tick, ch.tick):
            problems.append(f"channel {name}: different shape or ticks")
        elif not np.array_equal(other.values.view(np.uint64), ch.values.view(np.uint64)):
            n = int(np.count_nonzero(other.values.view(np.uint64) != ch.values.view(np.uint64)))
            problems.append(f"channel {name}: {n} values differ")
    if problems:
        return Verdict("resim", False, "; ".join(problems)), fresh
    n = sum(c.values.size for c in log.channels.values())
    return Verdict("resim", True, f"{len(log.channels)} channels, {n} values identical bit for bit"), fresh


REQUIRED_META = ("trial_id", "controller", "params", "outcome", "reason", "criterion", "rep", "seed")


def replay(path: str | Path, resim: bool = False) -> list[Verdict]:
    """All checks on one trial file. Raises LogError for an unreadable file or one that is not a trial log."""
    log = read_checked(path)
    verdicts = [rejudge(log), replay_controller(log)]
    if resim:
        verdicts.append(resimulate(log)[0])
    return verdicts


def read_checked(path: str | Path) -> TrialLog:
    """The trial log at `path`, checked to be a finished scooplab trial. Raises LogError (one line) if not."""
    log = read_trial(path)
    if "salvaged" in log.meta:  # scooplab.log.salvage: a damaged trial's remains, never a finished trial
        info = log.meta["salvaged"] if isinstance(log.meta["salvaged"], dict) else {}
        raise LogError(path, f"a salvaged log ({info.get('chunks')} chunks recovered from {info.get('from')}), "
                       "not a finished trial: nothing to re-check")
    missing = [k for k in REQUIRED_META if k not in log.meta]
    if missing:
        raise LogError(path, f"not a scooplab trial log: its metadata lacks {', '.join(missing)}")
    if "imported" in log.meta and isinstance(log.meta["params"], dict):  # scooplab.importing: its outcome is a label
        return log
    if not isinstance(log.meta["params"], dict) or log.meta["criterion"] not in outcome.CRITERIA:
        raise LogError(path, "not a scooplab trial log: unknown criterion or malformed params")
    if log.meta["outcome"] != "error" and ("truth" not in log.channels or "cmd" not in log.channels):
        raise LogError(path, "not a scooplab trial log: no truth or cmd channel")
    return log
