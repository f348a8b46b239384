"""One trial, start to finish, inside a worker: plant + controller + recorder + judge -> TrialLog.

    obs = plant.reset(params, rng)
    each control tick:  cmd = controller.step(obs); record(obs, cmd, truth); judge;
                        plant.apply(cmd); plant.advance(); obs = plant.observe()

The trial's randomness all comes from one numpy Generator seeded with the trial's seed: first the noise
model's draws (in declaration order), then whatever the plant draws per tick. A plant is reused across the
trials of a worker; its `reset` rebuilds the scene from nothing, so a trial does not depend on its
predecessors (checked by the determinism tests and `replay --resim`).
"""

from __future__ import annotations

import gc
import time
import traceback
from typing import Any

import numpy as np

from scooplab import controllers, outcome, sim
from scooplab.log.provenance import provenance
from scooplab.log.recorder import Recorder
from scooplab.log.trial_log import POSE_SUFFIXES, Event, TrialLog
from scooplab.protocol import Protocol, TrialSpec

POSE_RATE_HZ = 100.0  # body poses for the 3D views; the numeric channels keep the full control rate

_PLANTS: dict[tuple, Any] = {}


def _plant(protocol: Protocol):
    key = (protocol.scene, protocol.physics)
    if key not in _PLANTS:
        _PLANTS[key] = sim.plant_class(protocol.scene)(protocol.physics)
    return _PLANTS[key]


def close_plants() -> None:
    """Release every cached plant of this process (a rig's boards and arm, its emulator; a physics client)."""
    while _PLANTS:
        _, plant = _PLANTS.popitem()
        plant.close()


def trial_params(protocol: Protocol, spec: TrialSpec) -> tuple[dict[str, Any], dict[str, float], np.random.Generator]:
    """The trial's parameters with the noise model realised, the draws alone, and the Generator after them."""
    rng = np.random.default_rng(spec.seed)
    drawn = protocol.draw_noise(rng)
    return {**spec.params, **drawn}, drawn, rng


def run_trial(protocol: Protocol, spec: TrialSpec, live=None) -> TrialLog:
    """Run one trial and return its complete log (outcome "error" with the reason if anything failed).

    `live`: a `scooplab.log.rerun_live.LiveStream` that also gets every row and event as the trial runs (the
    caller ends its recording with ``live.done(log)``); None records with the plain Recorder alone.

    Python's cyclic garbage collector is paused for the trial: the tick loop makes no reference cycles, only
    short-lived tuples (the simulator's replies) and the recorder's long-lived rows, which the collector would
    otherwise re-scan over and over (~3 % of a trial of the hand at 4 kHz)."""
    paused = gc.isenabled()
    gc.disable()
    try:
        return _run_trial(protocol, spec, live)
    finally:
        if paused:
            gc.enable()


def _run_trial(protocol: Protocol, spec: TrialSpec, live) -> TrialLog:
    wall0 = time.perf_counter()
    params, drawn, rng = trial_params(protocol, spec)
    dt = protocol.physics.control_timestep_s
    judge = outcome.CRITERIA[protocol.criterion](params)
    max_ticks = int(np.ceil(params["max_time_s"] / dt)) + 2
    pose_every = max(1, int(round(1.0 / (POSE_RATE_HZ * dt))))
    plant = _plant(protocol)
    bodies: list = []
    rec = None
    verdict: tuple[str, str] | None = None
    tick = 0
    try:
        ctrl = controllers.make(spec.controller, params)  # may reject the noise-drawn params (ValueError)
        obs = plant.reset(params, rng)
        bodies = plant.bodies()
        pose_fields = tuple(f"{b.name}.{s}" for b in bodies for s in POSE_SUFFIXES)
        rec = Recorder({"obs": plant.obs_fields, "cmd": ctrl.COMMAND_FIELDS, "truth": plant.truth_fields,
                        "truth_poses": pose_fields}, max_ticks, dt)
        if live is not None:  # the same rows to the viewer too; without live, the loop below is the recorder's alone
            rec = live.tee(rec, spec.trial_id, bodies, plant.scenery() if hasattr(plant, "scenery") else [])
        ctrl.reset()
        for tick in range(max_ticks):
            cmd = ctrl.step(obs)
            truth = plant.truth()
            rec.record("obs", tick, list(obs.values()))
            rec.record("cmd", tick, list(cmd.values()))
            rec.record("truth", tick, list(truth.values()))
            if tick % pose_every == 0:
                rec.record("truth_poses", tick, plant.poses())
            for source in (ctrl.events, getattr(plant, "events", ())):
                if source:
                    for kind, detail in source:
                        rec.event(tick, kind, detail)
                    source.clear()
            verdict = judge.update(tick * dt, truth, cmd)
            if verdict is not None:
                break
            plant.apply(cmd)
            plant.advance()
            reason = plant.diverged()
            if reason:
                verdict = ("error", reason)
                break
            obs = plant.observe()
        else:
            verdict = ("failure", "tick budget exhausted")
        if tick % pose_every and rec is not None:
            rec.record("truth_poses", tick, plant.poses())  # the final pose, for the viewers
    except Exception as e:  # a trial that raises is recorded, and the run goes on
        tb = traceback.format_exc(limit=4).strip().splitlines()
        verdict = ("error", f"{type(e).__name__}: {e} [{tb[-3].strip() if len(tb) >= 3 else ''}]")
        if rec is None:
            rec = Recorder({}, 1, dt)
    assert verdict is not None
    if rec is not None:
        rec.event(tick, "outcome", {"outcome": verdict[0], "reason": verdict[1]})
    meta = trial_meta(protocol, spec, params, drawn, verdict, tick)
    scenery = plant.scenery() if bodies and hasattr(plant, "scenery") else []  # what never moves (a floor), drawn
    log = rec.finish(meta, bodies, {"protocol.toml": protocol.text}, scenery)
    ctrl_class = controllers.REGISTRY[spec.controller]
    meta.update(summarise(log, getattr(plant, "CONTACT_FIELD", None), getattr(ctrl_class, "GRASP_PHASE", None),
                          getattr(ctrl_class, "HOLD_PHASE", None)))
    meta["wall_time_s"] = time.perf_counter() - wall0
    return log


