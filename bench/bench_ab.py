"""A/B against a pinned build: both builds timed on the same trials in one run, interleaved (a benchmark).

    python bench/bench_ab.py [REF] [--rounds 2] [--only b|a] [--force] [--out results/bench_ab.txt]

REF (default ef676b0, the build whose timings set issue 24's goals) and this checkout's HEAD are each built from git
(`git archive`) into a temporary virtual environment of their own (sharing this interpreter's installed
dependencies, `--system-site-packages`; each package itself installed, not editable), so both run as installed
code with their own shipped protocols and default outputs. Workloads, each run by `scooplab run ... --no-report`
into a fresh directory:

* paper B: its protocols/tactile/table1.toml at one repetition per condition (156 trials), -j 1 and -j 2;
* paper A: its full protocols/scooping/table1.toml, -j 1 and -j 2;
* HEAD's physics floor: each paper's workload again in-process (-j 1), PyBullet's ``stepSimulation`` timed: no
  build can run those steps in less than their own time, so (that time / 2) / REF's -j 2 time bounds the -j 2 ratio
  from below (2 workers, perfect efficiency, nothing but the steps), whatever else is made faster;
* HEAD's logging overhead: 60 paper B trials in-process, without writing and then writing their MCAP files;
* HEAD's `scooplab report` over bench/bench_report.py's synthetic 15,600-trial run (when built): cold and warm.

Before timing, each build runs paper A's smoke protocol once (numba compiles HEAD's axis law on first use and caches
it, as after a user's first run).

Per round, every workload runs once per build, the builds alternating (REF first in even rounds); the faster of
each build's rounds is kept. Printed and written to --out: each time, the ratio HEAD / REF beside its goal, and
HEAD's 2-worker efficiency (t1 / (2 t2)). The machine must be idle (`load_guard`): absolute times move with the
machine, the ratios much less, and neither holds beside other work.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_report import drop_os_cache  # noqa: E402
from load_guard import add_force_option, check_idle  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
REF = "ef676b0"
GOALS = {("B", 2): 0.45, ("A", 2): 0.53}  # HEAD / REF time, at -j 2 (issue 24)
EFFICIENCY_GOAL = 0.9
LOGGING_GOAL = 0.10  # MCAP writing against logging off, paper B (issue 11)
REPORT_RUN = Path("/tmp/scooplab-bench-report/run")  # bench/bench_report.py's synthetic 15,600-trial run
REPORT_GOALS = {"cold": 60.0, "warm": 5.0}  # s, `scooplab report` over 15,600 trials (issue 24)
LOGGING_TRIALS = 60
# HEAD's logging overhead, in HEAD's own environment: the first LOGGING_TRIALS of paper B's table1 in-process (one
# warm-up trial first), timed without writing, then their MCAP files written (what `scooplab run` adds per trial)
LOGGING_CODE = """
import sys, tempfile, time
from pathlib import Path
from scooplab.cli import embedded_protocol
from scooplab.log.mcap_io import write_trial
from scooplab.protocol import load
from scooplab.runner.trial import run_trial
table1 = load(embedded_protocol("tactile/table1.toml"))
specs = table1.trials(reps=1)[::2][:int(sys.argv[1])]
run_trial(table1, specs[0])
t0 = time.perf_counter()
logs = [run_trial(table1, s) for s in specs]
t_off = time.perf_counter() - t0
with tempfile.TemporaryDirectory() as tmp:
    t0 = time.perf_counter()
    for lg in logs:
        write_trial(Path(tmp) / (lg.trial_id + ".mcap"), lg)
    t_mcap = time.perf_counter() - t0
print(t_off, t_mcap)
"""
WORKLOADS = {"B": ("tactile/table1.toml", 1), "A": ("scooping/table1.toml", None)}  # protocol, --reps
# HEAD's physics floor: one workload in-process (-j 1, default outputs), pybullet.stepSimulation timed (patched
# before scooplab imports it; the wrapper's own ~0.3 us a call is counted too, < 0.5 % of a step)
FLOOR_CODE = """
import sys, tempfile, time
from pathlib import Path
import pybullet
step, spent = pybullet.stepSimulation, [0.0, 0]
def timed(*args, **kwargs):
    t0 = time.perf_counter()
    try:
        return step(*args, **kwargs)
    finally:
        spent[0] += time.perf_counter() - t0
        spent[1] += 1
pybullet.stepSimulation = timed
from scooplab.cli import embedded_protocol
from scooplab.protocol import load
from scooplab.runner import pool
protocol = load(embedded_protocol(sys.argv[1]))
with tempfile.TemporaryDirectory() as tmp:
    t0 = time.perf_counter()
    pool.run(protocol, Path(tmp) / "run", workers=1, reps=int(sys.argv[2]) if sys.argv[2] != "-" else None)
    wall = time.perf_counter() - t0
