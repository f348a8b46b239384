"""Does a paper A outcome depend on the physics step? The same jittered trials at several physics rates.

Runs the first `--reps` trials of each chosen condition of a protocol (default protocols/scooping/table1.toml)
at each physics timestep, in memory (no files), on a process pool, and prints per condition the successes
at each rate and how many trials changed outcome against the finest rate. A row whose count moves with the
step is a plant artefact, not a result.

    python bench/scoop_convergence.py --rows 0,1 --reps 12 --rates 1000,2000,4000 [-j 2]
    python bench/scoop_convergence.py --reps 8 --rates 2000:axis_rate=board,4000,8000   # a variant per rate

A rate may carry its own overrides (`RATE:name=value,name=value`), on top of `--set`. Outcomes are compared
against the last rate listed.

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


def _value(text: str):
    try:
        return float(text)
    except ValueError:
        return text


def _one(job: tuple[str, float, P.TrialSpec, dict]) -> tuple[str, str, str]:
    path, ts, spec, overrides = job
    prot = P.load(path)
    prot = dataclasses.replace(prot, physics=dataclasses.replace(prot.physics, timestep_s=ts))
    spec = dataclasses.replace(spec, params={**spec.params, **overrides})
    meta = run_trial(prot, spec).meta
    return spec.trial_id, meta["outcome"], meta["reason"]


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
        overrides[name] = _value(value)
    prot = P.load(a.protocol)
    rows = [int(r) for r in a.rows.split(",")] if a.rows else list(range(len(prot.conditions)))
    variants = []  # (label, dt, overrides)
    for item in a.rates.split(","):
        if "=" in item and ":" not in item:  # a further override of the previous variant
            name, _, value = item.partition("=")
            variants[-1][2][name] = _value(value)
            continue
        rate, _, extra = item.partition(":")
        variants.append([item, 1.0 / float(rate), dict(overrides)])
        if extra:
            name, _, value = extra.partition("=")
            variants[-1][2][name] = _value(value)
    control = prot.physics.control_timestep_s
    variants = [v for v in variants if abs(control / v[1] - round(control / v[1])) < 1e-9]  # whole substeps only
    for v in variants:
        v[0] = f"{round(1 / v[1])} Hz" + "".join(f" {k}={x}" for k, x in v[2].items() if k not in overrides)
    by_cond: dict[str, list[P.TrialSpec]] = defaultdict(list)
    for spec in prot.trials():
        by_cond[spec.trial_id.rsplit("__r", 1)[0]].append(spec)
    stems = [s for i, s in enumerate(by_cond) if i in rows]
    jobs = [(a.protocol, dt, spec, ov) for s in stems for spec in by_cond[s][: a.reps] for _, dt, ov in variants]
    t0 = time.perf_counter()
    with mp.get_context("forkserver").Pool(a.workers) as pool:
        results = pool.map(_one, jobs, chunksize=1)
    wall = time.perf_counter() - t0
    n_var = len(variants)
    out = {(r[0], k % n_var): r[1] for k, r in enumerate(results)}  # jobs run variant-fastest
    labels = [v[0] for v in variants]
    print(f"{len(jobs)} trials in {wall:.0f} s ({a.workers} workers){'; ' + ', '.join(a.set) if a.set else ''}; "
          f"successes per variant {' / '.join(labels)}; changed = outcomes differing from {labels[-1]}")
    for stem in stems:
        ids = [s.trial_id for s in by_cond[stem][: a.reps]]
        wins = [sum(out[(i, k)] == "success" for i in ids) for k in range(n_var)]
        changed = [sum(out[(i, k)] != out[(i, n_var - 1)] for i in ids) for k in range(n_var - 1)]
        label = stem if len(stem) <= 70 else stem[:67] + "..."
        print(f"  {label:70s} {' / '.join(map(str, wins))} of {len(ids)}; changed {changed}")
    totals = [sum(out[(s.trial_id, k)] != out[(s.trial_id, n_var - 1)] for st in stems for s in by_cond[st][: a.reps])
              for k in range(n_var - 1)]
    each = len(jobs) // n_var
    print("  changed in all: " + ", ".join(f"{lab} {t} of {each}" for lab, t in zip(labels[:-1], totals, strict=True)))


if __name__ == "__main__":
    main()
