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
import tempfile
import time
from pathlib import Path

from scooplab.cli import embedded_protocol
from scooplab.protocol import load as load_protocol
from scooplab.runner import pool
from scooplab.study import engine
from scooplab.study.spec import load


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("study", nargs="?", type=Path, default=embedded_protocol("studies/tactile-calibrate-small.toml"))
    ap.add_argument("--evals", type=int, default=5)
    ap.add_argument("-j", "--workers", type=int, default=2)
    args = ap.parse_args()
    spec = load(args.study)
    tmp = Path(tempfile.mkdtemp(prefix="bench-study-"))
    inner: list[float] = []

    def timed(protocol, run_dir, reps, options, on_start=None, on_progress=None):
        t0 = time.perf_counter()
        out = engine.run_evaluation(protocol, run_dir, reps, options)
        inner.append(time.perf_counter() - t0)
        return out

    study_s, run_s = [], []
    try:
        options = engine.StudyOptions(tmp / "study", workers=args.workers, budget=1)
        for i in range(args.evals):
            options.budget = i + 1
            t0 = time.perf_counter()
            engine.Study(spec, options, evaluate=timed).run()
            study_s.append(time.perf_counter() - t0)
            derived = sorted((tmp / "study" / "evals").iterdir())[-1] / "protocol.toml"
            protocol = load_protocol(derived)
            t0 = time.perf_counter()
            pool.run(protocol, tmp / f"run{i}", workers=args.workers, rerun="none")
            run_s.append(time.perf_counter() - t0)
        n = sum(1 for _ in (tmp / "run0" / "trials").glob("*.mcap"))
        ms, mr, mi = (statistics.median(x) for x in (study_s, run_s, inner))
        print(f"study {spec.name}: {args.evals} evaluations of {n} trials, -j {args.workers}")
        print(f"  evaluation through the study: median {ms:.2f} s (the runner inside it {mi:.2f} s)")
        print(f"  the same protocol, pool.run:  median {mr:.2f} s")
        print(f"  study / run = {ms / mr:.3f}  (overhead {100 * (ms / mr - 1):+.1f} %); outside the runner "
              f"{ms - mi:.3f} s per evaluation ({100 * (ms - mi) / ms:.1f} % of it)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