print(wall, spent[0], spent[1])
"""


def build(rev: str, where: Path) -> Path:
    """A virtual environment with scooplab at `rev` installed; returns its `scooplab` executable."""
    src = where / f"src-{rev}"
    src.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    venv = where / f"venv-{rev}"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True)
    # --ignore-installed: the interpreter's own scooplab (often an editable checkout) must not satisfy it
    subprocess.run([str(venv / "bin" / "pip"), "install", "-q", "--no-deps", "--no-build-isolation",
                    "--ignore-installed", str(src)], check=True)
    exe = venv / "bin" / "scooplab"
    where = protocol_of(exe, "")
    if not where.startswith(str(venv)):
        raise SystemExit(f"Error: the {rev} build imports scooplab from {where}, not from its own environment")
    return exe


def protocol_of(exe: Path, name: str) -> str:
    code = f"import scooplab, pathlib; print(pathlib.Path(scooplab.__file__).parent / 'protocols' / {name!r})"
    # from the environment's own directory: `python -c` puts the working directory first on sys.path, and a
    # checkout's would shadow the build under test
    return subprocess.run([str(exe.parent / "python"), "-c", code], capture_output=True, text=True, check=True,
                          cwd=exe.parent).stdout.strip()


def time_run(exe: Path, protocol: str, extra: list[str], workers: int, out: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run([str(exe), "run", protocol, "-o", str(out), "-j", str(workers), "--no-report", *extra],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=exe.parent)
    return time.perf_counter() - t0


def warm(exe: Path, tmp: Path) -> None:
    """Run paper A's smoke protocol once: numba compiles the axis law on first use and caches it in the build's
    environment, as on a user's machine after the first run."""
    time_run(exe, protocol_of(exe, "scooping/smoke.toml"), reps_args(1), 1, tmp / f"warm-{exe.parent.parent.name}")


def reps_args(reps: int | None) -> list[str]:
    return [] if reps is None else ["--reps", str(reps)]


def physics_floor(exe: Path, paper: str) -> tuple[float, float, int]:
    """(wall s, seconds inside PyBullet's stepSimulation, steps) of `paper`'s workload in-process."""
    name, reps = WORKLOADS[paper]
    out = subprocess.run([str(exe.parent / "python"), "-c", FLOOR_CODE, name, "-" if reps is None else str(reps)],
                         capture_output=True, text=True, check=True, cwd=exe.parent).stdout.split()
    return float(out[-3]), float(out[-2]), int(out[-1])


def logging_overhead(exe: Path) -> tuple[float, float]:
    """(seconds without writing, seconds writing the MCAP files) of LOGGING_TRIALS paper B trials, in-process."""
    out = subprocess.run([str(exe.parent / "python"), "-c", LOGGING_CODE, str(LOGGING_TRIALS)], capture_output=True,
                         text=True, check=True, cwd=exe.parent).stdout.split()
    return float(out[0]), float(out[1])


