"""End-to-end throughput of `scooplab run` against the performance targets, measured in one run (a benchmark,
not a test; the figures are ratios of runs made here, one after another, so a machine's speed cancels out).

Paper B: N trials sampled evenly from protocols/tactile/table1.toml (the mix of controllers is the table's).
* in-process: logging off, + MCAP (the default output), + MCAP + Rerun (the default before it became on
  demand): the logging overhead;
* the process pool, default outputs, -j 1 and -j 2 (pool start-up included; each twice, interleaved, the
  faster kept): the parallel efficiency; each worker's RSS once warm and at the end (memory growth), with
  the default outputs and with --rerun all;
* the full table's end-to-end time extrapolated from the -j 2 rate (+ `scooplab report` at 15,600 trials,
  bench/bench_report.py: ~3 s warm, ~8 s cold on the machine the targets were set on).
Paper A: M trials sampled from protocols/scooping/table1.toml through the pool at -j 2, extrapolated to its
295 trials (or, with --paper-a-full, the whole table run and reported as `scooplab run` does).

Each target is printed beside its goal. The goals in minutes were set on a machine where logging-off paper B
took 104 ms per trial; the line "machine" says how this one compares.

Usage: python bench/bench_run.py [--trials N] [--paper-a-trials M] [--paper-a-full] [--report-run RUN_DIR]
"""

from __future__ import annotations

import argparse
import os
import random
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path

from scooplab.cli import embedded_protocol
from scooplab.log.mcap_io import write_trial
from scooplab.protocol import load
from scooplab.runner import pool
from scooplab.runner.trial import run_trial

sys.path.insert(0, str(Path(__file__).resolve().parent))
from load_guard import add_force_option, check_idle  # noqa: E402

REFERENCE_MS_PER_TRIAL = 104.0  # logging-off paper B on the machine the goals were set on (issue 11)
REPORT_15600_S = 8.1            # cold report over 15,600 trials there (bench/bench_report.py)


