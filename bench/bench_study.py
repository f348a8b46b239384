"""The study layer's overhead per evaluation against the same run made as `scooplab run` makes it (a benchmark,
not a test; ratios measured in one run).

For each of N evaluations of a study, interleaved so that a loaded machine slows both alike:
* study: one evaluation through `scooplab.study.engine.Study` (derive the protocol, Optuna ask, the run,
  the trial index, the objective, Optuna tell, the SQLite writes);
* run: `scooplab.runner.pool.run` of the very same derived protocol into a fresh run directory (what
  `scooplab run --no-report` does).
Prints the median wall time of each, their ratio, and the part of an evaluation spent outside the runner
(measured inside the study by timing its evaluator).

Usage: python bench/bench_study.py [STUDY.toml] [--evals N] [-j N]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from scooplab.cli import embedded_protocol
from scooplab.runner import pool
from scooplab.study import engine
from scooplab.study.spec import load

sys.path.insert(0, str(Path(__file__).resolve().parent))
from load_guard import add_force_option, check_idle  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("study", nargs="?", type=Path, default=embedded_protocol("studies/tactile-calibrate-small.toml"))
    ap.add_argument("--evals", type=int, default=5, help="evaluations (per split value)")
    ap.add_argument("--reps", type=int, default=None, help="override the study's repetitions")
    ap.add_argument("-j", "--workers", type=int, default=2)
    add_force_option(ap)
    args = ap.parse_args()
    check_idle(args.force)
    spec = load(args.study)
    tmp = Path(tempfile.mkdtemp(prefix="bench-study-"))
    inner: list[float] = []      # the runner's part of each evaluation
    whole: list[float] = []      # each evaluation, ask to tell
    protocols: list = []
    started: list[float] = []

    def timed(protocol, run_dir, reps, options, on_start=None, on_progress=None):
        t0 = time.perf_counter()
        out = engine.run_evaluation(protocol, run_dir, reps, options)
        inner.append(time.perf_counter() - t0)
        protocols.append((protocol, reps))
        return out

    def on_eval_start(*_args, **_kw):
        started.append(time.perf_counter())

    def on_eval_end(*_args):
        whole.append(time.perf_counter() - started[-1])

    try:
        run_s = []
        t0 = time.perf_counter()
        for i in range(args.evals):  # interleaved, so that a machine slowing down slows both alike
            options = engine.StudyOptions(tmp / "study", workers=args.workers, budget=i + 1, reps=args.reps)
            done = len(protocols)
            engine.Study(spec, options, evaluate=timed, on_eval_start=on_eval_start, on_eval_end=on_eval_end).run()
            for k, (protocol, reps) in enumerate(protocols[done:]):  # the same protocols, as `scooplab run` runs them
                t1 = time.perf_counter()
                pool.run(protocol, tmp / f"run{done + k}", workers=args.workers, reps=reps, rerun="none")
                run_s.append(time.perf_counter() - t1)
        total_study = time.perf_counter() - t0 - sum(run_s)
        n = sum(1 for _ in (tmp / "run0" / "trials").glob("*.mcap"))
        ms, mr, mi = (statistics.median(x) for x in (whole, run_s, inner))
        print(f"study {spec.name}: {len(whole)} evaluations of {n} trials, -j {args.workers}; "
              f"{total_study:.1f} s in all (storage set-up included)")
        print(f"  an evaluation through the study: median {ms:.2f} s (of it the runner {mi:.2f} s, the trial "
              f"index and objective {ms - mi:.3f} s)")
        print(f"  the same protocol run as scooplab run does: median {mr:.2f} s")
        print(f"  study / run = {ms / mr:.3f} (overhead {100 * (ms / mr - 1):+.1f} %); "
              f"per trial {ms / n * 1000:.0f} ms in the study")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
