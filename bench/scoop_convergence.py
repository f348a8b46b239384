"""Does a paper A outcome depend on the physics step? The same jittered trials at several physics rates.

Runs the first `--reps` trials of each chosen condition of a protocol (default protocols/scooping/table1.toml)
at each physics timestep, in memory (no files), on a process pool, and prints per condition the successes
at each rate and how many trials changed outcome against the finest rate. A row whose count moves with the
step is a plant artefact, not a result.

    python bench/scoop_convergence.py --rows 0,1 --reps 12 --rates 1000,2000,4000 [-j 2]

`--set name=value` (repeatable) overrides a declared parameter in every trial: a sensitivity check of one
assumption (e.g. --set motor_phase_resistance_ohm=5 doubles the motors' stall torque), never a new default.
"""

from __future__ import annotations

import argparse
import dataclasses
import multiprocessing as mp
import sys
import time
from collections import defaultdict
from pathlib import Path

from scooplab import protocol as P
from scooplab.runner.trial import run_trial

sys.path.insert(0, str(Path(__file__).resolve().parent))
from load_guard import add_force_option, check_idle  # noqa: E402

DEFAULT = Path(__file__).resolve().parents[1] / "scooplab" / "protocols" / "scooping" / "table1.toml"


def _one(job: tuple[str, float, P.TrialSpec, dict]) -> tuple[str, float, str, str]:
    path, ts, spec, overrides = job
    prot = P.load(path)
    prot = dataclasses.replace(prot, physics=dataclasses.replace(prot.physics, timestep_s=ts))
    spec = dataclasses.replace(spec, params={**spec.params, **overrides})
    meta = run_trial(prot, spec).meta
    return spec.trial_id, ts, meta["outcome"], meta["reason"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("protocol", nargs="?", default=str(DEFAULT))
    ap.add_argument("--rows", default="", help="condition indices (0-based, as `scooplab list` numbers minus 1)")
    ap.add_argument("--reps", type=int, default=12)
    ap.add_argument("--rates", default="1000,2000,4000", help="physics rates, Hz")
    ap.add_argument("-j", "--workers", type=int, default=2)
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="override a parameter in every trial (a number or a string)")
    add_force_option(ap)
    a = ap.parse_args()
    check_idle(a.force)
    overrides = {}
    for item in a.set:
        name, _, value = item.partition("=")
        try:
            overrides[name] = float(value)
        except ValueError:
            overrides[name] = value
    prot = P.load(a.protocol)
    rows = [int(r) for r in a.rows.split(",")] if a.rows else list(range(len(prot.conditions)))
    dts = [1.0 / float(r) for r in a.rates.split(",")]
    control = prot.physics.control_timestep_s
    dts = [dt for dt in dts if abs(control / dt - round(control / dt)) < 1e-9]  # whole substeps only
    by_cond: dict[str, list[P.TrialSpec]] = defaultdict(list)
    for spec in prot.trials():
        by_cond[spec.trial_id.rsplit("__r", 1)[0]].append(spec)
    stems = [s for i, s in enumerate(by_cond) if i in rows]
    jobs = [(a.protocol, dt, spec, overrides) for s in stems for spec in by_cond[s][: a.reps] for dt in dts]
    t0 = time.perf_counter()
    with mp.get_context("forkserver").Pool(a.workers) as pool:
        results = pool.map(_one, jobs, chunksize=1)
    wall = time.perf_counter() - t0
    out = {(tid, ts): o for tid, ts, o, _ in results}
    rates = [round(1 / dt) for dt in dts]
    print(f"{len(jobs)} trials in {wall:.0f} s ({a.workers} workers){'; ' + ', '.join(a.set) if a.set else ''}; "
          f"successes per rate "
          f"{' / '.join(f'{r} Hz' for r in rates)}; changed = outcomes differing from {rates[-1]} Hz")
    for stem in stems:
        ids = [s.trial_id for s in by_cond[stem][: a.reps]]
        wins = [sum(out[(i, dt)] == "success" for i in ids) for dt in dts]
        changed = [sum(out[(i, dt)] != out[(i, dts[-1])] for i in ids) for dt in dts[:-1]]
        label = stem if len(stem) <= 70 else stem[:67] + "..."
        print(f"  {label:70s} {' / '.join(map(str, wins))} of {len(ids)}; changed {changed}")


if __name__ == "__main__":
    main()
