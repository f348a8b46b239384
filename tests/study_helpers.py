"""Shared by the study tests: a small base protocol and study files written on the fly, a synthetic trial index
(the report's Table I code reads it as it reads a run's), and `scooplab tune` in a subprocess."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parents[1]
QUICK = REPO / "scooplab" / "protocols" / "tactile" / "quick.toml"
STUDIES = REPO / "scooplab" / "protocols" / "studies"

# A paper B protocol with a comment in each place tomlkit keeps one; two blocks, offsets 0 (fit) and 46 (held out)
BASE = """\
# the base's own comment: its reasoning
[protocol]
name = "base"
paper = "B"
scene = "tactile_ball"
seed = 7

[noise]
ball_speed_scale = { normal = [1.0, 0.02] }   # launch speed error

[[conditions]]
controller = "predictive"
lead_time_s = [0.17, 0.04]
ball_speed_m_s = 0.8955
offset_mm = [0.0, 46.0]
repetitions = 3             # per combination

[[conditions]]
controller = "reactive"
ball_speed_m_s = 0.8955
offset_mm = [0.0, 46.0]
"""

def study_text(name: str, kind: str, space: str, select: str, *, protocol: str = "base.toml", seed: int = 1,
               budget: int = 2, reps: int = 2, tail: str = "") -> str:
    """A study file: [study] (random sampler), [space], [select], then `tail` (more tables)."""
    return f"""\
[study]
name = "{name}"
kind = "{kind}"
protocol = "{protocol}"
seed = {seed}
budget = {budget}
sampler = "random"
repetitions = {reps}

[space]
{space}

[select]
{select}
{tail}"""


TUNE = study_text("s", "tune", "finger_delay_s = { uniform = [0.0, 0.1] }", 'controller = "reactive"')
CALIBRATE = study_text("c", "calibrate", "joint_speed_rad_s = { uniform = [2.0, 6.0] }", "ball_speed_m_s = 0.8955",
                       tail='\n[reference]\nsource = "paper"\nfit = [{ speed_m_s = 0.8955, offset_mm = 0 }]\n')


def write_study(directory: Path, text: str, base: str = BASE, name: str = "s.toml") -> Path:
    """The study file `text` in `directory`, beside the base protocol base.toml it names."""
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "base.toml").write_text(base)
    path = directory / name
    path.write_text(text)
    return path


def line_of(text: str, start: str) -> int:
    """The 1-based number of the first line of `text` that starts with `start`."""
    return next(i for i, line in enumerate(text.split("\n"), 1) if line.startswith(start))


def trial_rows(protocol, reps: int | None, outcome_of) -> pd.DataFrame:
    """A synthetic trial index of `protocol` (as `scooplab.report.load_index` gives a run's), one row per trial,
    its outcome `outcome_of(spec)`."""
    rows = []
    for spec in protocol.trials(reps):
        p = spec.params
        rows.append({"trial_id": spec.trial_id, "paper": protocol.paper, "controller": spec.controller,
                     "ball_speed_m_s": p["ball_speed_m_s"], "offset_mm": p["offset_mm"],
                     "lead_time_s": p["lead_time_s"] if spec.controller == "predictive" else float("nan"),
                     "rep": spec.rep, "outcome": outcome_of(spec)})
    return pd.DataFrame(rows)


def scooplab(*args: str, **kwargs) -> subprocess.Popen:
    """`scooplab ARGS` in a new process group (so that a kill reaches its workers), output to a pipe."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([sys.executable, "-m", "scooplab", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True, env=env, cwd=REPO,
                            **kwargs)


def quick_study(directory: Path, name: str, budget: int, reps: int, offsets: str = "[0.0, 23.0]") -> Path:
    """A tune study of the quick paper B protocol's reactive trials at 0.8955 m/s (the fastest there are)."""
    path = directory / f"{name}.toml"
    path.write_text(study_text(name, "tune", "finger_delay_s = { uniform = [0.0, 0.1] }",
                               f'controller = "reactive"\nball_speed_m_s = 0.8955\noffset_mm = {offsets}',
                               protocol=str(QUICK), seed=3, budget=budget, reps=reps))
    return path


def load_optuna(study_dir: Path, name: str):
    import optuna

    from scooplab.study.engine import default_storage, open_storage

    return optuna.load_study(study_name=name, storage=open_storage(default_storage(study_dir)))


def open_new_storages_with(other: str, here: Path, me: str, rounds: int = 3, alive=lambda: True) -> None:
    """Open a new SQLite storage each round at the moment `other` does (a barrier of files in `here`)."""
    from scooplab.study.engine import open_storage

    for r in range(rounds):
        (here / f"ready-{r}-{me}").touch()
        deadline = time.monotonic() + 60
        while not (here / f"ready-{r}-{other}").exists():
            if time.monotonic() > deadline or not alive():
                raise SystemExit(f"round {r}: {other} never came (it failed)")
            time.sleep(0.0005)
        open_storage(f"sqlite:///{here / f'study-{r}.db'}")