def sample(protocol, n: int, seed: int = 0):
    """n trials drawn evenly from the protocol's conditions (so the mix of controllers is the protocol's)."""
    specs = protocol.trials(reps=1)
    random.Random(seed).shuffle(specs)
    if n > len(specs):  # more than one repetition per condition
        specs = protocol.trials(reps=-(-n // len(specs)))
        random.Random(seed).shuffle(specs)
    return specs[:n]


def restricted(path: str, specs):
    """The protocol at `path` whose trials are exactly `specs`' (same ids and seeds)."""
    proto = load(embedded_protocol(path))
    wanted = {s.trial_id for s in specs}
    reps = max(s.rep for s in specs) + 1
    proto.trials = lambda reps_=None, _all=proto.trials: [s for s in _all(reps) if s.trial_id in wanted]
    return proto


class RssWatch:
    """Samples the RSS of the pool's workers every 0.5 s: {pid: [MB once warm, MB at the last sample]}.

    "Warm" is the first sample after the run has finished 2 trials per worker (imports, the plant, the first
    allocations are behind it), or the worker's first sample if it started later (a recycled worker)."""

    def __init__(self, trials_dir: Path, workers: int):
        self.trials_dir, self.workers = trials_dir, workers
        self.rss: dict[int, list[float]] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()

    def _run(self) -> None:
        me = os.getpid()
        page = os.sysconf("SC_PAGE_SIZE")
        warm = False
        while not self._stop.wait(0.5):
            if not warm:
                warm = len(list(self.trials_dir.glob("*.mcap"))) >= 2 * self.workers
                if not warm:
                    continue
            for name in os.listdir("/proc"):
                if not name.isdigit():
                    continue
                try:
                    stat = Path(f"/proc/{name}/stat").read_text().rsplit(")", 1)[1].split()
                    cmd = Path(f"/proc/{name}/cmdline").read_bytes()
                    rss = int(Path(f"/proc/{name}/statm").read_text().split()[1]) * page / 1e6
                except (OSError, IndexError, ValueError):
                    continue
                # pool workers: children of the fork server, itself a child of this process
                if b"forkserver" in cmd and int(stat[1]) != me:
                    first_last = self.rss.setdefault(int(name), [rss, rss])
                    first_last[1] = rss


def pooled(path: str, specs, workers: int, out: Path, rerun: str = "none", watch: bool = False):
    """The trials through `pool.run` as `scooplab run --no-report` runs them; (seconds, RssWatch or None)."""
    proto = restricted(path, specs)
    t = time.perf_counter()
    if watch:
        with RssWatch(out / "trials", workers) as w:
            pool.run(proto, out, workers=workers, rerun=rerun)
        return time.perf_counter() - t, w
    pool.run(proto, out, workers=workers, rerun=rerun)
    return time.perf_counter() - t, None


def goal(label: str, figure: str, target: str, met: bool | None) -> None:
    mark = "" if met is None else ("met" if met else "NOT met")
    print(f"  {label:44s} {figure:>22s}   goal {target:>12s}   {mark}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=120, help="paper B trials (>= 100 for the efficiency target)")
    ap.add_argument("--paper-a-trials", type=int, default=26, help="paper A trials (2 per Table I row)")
    ap.add_argument("--paper-a-full", action="store_true", help="run paper A's whole table1.toml end to end")
    ap.add_argument("--report-run", type=Path, default=None,
                    help="also time `scooplab report` over this existing run directory (e.g. a full table1 run)")
    add_force_option(ap)
    args = ap.parse_args()
    check_idle(args.force)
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
        from scooplab.log.rerun_io import write_rrd  # here: pool workers re-import this script, keep that light

        t0 = time.perf_counter()
        rrd_bytes = sum(write_rrd(tmp / f"{lg.trial_id}.rrd", lg, max_rate_hz=pool.RERUN_RATE_HZ) for lg in logs)
        t_rrd = time.perf_counter() - t0
        del logs

        # interleaved, twice each, the faster kept: this machine's speed drifts by ~10 % within minutes
        t_j1, _ = pooled("tactile/table1.toml", specs, 1, tmp / "j1_0")
        t_j2, rss = pooled("tactile/table1.toml", specs, 2, tmp / "j2", watch=True)
        t_j1 = min(t_j1, pooled("tactile/table1.toml", specs, 1, tmp / "j1_1")[0])
        t_j2 = min(t_j2, pooled("tactile/table1.toml", specs, 2, tmp / "j2_1")[0])
        t_j2_all, rss_all = pooled("tactile/table1.toml", specs, 2, tmp / "j2all", rerun="all", watch=True)

        from scooplab import report

        t0 = time.perf_counter()
        report.build(tmp / "j2", "table", tmp / "j2" / "report")
        t_report = time.perf_counter() - t0

        a_specs = sample(load(embedded_protocol("scooping/table1.toml")), args.paper_a_trials)
        a_total = len(load(embedded_protocol("scooping/table1.toml")).trials())
        if args.paper_a_full:
            import subprocess
            import sys

            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "scooplab.cli", "run", str(embedded_protocol("scooping/table1.toml")),
                            "-j", "2", "-o", str(tmp / "a_full")], check=True, stdout=subprocess.DEVNULL)
            t_a_full = time.perf_counter() - t0
        else:
            t_a, _ = pooled("scooping/table1.toml", a_specs, 2, tmp / "a_j2")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    n = len(specs)
    total = len(table1.trials())
    machine = 1e3 * t_off / n / REFERENCE_MS_PER_TRIAL
    print(f"paper B: {n} trials sampled from table1.toml ({sim_s / n:.2f} simulated s per trial on average)")
    print(f"  logging off          {n / t_off:7.2f} trials/s  ({1e3 * t_off / n:.1f} ms/trial)")
    print(f"  + MCAP (default)     {n / (t_off + t_mcap):7.2f} trials/s  overhead {100 * t_mcap / t_off:.1f} %")
    print(f"  + MCAP + Rerun       {n / (t_off + t_mcap + t_rrd):7.2f} trials/s  overhead "
          f"{100 * (t_mcap + t_rrd) / t_off:.1f} %  (--rerun all)")
    print(f"  pool -j1             {n / t_j1:7.2f} trials/s (default outputs, start-up included)")
    print(f"  pool -j2             {n / t_j2:7.2f} trials/s; efficiency (t1 / t2) / 2 = {t_j1 / t_j2 / 2:.2f}")
    print(f"  pool -j2 --rerun all {n / t_j2_all:7.2f} trials/s; default / all = {t_j2 / t_j2_all:.2f} of the time")
    print(f"  MCAP {mcap_bytes / n / 1e3:.0f} kB/trial; Rerun {rrd_bytes / n / 1e3:.0f} kB/trial; "
          f"report {t_report:.2f} s over {n} trials")
    for label, watch in (("default", rss), ("--rerun all", rss_all)):
        for pid, (first, last) in sorted(watch.rss.items()):
            print(f"  worker RSS, {label:11s} {first:6.1f} MB once warm -> {last:6.1f} MB at the end "
                  f"({100 * (last / first - 1):+.1f} %, pid {pid})")
    print(f"machine: logging-off paper B {machine:.2f} x the {REFERENCE_MS_PER_TRIAL:.0f} ms/trial of the machine the "
          "goals in minutes were set on")
    full_b = total * t_j2 / n + REPORT_15600_S * machine
    a_time = t_a_full if args.paper_a_full else a_total * t_a / len(a_specs)
    a_how = "run" if args.paper_a_full else f"extrapolated from {len(a_specs)}"
    print("targets:")
    goal("paper B table1 end to end, -j 2 (extrapolated)", f"{full_b / 60:.1f} min", "<= 10 min", full_b <= 600)
    goal("  the same, scaled to the goals' machine", f"{full_b / machine / 60:.1f} min", "<= 10 min",
         full_b / machine <= 600)
    goal(f"paper A table1 end to end, -j 2 ({a_how})", f"{a_time:.0f} s", "<= 60 s", a_time <= 60)
    goal("  the same, scaled to the goals' machine", f"{a_time / machine:.0f} s", "<= 60 s", a_time / machine <= 60)
    goal("logging overhead, default outputs", f"{100 * t_mcap / t_off:.1f} %", "<= 10 %", t_mcap / t_off <= 0.10)
    goal(f"2-worker efficiency, {n} trials", f"{t_j1 / t_j2 / 2:.2f}", ">= 0.90", t_j1 / t_j2 / 2 >= 0.9)
    growth = max((last / first - 1 for first, last in rss.rss.values()), default=float("nan"))
    goal(f"worker RSS growth over {n // 2} trials each", f"{100 * growth:+.1f} %", "<= 10 %", growth <= 0.10)
    if args.report_run is not None:
        from scooplab import report as rep

        t0 = time.perf_counter()
        rep.build(args.report_run, "table", None)
        n_run = len(list((args.report_run / "trials").glob("*.mcap")))
        print(f"report over run      {time.perf_counter() - t0:.1f} s for {n_run} trials ({args.report_run})")


if __name__ == "__main__":
    main()
