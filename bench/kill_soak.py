"""kill -9 soak (a benchmark script, and the body of the bounded test in tests/test_crash_safety.py).

`scooplab run -j 2` is started in its own process group and killed with SIGKILL (driver, forkserver and
workers at once) at random moments of a seeded RNG, then resumed by the same command, N times; a last run
finishes it. A quarter of the kills come at a uniform moment of the first 2 s (start-up, the resume's
integrity check, the pool start), the others once a random share of the trials still to run has finished
(0.2-1.8 times an even slice per kill left), then either a uniform 0-0.3 s later (any phase of the trials in
flight) or, for a third of them, the moment a trial file is seen being written (a temporary file exists: the
commit's write, fsync or rename is under way); so every kill lands before the run ends, whatever the load.

Checked after every kill: every trial file under its final name passes the deep integrity check (the atomic
commit: nothing partial under a final name), and no finished trial has gone (finished trials are kept). After
every third kill (the 2nd, 5th, ...) one finished trial file is then cut short at a random length, as a damaged
copy would be: the resume must set it aside in trials/quarantine/ and run that trial again.
Checked at the end, against an uninterrupted reference run of the same command: the finished trial ids are
exactly the protocol's, one file each, under the name its id maps to (none duplicated, none foreign); every
file passes `check_trial(deep=True)`; the run index counts exactly those (nothing set aside in
trials/quarantine/ is counted) and reports no problem; each trial's outcome and reason equal the reference's;
for a sample, every channel (ticks and values, bit for bit) and every event equal the reference's.

Prints "kill -9 survival: K/K kills, N/N trials exact" and the timings; exit status 0 only if everything held.

Usage:
    python bench/kill_soak.py                 # protocols/tactile/quick.toml --reps 4: 336 trials, 10 kills
    python bench/kill_soak.py --kills 25 --seed 3 --keep /tmp/soak
    python bench/kill_soak.py --protocol my.toml --reps 2 --kills 5
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # run from a checkout without installing
    sys.path.insert(0, str(ROOT))

from scooplab.log.mcap_io import check_trial, read_meta, read_trial  # noqa: E402
from scooplab.protocol import load  # noqa: E402
from scooplab.report.index import load_index  # noqa: E402
from scooplab.runner.run_dir import trial_path  # noqa: E402

DEFAULT_PROTOCOL = ROOT / "protocols" / "tactile" / "quick.toml"


@dataclass
class Soak:
    """The outcome of a soak: counts, timings and every problem found (empty when all held)."""

    total: int = 0                 # trials in the protocol
    kills: int = 0                 # SIGKILLs delivered (attempts that ended before their kill are not kills)
    survived: int = 0              # kills after which the run directory was sound
    exact: int = 0                 # trials finished once, intact, with the reference's outcome and reason
    sampled: int = 0               # trials compared bit for bit with the reference
    mid_write: int = 0             # kills that left a temporary (partial) trial file behind
    damaged: int = 0               # finished files cut short on purpose between two runs
    quarantined: int = 0           # files set aside in trials/quarantine/ by the resumes
    reference_s: float = 0.0
    soak_s: float = 0.0
    attempts: list[tuple[float, int]] = field(default_factory=list)  # (kill delay s, trials finished by then)
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems and self.survived == self.kills and self.exact == self.total

    def lines(self) -> list[str]:
        gained = [n for _, n in self.attempts]
        return [
            f"kill -9 survival: {self.survived}/{self.kills} kills, {self.exact}/{self.total} trials exact",
            f"  {self.sampled} trials bit-identical to the reference (channels and events); "
            f"{self.mid_write} kills caught a trial file being written; {self.damaged} files damaged on purpose, "
            f"{self.quarantined} set aside in quarantine, none counted",
            f"  reference run {self.reference_s:.1f} s; soak {self.soak_s:.1f} s in {len(self.attempts) + 1} runs "
            f"(kill delays {min((d for d, _ in self.attempts), default=0):.2f}-"
            f"{max((d for d, _ in self.attempts), default=0):.2f} s, finished trials after each kill: {gained})",
            *(f"  PROBLEM: {p}" for p in self.problems),
        ]


def _command(protocol: Path, run_dir: Path, reps: int | None, workers: int) -> list[str]:
    cmd = [sys.executable, "-m", "scooplab.cli", "run", str(protocol), "-o", str(run_dir), "-j", str(workers),
           "--rerun", "none", "--no-report"]
    return cmd + (["--reps", str(reps)] if reps else [])


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


def _group_alive(pgid: int) -> bool:
    """Whether any process of group `pgid` still runs (zombies, reaped or not, do not count)."""
    proc = Path("/proc")
    if not proc.is_dir():
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return False
        return True
    for stat in proc.glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if fields[0] != "Z" and int(fields[2]) == pgid:
            return True
    return False


def _count(trials: Path) -> int:
    try:
        return sum(1 for e in os.scandir(trials) if e.name.endswith(".mcap") and not e.name.startswith("."))
    except FileNotFoundError:
        return 0


def _writing(trials: Path) -> bool:
    try:
        return any(e.name.startswith(".") and ".mcap.tmp" in e.name for e in os.scandir(trials))
    except FileNotFoundError:
        return False


def _run_and_kill(cmd: list[str], trials: Path, at_s: float | None, at_count: int, jitter_s: float | None, log
                  ) -> float | None:
    """Run `cmd` in a new process group and SIGKILL the whole group `at_s` s after the start or, with `at_s`
    None, once `trials` holds `at_count` finished files: `jitter_s` later, or (`jitter_s` None) as soon as a
    trial file is being written (within 3 s). Returns the moment of the kill (s after the start), None if the
    run ended first."""
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=_env(), start_new_session=True)
    while proc.poll() is None:
        now = time.monotonic() - t0
        if at_s is not None and now >= at_s:
            break
        if at_s is None and _count(trials) >= at_count:
            if jitter_s is not None:
                time.sleep(jitter_s)
                break
            until = time.monotonic() + 3.0
            while not _writing(trials) and time.monotonic() < until and proc.poll() is None:
                time.sleep(0.0002)
            break
        if now > 900:
            raise RuntimeError(f"{' '.join(cmd)}: no kill moment within 900 s")
        time.sleep(0.005)
    if proc.poll() is not None:
        return None
    os.killpg(proc.pid, signal.SIGKILL)
    moment = time.monotonic() - t0
    proc.wait()
    deadline = time.monotonic() + 10
    while _group_alive(proc.pid):  # the workers must be gone before anything looks at (or resumes) the run
        if time.monotonic() > deadline:
            raise RuntimeError(f"processes of group {proc.pid} survived SIGKILL")
        time.sleep(0.01)
    return moment


def _run_to_end(cmd: list[str], log) -> None:
    r = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, env=_env(), timeout=3600)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {r.returncode}")


def _same_trial(a, b) -> str:
    """"" when two logs of a trial hold the same channels (bit for bit) and events, else what differs."""
    if a.channels.keys() != b.channels.keys():
        return "different channels"
    for name, ca in a.channels.items():
        cb = b.channels[name]
        if ca.fields != cb.fields or not np.array_equal(ca.tick, cb.tick):
            return f"channel {name}: different fields or ticks"
        if not np.array_equal(ca.values.view(np.uint64), cb.values.view(np.uint64)):
            return f"channel {name}: values differ"
    if [(e.tick, e.kind, e.detail) for e in a.events] != [(e.tick, e.kind, e.detail) for e in b.events]:
        return "events differ"
    return ""


def soak(protocol: Path, kills: int, *, reps: int | None = None, seed: int = 0, workers: int = 2,
         work: Path, sample: int = 20, say=print) -> Soak:
    """Run the soak in `work` (reference/ and soak/ run directories, logs/); see the module docstring."""
    rng = np.random.default_rng(seed)
    specs = load(protocol).trials(reps)
    expected = {s.trial_id for s in specs}
    out = Soak(total=len(specs))
    ref_dir, run_dir, logs = work / "reference", work / "soak", work / "logs"
    logs.mkdir(parents=True, exist_ok=True)

    t0 = time.perf_counter()
    with open(logs / "reference.log", "wb") as log:
        _run_to_end(_command(protocol, ref_dir, reps, workers), log)
    out.reference_s = time.perf_counter() - t0
    say(f"reference: {len(specs)} trials in {out.reference_s:.1f} s")

    cmd = _command(protocol, run_dir, reps, workers)
    trials = run_dir / "trials"
    finished: set[str] = set()
    damaged: set[str] = set()
    t0 = time.perf_counter()
    for k in range(kills):
        remaining = len(expected) - len(finished)
        early = rng.uniform() < 0.25
        at_s = float(rng.uniform(0.05, 2.0)) if early else None
        if remaining < 2:  # no share of one trial to wait for: a moment of the start-up (which takes > 1 s)
            at_s = float(rng.uniform(0.05, 1.0))
        share = rng.uniform(0.2, 1.8) / (kills - k + 1)  # about even slices of what is left, for the kills left
        at_count = len(finished) + max(1, min(remaining - 1, int(share * remaining)))
        jitter = float(rng.uniform(0.0, 0.3)) if rng.uniform() < 2 / 3 else None
        with open(logs / f"attempt-{k:03d}.log", "wb") as log:
            delay = _run_and_kill(cmd, trials, at_s, at_count, jitter, log)
        if delay is None:
            say(f"attempt {k}: the run ended before its kill; no more kills")
            break
        out.kills += 1
        names = {p.name for p in trials.glob("*.mcap")} if trials.is_dir() else set()
        bad = [n for n in sorted(names - damaged) if not check_trial(trials / n)[0]]
        lost = finished - names
        if any(trials.glob(".*.mcap.tmp*")):
            out.mid_write += 1
        if bad:
            out.problems.append(f"kill {k} at {delay:.2f} s: {len(bad)} final-named files fail the check: {bad[:3]}")
        if lost:
            out.problems.append(f"kill {k} at {delay:.2f} s: finished trials vanished: {sorted(lost)[:3]}")
        if not bad and not lost:
            out.survived += 1
        finished = names
        if k % 3 == 1 and finished:  # a damaged file under a final name: to be set aside, never counted
            victim = sorted(finished)[int(rng.integers(len(finished)))]
            size = (trials / victim).stat().st_size
            os.truncate(trials / victim, int(rng.integers(0, size)))
            damaged.add(victim)
            finished = finished - {victim}
        out.attempts.append((delay, len(finished)))
        say(f"kill {k}: SIGKILL at {delay:.2f} s, {len(finished)}/{len(expected)} trials finished")
    with open(logs / "final.log", "wb") as log:
        _run_to_end(cmd, log)
    out.soak_s = time.perf_counter() - t0

    # -- the end state
    quarantine = trials / "quarantine"
    set_aside = [p.name for p in quarantine.iterdir()] if quarantine.is_dir() else []
    out.quarantined, out.damaged = len(set_aside), len(damaged)
    for name in sorted(damaged):
        if not any(a.startswith(f"{name}.") for a in set_aside):
            out.problems.append(f"{name}: damaged on purpose, but not set aside in trials/quarantine/")
    files = sorted(trials.glob("*.mcap"))
    ids: dict[str, list[Path]] = {}
    for path in files:
        try:
            ids.setdefault(read_meta(path)["trial_id"], []).append(path)
        except Exception as e:  # any unreadable file is a problem to report, not a crash
            out.problems.append(f"{path.name}: unreadable ({e})")
    dup = {i: p for i, p in ids.items() if len(p) > 1}
    if dup:
        out.problems.append(f"{len(dup)} trials have more than one file, e.g. {next(iter(dup))}")
    if set(ids) - expected:
        out.problems.append(f"{len(set(ids) - expected)} files of trials not in the protocol")
    if expected - set(ids):
        out.problems.append(f"{len(expected - set(ids))} trials missing, e.g. {sorted(expected - set(ids))[0]}")
    df, index_problems = load_index(run_dir, use_cache=False)
    out.problems += [f"index: {p}" for p in index_problems]
    if len(df) != len(expected) or set(df["trial_id"]) != expected:
        out.problems.append(f"the run index counts {len(df)} trials, the protocol has {len(expected)}")
    if len(df) and df["path"].str.contains("quarantine").any():
        out.problems.append("the run index counts a quarantined file")
    for trial_id in sorted(expected & set(ids)):
        path = ids[trial_id][0]
        ref = trial_path(ref_dir, trial_id)
        ok, reason = check_trial(path)
        if not ok:
            out.problems.append(reason)
            continue
        if path != trial_path(run_dir, trial_id) or len(ids[trial_id]) != 1:
            continue
        mine, theirs = read_meta(path), read_meta(ref)
        if (mine["outcome"], mine["reason"], mine["seed"]) != (theirs["outcome"], theirs["reason"], theirs["seed"]):
            out.problems.append(f"{trial_id}: {mine['outcome']} ({mine['reason']}), reference "
                                f"{theirs['outcome']} ({theirs['reason']})")
            continue
        out.exact += 1
    chosen = rng.choice(sorted(expected & set(ids)), size=min(sample, len(expected & set(ids))), replace=False)
    for trial_id in chosen.tolist():
        diff = _same_trial(read_trial(trial_path(run_dir, trial_id)), read_trial(trial_path(ref_dir, trial_id)))
        if diff:
            out.problems.append(f"{trial_id}: {diff} from the reference")
        else:
            out.sampled += 1
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--protocol", type=Path, default=DEFAULT_PROTOCOL)
    ap.add_argument("--reps", type=int, default=4, help="repetitions per condition (0: the protocol's own)")
    ap.add_argument("--kills", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0, help="seed of the kill moments and of the bit-for-bit sample")
    ap.add_argument("-j", "--workers", type=int, default=2)
    ap.add_argument("--sample", type=int, default=20, help="trials compared bit for bit with the reference")
    ap.add_argument("--keep", type=Path, default=None, help="work here and keep it (default: a temporary dir)")
    args = ap.parse_args()
    work = args.keep or Path(tempfile.mkdtemp(prefix="kill-soak-"))
    if args.keep and any(work.glob("*")):
        sys.exit(f"{work}: not empty")
    try:
        result = soak(args.protocol, args.kills, reps=args.reps or None, seed=args.seed, workers=args.workers,
                      work=work, sample=args.sample)
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)
    print("\n".join(result.lines()))
    sys.exit(0 if result.ok else 1)


if __name__ == "__main__":
    main()
