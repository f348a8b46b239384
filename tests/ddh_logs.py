"""Small logs in the three layouts of the paper A authors' logger, written by the tests (the authors' repository has
no licence: its files are not copied here), and a run directory of them imported as the shipped trace study
expects its reference (`runs/authors-scoops`, labelled with the authors' commits)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

PRESCOOP = {"L0": 26.88, "L1": -16.42, "R0": -12.34, "R1": 62.67}   # deg, hss_domino_fast's prescoop pose
GRASP = {"L0": 29.75, "L1": 1.78, "R0": -29.75, "R1": -1.78}


def _clock(n: int, seed: int = 0) -> list[int]:
    rng = np.random.default_rng(seed)
    return [int(v) for v in np.cumsum(np.r_[0, rng.integers(5, 30, n - 1)])]  # irregular ms, as the logger's


def _angles(t: list[int], t_col: int) -> dict[str, list[float]]:
    out = {}
    for a in PRESCOOP:
        k = np.clip((np.asarray(t) - t_col) / 150.0, 0.0, 1.0)
        out[a] = list(PRESCOOP[a] + k * (GRASP[a] - PRESCOOP[a]))
        out[f"{a}_cmd"] = [PRESCOOP[a] if v < t_col + 8 else GRASP[a] for v in t]
    return out


def _stiff(t, t_col):
    return ({"L_stiff": [30 if v < t_col else (50 if v < t_col + 200 else 100) for v in t],
             "R_stiff": [60 if v < t_col + 8 else (80 if v < t_col + 200 else 100) for v in t]})


def samples_log(n=40) -> bytes:
    t = [1643108777834 + v for v in _clock(n, 1)]
    cols = _angles([v - t[0] for v in t], 500)
    return json.dumps([{**{k: cols[k][i] for k in cols}, "phi": -4.36, "t": t[i]} for i in range(n)]).encode()


def columns_log(n=40) -> bytes:
    t = _clock(n, 2)
    return json.dumps({**_angles(t, 500), **_stiff(t, 500), "psi": [55.6] * n, "t": t, "t_cmd": [t[n // 2]]}).encode()


def columns_arm_log(n=60, spd_on_t2=False, seed=3) -> bytes:
    t, t2, t3 = _clock(n, seed), _clock(12, seed + 1), _clock(30, seed + 2)
    t_col = t[n // 2]
    vz = [-0.4 if v < t_col else min(0.4, -0.4 + (v - t_col) * 0.004) for v in (t2 if spd_on_t2 else t)]
    doc = {"t": t, **_stiff(t, t_col), **_angles(t, t_col), "UR_Z_SPD": vz, "t2": t2,
           "UR_Z": [0.25 - 0.001 * i for i in range(12)], "t3": t3, "psi": [55.5] * 30, "t_col": [t_col],
           "cmd_spd": [0, 0, -0.4, -0.4, 0.4, 0.4, 0, 0], "cmd_t": [0, 130, 330, t_col, t_col + 100, t_col + 600,
                                                                   t_col + 680, t[-1]]}
    return json.dumps(doc).encode()



FIT_COMMITS = ("673301a", "8d4838b", "bb5c4e2", "930ed59")
HELD_COMMIT = "21c0f80"


def authors_like_run(root: Path, held_shift_deg: float = 0.0) -> Path:
    """root/runs/authors-scoops: one synthetic log per fit commit and one held out, at the authors' settings (the
    shipped domino-logged protocol's), imported with the labels the shipped study's fit filters match."""
    from click.testing import CliRunner

    from scooplab.cli import main

    src = root / "logs"
    src.mkdir(parents=True, exist_ok=True)
    paths, labels = [], []
    for i, commit in enumerate((*FIT_COMMITS, HELD_COMMIT)):
        doc = json.loads(columns_arm_log(60, seed=10 + i))
        if commit == HELD_COMMIT and held_shift_deg:
            for a in PRESCOOP:
                doc[a] = [v + held_shift_deg for v in doc[a]]
        p = src / f"{commit}.json"
        p.write_text(json.dumps(doc))
        paths.append(str(p))
        labels += ["--source", f"JS-RML/high_speed_scooping@{commit}:media/plot_light/data.json"]
    run = root / "runs" / "authors-scoops"
    r = CliRunner().invoke(main, ["import", "ddh-logger", *paths, "-o", str(run), "--set", "object=domino_block",
                                  *labels])
    assert r.exit_code == 0, r.output
    return run
