"""End-to-end throughput of `scooplab run`, measured in one run and given as ratios (a benchmark, not a test).

Prints:
* trials/s with full logging (MCAP + Rerun), MCAP only, and logging off (same trials, in-process): the
  logging overhead;
* 2 workers against 1 (process pool, same trials): parallel efficiency;
* MCAP bytes per simulated trial-second and Rerun bytes per trial;
* report time over the run's logs, and the extrapolated end-to-end time of protocols/tactile/table1.toml.

Usage: python bench/bench_run.py [--trials N] [--report-run RUN_DIR]
"""

from __future__ import annotations

import argparse
import random
import shutil
import tempfile
import time
from pathlib import Path

from scooplab.cli import embedded_protocol
from scooplab.log.mcap_io import write_trial
from scooplab.log.rerun_io import write_rrd
from scooplab.protocol import load
from scooplab.runner import pool
from scooplab.runner.trial import run_trial


def sample(protocol, n: int, seed: int = 0):
    """n trials drawn evenly from the protocol's conditions (so the mix of controllers is the protocol's)."""
    specs = protocol.trials(reps=1)
    random.Random(seed).shuffle(specs)
    return specs[:n]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=48)
    ap.add_argument("--report-run", type=Path, default=None,
                    help="also time `scooplab report` over this existing run directory (e.g. a full table1 run)")
    args = ap.parse_args()
    table1 = load(embedded_protocol("tactile/table1.toml"))
    specs = sample(table1, args.trials)
    tmp = Path(tempfile.mkdtemp(prefix="scooplab-bench-"))
    try:
        run_trial(table1, specs[0])  # warm: imports, plant creation

        t0 = time.perf_counter()
        logs = [run_trial(table1, s) for s in specs]
        t_off = time.perf_counter() - t0
        sim_s = sum(lg.meta["sim_time_s"] for lg in logs)

        t0 = time.perf_counter()
        mcap_bytes = sum(write_trial(tmp / f"{lg.trial_id}.mcap", lg) for lg in logs)
        t_mcap = time.perf_counter() - t0
        t0 = time.perf_counter()
        rrd_bytes = sum(write_rrd(tmp / f"{lg.trial_id}.rrd", lg) for lg in logs)
        t_rrd = time.perf_counter() - t0

        def pooled(workers: int, out: Path) -> float:
            """The same trials through the process pool (all logging on); seconds."""
            sub = load(embedded_protocol("tactile/table1.toml"))
            wanted = {s.trial_id for s in specs}
            sub.trials = lambda reps=None, _all=sub.trials: [s for s in _all(1) if s.trial_id in wanted]
            t = time.perf_counter()
            pool.run(sub, out, workers=workers, rerun="all")
            return time.perf_counter() - t

        t_j1 = pooled(1, tmp / "j1")
        t_j2 = pooled(2, tmp / "j2")

        from scooplab import report

        t0 = time.perf_counter()
        report.build(tmp / "j2", "table", tmp / "j2" / "report")
        t_report = time.perf_counter() - t0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    n = len(specs)
    full = t_off + t_mcap + t_rrd
    per_trial_j2 = t_j2 / n
    total = len(table1.trials())
    print(f"trials: {n} sampled from table1.toml ({sim_s / n:.2f} simulated s per trial on average)")
    print(f"logging off          {n / t_off:7.2f} trials/s  ({1e3 * t_off / n:.1f} ms/trial)")
    print(f"+ MCAP               {n / (t_off + t_mcap):7.2f} trials/s  overhead {100 * t_mcap / t_off:.1f} %")
    print(f"+ MCAP + Rerun       {n / full:7.2f} trials/s  overhead {100 * (t_mcap + t_rrd) / t_off:.1f} %")
    print(f"pool -j1             {n / t_j1:7.2f} trials/s (all logging)")
    print(f"pool -j2             {n / t_j2:7.2f} trials/s; efficiency (t1 / t2) / 2 = {t_j1 / t_j2 / 2:.2f}")
    print(f"MCAP                 {mcap_bytes / sim_s / 1e3:.1f} kB per simulated trial-second "
          f"({mcap_bytes / n / 1e3:.0f} kB/trial)")
    print(f"Rerun                {rrd_bytes / n / 1e3:.0f} kB per trial")
    print(f"report               {t_report:.2f} s over {n} trials (mostly the fixed cost of the figures)")
    print(f"table1.toml          {total} trials: extrapolated {total * per_trial_j2 / 60:.1f} min with -j2 "
          f"at this sample's pooled rate")
    if args.report_run is not None:
        from scooplab import report as rep

        t0 = time.perf_counter()
        rep.build(args.report_run, "table", None)
        n_run = len(list((args.report_run / "trials").glob("*.mcap")))
        print(f"report over run      {time.perf_counter() - t0:.1f} s for {n_run} trials ({args.report_run})")


if __name__ == "__main__":
    main()