def report_times(exe: Path, run: Path) -> dict[str, float]:
    """HEAD's `scooplab report RUN` wall time: cold (no index cache, no kept figures or tests, the OS page cache
    dropped when root) and warm (run again at once, the faster of two)."""
    from scooplab.report.figure_cache import CACHE_NAME as FIGURES
    from scooplab.report.index import CACHE_NAME as INDEX
    from scooplab.report.stats_memo import MEMO_NAME as TESTS

    def once() -> float:
        t0 = time.perf_counter()
        subprocess.run([str(exe), "report", str(run)], check=True, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL, cwd=exe.parent)
        return time.perf_counter() - t0

    for cache in (run / INDEX, run / "report" / FIGURES, run / "report" / TESTS):
        cache.unlink(missing_ok=True)
    dropped = drop_os_cache()
    cold = once()
    return {"cold": cold, "warm": min(once(), once()), "dropped": dropped}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ref", nargs="?", default=REF)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--only", choices=("a", "b"), help="one paper's workloads only")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "bench_ab.txt")
    ap.add_argument("--report-run", type=Path, default=REPORT_RUN,
                    help="the synthetic 15,600-trial run of bench/bench_report.py (default %(default)s)")
    add_force_option(ap)
    args = ap.parse_args()
    mark = check_idle(args.force)
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                          check=True).stdout.strip()
    papers = [args.only.upper()] if args.only else ["B", "A"]
    with tempfile.TemporaryDirectory(prefix="scooplab-ab-") as tmp:
        tmp = Path(tmp)
        exes = {args.ref: build(args.ref, tmp), head: build(head, tmp)}
        for exe in exes.values():
            warm(exe, tmp)
        best: dict[tuple[str, str, int], float] = {}
        floor: dict[str, tuple[float, float, int]] = {}
        for rnd in range(args.rounds):
            for paper in papers:
                for workers in (1, 2):
                    order = list(exes) if rnd % 2 == 0 else list(exes)[::-1]
                    for rev in order:
                        name, reps = WORKLOADS[paper]
                        out = tmp / f"run-{rev}-{paper}-{workers}-{rnd}"
                        t = time_run(exes[rev], protocol_of(exes[rev], name), reps_args(reps), workers, out)
                        n = len(list((out / "trials").glob("*.mcap")))
                        print(f"round {rnd}: paper {paper} -j {workers} {rev}: {t:.1f} s ({n} trials){mark}",
                              flush=True)
                        key = (rev, paper, workers)
                        best[key] = min(best.get(key, t), t)
                f = physics_floor(exes[head], paper)
                print(f"round {rnd}: paper {paper} physics floor {head}: {f[1]:.1f} s in {f[2]} steps of {f[0]:.1f} s"
                      f"{mark}", flush=True)
                floor[paper] = min(floor.get(paper, f), f, key=lambda r: r[1])
        logging = min((logging_overhead(exes[head]) for _ in range(args.rounds)), key=lambda r: r[1] / r[0])
        report = report_times(exes[head], args.report_run) if (args.report_run / "trials").is_dir() else None
    lines = [f"scooplab A/B: HEAD {head} against {args.ref}, the faster of {args.rounds} interleaved rounds, "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}{mark}"]
    for paper in papers:
        for workers in (1, 2):
            ref_t, cur_t = best[(args.ref, paper, workers)], best[(head, paper, workers)]
            goal = GOALS.get((paper, workers))
            verdict = f"  goal <= {goal:.2f}: {'met' if cur_t / ref_t <= goal else 'NOT met'}" if goal else ""
            lines.append(f"paper {paper} -j {workers}: {args.ref} {ref_t:7.1f} s  HEAD {cur_t:7.1f} s  ratio "
                         f"{cur_t / ref_t:.2f}{verdict}{mark}")
        wall, steps_s, n_steps = floor[paper]
        bound = steps_s / 2 / best[(args.ref, paper, 2)]
        goal = GOALS[(paper, 2)]
        lines.append(f"paper {paper} physics floor (HEAD, -j 1 in-process): PyBullet's steps {steps_s:.1f} s of "
                     f"{wall:.1f} s ({100 * steps_s / wall:.0f} %), {n_steps} steps, "
                     f"{1e6 * steps_s / n_steps:.0f} us a step; the -j 2 ratio cannot go below {bound:.2f} with "
                     "these steps"
                     f"{f' (goal {goal:.2f}: out of reach without fewer or cheaper steps)' if bound > goal else ''}"
                     f"{mark}")
        eff = best[(head, paper, 1)] / (2 * best[(head, paper, 2)])
        lines.append(f"paper {paper} 2-worker efficiency (HEAD): {eff:.2f}  goal >= {EFFICIENCY_GOAL}: "
                     f"{'met' if eff >= EFFICIENCY_GOAL else 'NOT met'}{mark}")
    over = logging[1] / logging[0]
    lines.append(f"logging overhead (HEAD, {LOGGING_TRIALS} paper B trials in-process): {logging[0]:.1f} s without "
                 f"writing, +{logging[1]:.2f} s writing MCAP = {100 * over:.1f} %  goal <= {100 * LOGGING_GOAL:.0f} %: "
                 f"{'met' if over <= LOGGING_GOAL else 'NOT met'}{mark}")
    if report is None:
        lines.append(f"report: not measured ({args.report_run} missing: build it with bench/bench_report.py)")
    else:
        for what in ("cold", "warm"):
            note = " (OS page cache dropped, no index cache)" if what == "cold" and report["dropped"] else \
                " (no index cache)" if what == "cold" else ""
            met = "met" if report[what] <= REPORT_GOALS[what] else "NOT met"
            lines.append(f"report over 15,600 trials, {what}{note} (HEAD): {report[what]:.1f} s  goal <= "
                         f"{REPORT_GOALS[what]:.0f} s: {met}{mark}")
    lines += [f"paper {p}: not run (--only)" for p in ("B", "A") if p not in papers]
    text = "\n".join(lines) + "\n"
    print(text)
    args.out.write_text(text)
    print(f"written: {args.out}")


if __name__ == "__main__":
    main()