def trial_meta(protocol: Protocol, spec: TrialSpec, params: dict[str, Any], drawn: dict[str, float],
               verdict: tuple[str, str], tick: int) -> dict[str, Any]:
    """The metadata every trial log carries (identity, parameters, outcome, physics, provenance)."""
    dt = protocol.physics.control_timestep_s
    calibration = {"calibration": protocol.calibration.record()} if protocol.calibration else {}
    return {
        "trial_id": spec.trial_id, "protocol_name": protocol.name, "paper": protocol.paper,
        "scene": protocol.scene, "controller": spec.controller, "condition": spec.condition,
        "rep": spec.rep, "seed": spec.seed, "params": params, "noise": drawn,
        "outcome": verdict[0], "reason": verdict[1],
        "control_timestep_s": dt, "physics_timestep_s": protocol.physics.timestep_s,
        "physics": {"timestep_s": protocol.physics.timestep_s, "control_timestep_s": dt,
                    "solver_iterations": protocol.physics.solver_iterations,
                    "gravity_m_s2": protocol.physics.gravity_m_s2, "friction": protocol.physics.friction},
        "criterion": protocol.criterion, "n_ticks": tick + 1, "sim_time_s": tick * dt,
        **calibration, **provenance(),
    }


def error_log(protocol: Protocol, spec: TrialSpec, reason: str) -> TrialLog:
    """The log of a trial that produced none of its own (its worker process died): outcome "error" and
    `reason`, the trial's identity and parameters, no channels. Written by the driver in its place."""
    params, drawn, _ = trial_params(protocol, spec)
    log = Recorder({}, 1, protocol.physics.control_timestep_s).finish(
        trial_meta(protocol, spec, params, drawn, ("error", reason), 0), [], {"protocol.toml": protocol.text})
    log.events.append(Event(tick=0, time_s=0.0, kind="outcome", detail={"outcome": "error", "reason": reason}))
    log.meta.update(summarise(log), n_ticks=0, wall_time_s=0.0)
    return log


def summarise(log: TrialLog, contact_field: str | None = None, grasp_phase: str | None = None,
              hold_phase: str | None = None) -> dict[str, Any]:
    """What is worth a column in the run index: first contact, grasp start, hold start (s or None), and the
    first occurrence of every event kind (``first_events``: {kind or "phase.<name>": {"t": s, numeric detail}})
    so a report can time a paper's phases from metadata alone, without knowing what the phases are here.

    The plant names its truth flag of the object touching the hand (`CONTACT_FIELD`, 0/1), the controller its
    phases that start the grasp and the hold (`GRASP_PHASE`, `HOLD_PHASE`); None leaves that time None."""
    out: dict[str, Any] = {"t_contact_s": None, "t_grasp_s": None, "t_hold_s": None}
    truth = log.channels.get("truth")
    if truth is not None and len(truth) and contact_field and contact_field in truth.fields:
        touching = np.flatnonzero(truth.column(contact_field) > 0.5)
        if touching.size:
            out["t_contact_s"] = float(truth.time_s[touching[0]])
    if truth is not None and len(truth) > 1 and "loop_dt_s" in truth.fields:  # a real-time plant's loop
        dt = truth.column("loop_dt_s")[2:]  # the first ticks include the arming
        out["loop_hz_mean"] = float(1.0 / dt.mean()) if dt.mean() > 0 else None
        out["loop_dt_p99_s"] = float(np.percentile(dt, 99))
        out["loop_late_max_s"] = float(truth.column("loop_late_s").max())
    first: dict[str, dict[str, float]] = {}
    for e in log.events:
        key = f"phase.{e.detail.get('phase')}" if e.kind == "phase" else e.kind
        if key not in first:
            nums = {k: float(v) for k, v in e.detail.items()
                    if isinstance(v, (int, float)) and not isinstance(v, bool) and k != "t"}
            first[key] = {"t": float(e.time_s), **nums}
    out["first_events"] = first
    if grasp_phase and f"phase.{grasp_phase}" in first:
        out["t_grasp_s"] = first[f"phase.{grasp_phase}"]["t"]
    if hold_phase and f"phase.{hold_phase}" in first:
        out["t_hold_s"] = first[f"phase.{hold_phase}"]["t"]
    return out
