"""Do the results depend on the physics step or the solver iterations? (a check, not a test)

Runs the same subset of paper B trials (same seeds, same noise draws) under several [physics] settings and
prints the success rate per controller for each, and how many trials changed outcome against the first
setting. A result that is a numerical artefact shows up as outcomes flipping when the step shrinks.

Usage: python bench/convergence.py [--reps N] [--settings 0.001:20 0.0005:20 0.00025:20 0.001:50]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from scooplab.cli import embedded_protocol
from scooplab.protocol import load, loads
from scooplab.runner.trial import run_trial

sys.path.insert(0, str(Path(__file__).resolve().parent))
from load_guard import add_force_option, check_idle  # noqa: E402

SUBSET = """
[[conditions]]
controller = "predictive"
lead_time_s = [0.30, 0.17, 0.04]
ball_speed_m_s = [0.8044, 0.9866]
offset_mm = [0.0, 23.0, 46.0, 69.0]
repetitions = {reps}

[[conditions]]
controller = "reactive"
ball_speed_m_s = [0.8044, 0.9866]
offset_mm = [0.0, 23.0, 46.0, 69.0]
repetitions = {reps}
"""


def variant(timestep: float, iterations: int, reps: int):
    """table1.toml's noise and outcome with a subset of its conditions and the given physics."""
    text = embedded_protocol("tactile/table1.toml").read_text()
    head, _, tail = text.partition("[[conditions]]")
    outcome = tail[tail.index("[outcome]"):]
    control = max(timestep, 0.002)
    head = head.replace("timestep_s = 0.001 ", f"timestep_s = {timestep} ").replace(
        "control_timestep_s = 0.002", f"control_timestep_s = {control}\nsolver_iterations = {iterations}")
    return loads((head + SUBSET.format(reps=reps) + outcome).encode(), f"convergence-{timestep}-{iterations}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=4)
    ap.add_argument("--settings", nargs="+", default=["0.001:20", "0.0005:20", "0.00025:20", "0.001:50"])
    add_force_option(ap)
    args = ap.parse_args()
    check_idle(args.force)
    load(embedded_protocol("tactile/table1.toml"))  # fail early if the shipped protocol is broken
    baseline: dict[str, str] | None = None
    for setting in args.settings:
        dt, iters = setting.split(":")
        protocol = variant(float(dt), int(iters), args.reps)
        t0 = time.perf_counter()
        outcomes = {s.trial_id: run_trial(protocol, s).meta["outcome"] for s in protocol.trials()}
        wall = time.perf_counter() - t0
        rates = {}
        for ctrl in ("predictive__lead_time_s=0.3", "predictive__lead_time_s=0.17", "predictive__lead_time_s=0.04",
                     "reactive"):
            sel = [o for k, o in outcomes.items() if k.startswith(ctrl)]
            rates[ctrl.replace("predictive__lead_time_s=", "lead ")] = 100 * sel.count("success") / len(sel)
        flips = "" if baseline is None else (
            f", {sum(outcomes[k] != baseline[k] for k in outcomes)} of {len(outcomes)} outcomes differ from "
            f"{args.settings[0]}")
        baseline = baseline or outcomes
        print(f"dt {dt} s, {iters} iterations: " + ", ".join(f"{k} {v:.0f} %" for k, v in rates.items())
              + f" ({wall:.0f} s){flips}", flush=True)


if __name__ == "__main__":
    main()
