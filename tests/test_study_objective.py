"""The objectives: success rate (tune), the G statistic and the deviance on fit rows only (calibrate); held-out
rows never reach the objective, neither in the function nor in what Optuna is told."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from scooplab.study.objective import compare_rows, deviance, g_statistic, success_rate
from scooplab.study.reference import reference_rows, row_key, rows_of_trials
from scooplab.study.spec import Reference
from tests.study_helpers import study_text


def test_g_statistic_by_hand():
    # [[3, 7], [7, 3]]: every expected count is 5
    assert g_statistic(3, 10, 7, 10) == pytest.approx(2 * (2 * 3 * math.log(3 / 5) + 2 * 7 * math.log(7 / 5)))
    # [[0, 5], [5, 5]]: a zero cell adds nothing (0 ln 0 = 0); expected 5/3, 10/3 / 10/3, 20/3
    by_hand = 2 * (5 * math.log(5 / (10 / 3)) + 5 * math.log(5 / (10 / 3)) + 5 * math.log(5 / (20 / 3)))
    assert g_statistic(0, 5, 5, 10) == pytest.approx(by_hand)
    # [[1, 3], [20, 80]]: row totals 4 / 100, column totals 21 / 83 of 104
    e = [[4 * 21 / 104, 4 * 83 / 104], [100 * 21 / 104, 100 * 83 / 104]]
    by_hand = 2 * (1 * math.log(1 / e[0][0]) + 3 * math.log(3 / e[0][1]) + 20 * math.log(20 / e[1][0])
                   + 80 * math.log(80 / e[1][1]))
    assert g_statistic(1, 4, 20, 100) == pytest.approx(by_hand)
    assert g_statistic(20, 100, 1, 4) == pytest.approx(by_hand)  # symmetric in the two sides


def test_g_statistic_is_zero_for_equal_rates_and_empty_sides():
    assert g_statistic(2, 8, 5, 20) == pytest.approx(0.0, abs=1e-12)
    assert g_statistic(0, 4, 0, 9) == 0.0 and g_statistic(6, 6, 30, 30) == 0.0
    assert g_statistic(0, 0, 5, 10) == 0.0 and g_statistic(3, 10, 0, 0) == 0.0
    assert g_statistic(0, 10, 10, 10) > g_statistic(4, 10, 6, 10) > 0


def test_g_statistic_is_the_log_likelihood_ratio_of_scipy():
    from scipy.stats import chi2_contingency

    for s1, n1, s2, n2 in ((3, 10, 7, 10), (1, 4, 20, 100), (91, 106, 0, 3), (5, 9, 1, 2)):
        g, *_ = chi2_contingency([[s1, n1 - s1], [s2, n2 - s2]], correction=False, lambda_="log-likelihood")
        assert g_statistic(s1, n1, s2, n2) == pytest.approx(g)


def test_success_rate_counts_every_trial():
    trials = pd.DataFrame({"outcome": ["success", "failure", "error", "aborted", "broken", "success"]})
    rate, detail = success_rate(trials)
    assert rate == pytest.approx(2 / 6)
    assert detail["successes"] == 2 and detail["trials"] == 6
    assert (detail["n_error"], detail["n_aborted"], detail["n_broken"]) == (1, 1, 1)
    assert success_rate(pd.DataFrame({"outcome": ["error"] * 3}))[0] == 0.0
    assert success_rate(pd.DataFrame({"outcome": []}))[0] == 0.0


# -- the deviance ------------------------------------------------------------------------------------------
REF = [  # paper B rows: offset, speed, group, delay; successes, n
    {"offset_mm": 0, "speed_m_s": 0.8955, "group": "predictive", "delay_ms": 0, "successes": 94, "n": 101},
    {"offset_mm": 0, "speed_m_s": 0.8955, "group": "reactive", "delay_ms": None, "successes": 123, "n": 137},
    {"offset_mm": 46, "speed_m_s": 0.8955, "group": "predictive", "delay_ms": 0, "successes": 1, "n": 103},
    {"offset_mm": 46, "speed_m_s": 0.8955, "group": "reactive", "delay_ms": None, "successes": 88, "n": 137},
]
FIT = Reference("paper", ({"offset_mm": 0},))


def _sim(counts: dict[tuple, tuple]) -> list[dict]:
    return [{**{k: v for k, v in r.items() if k not in ("successes", "n")},
             "successes": counts[row_key("B", r)][0], "n": counts[row_key("B", r)][1], "errors": 0} for r in REF]


SIM = {(0, 0.8955, "predictive", 0): (5, 10), (0, 0.8955, "reactive", None): (2, 8),
       (46, 0.8955, "predictive", 0): (9, 10), (46, 0.8955, "reactive", None): (0, 8)}


def test_deviance_sums_the_fit_rows_only():
    total, detail = deviance("B", _sim(SIM), REF, FIT)
    assert total == pytest.approx(g_statistic(5, 10, 94, 101) + g_statistic(2, 8, 123, 137))
    assert detail == {"fit_rows": 2, "fit_rows_within_15pp": 0, "fit_rows_missing": 0, "fit_sim_trials": 18}
    every = sum(r["g"] for r in compare_rows("B", _sim(SIM), REF, FIT))
    assert every > total + 10  # the held-out rows would have weighed a lot
    assert [r["fit"] for r in compare_rows("B", _sim(SIM), REF, FIT)] == [True, True, False, False]


def test_held_out_rows_never_reach_the_deviance():
    base, _ = deviance("B", _sim(SIM), REF, FIT)
    altered = {**SIM, (46, 0.8955, "predictive", 0): (0, 10), (46, 0.8955, "reactive", None): (8, 8)}
    assert deviance("B", _sim(altered), REF, FIT)[0] == base
    poisoned = [r if r["offset_mm"] == 0 else {**r, "successes": "poison", "n": float("nan")} for r in _sim(SIM)]
    poisoned.append({"offset_mm": 46, "speed_m_s": 0.8955, "group": "psychic", "delay_ms": 999,
                     "successes": None, "n": -1})  # a row of no reference: dropped as a held-out one
    assert deviance("B", poisoned, REF, FIT)[0] == base
    held_out_only = [r for r in _sim(SIM) if r["offset_mm"] == 46]
    total, detail = deviance("B", held_out_only, REF, FIT)  # a fit row without trials: no fit, never a good one
    assert total == math.inf and detail["fit_rows_missing"] == 2


def test_rows_of_a_trial_index_are_table1_rows():
    trials = pd.DataFrame({
        "paper": "B", "controller": ["predictive"] * 3 + ["reactive"] * 3, "ball_speed_m_s": 0.8955,
        "offset_mm": [0.0, 0.0, 46.0, 0.0, 46.0, 46.0], "lead_time_s": [0.17, 0.17, 0.17] + [float("nan")] * 3,
        "outcome": ["success", "failure", "success", "error", "failure", "success"]})
    rows = {row_key("B", r): (r["successes"], r["n"], r["errors"]) for r in rows_of_trials("B", trials)}
    assert rows == {(0, 0.8955, "predictive", 0): (1, 2, 0), (46, 0.8955, "predictive", 0): (1, 1, 0),
                    (0, 0.8955, "reactive", None): (0, 0, 1), (46, 0.8955, "reactive", None): (1, 2, 0)}
    paper = {row_key("B", r): (r["successes"], r["n"]) for r in reference_rows("B", "paper")}
    assert len(paper) == 84 and paper[(46, 0.8955, "reactive", None)] == (88, 137)


# -- what Optuna is told ----------------------------------------------------------------------------------
CAL = study_text("heldout", "calibrate", "joint_speed_rad_s = { uniform = [2.0, 6.0] }", "ball_speed_m_s = 0.8955",
                 seed=11, budget=4, reps=4, tail="""
[fidelity]
repetitions = [2, 4]

[reference]
source = "paper"
fit = [{ offset_mm = 0, speed_m_s = 0.8955, delay_ms = [0, -133] },
       { offset_mm = 0, speed_m_s = 0.8955, group = "reactive" }]
""")


def _run_study(tmp_path, held_out):
    """Run CAL with a fake evaluation: its fit rows succeed on even repetitions whatever the value; its held-out
    rows (46 mm) follow `held_out(joint speed)`. Returns the Optuna study and the trial ids of each call."""
    from scooplab.study import engine
    from scooplab.study.spec import load
    from tests.study_helpers import load_optuna, trial_rows, write_study

    calls = []

    def fake(protocol, run_dir, reps, options, on_start=None, on_progress=None):
        def outcome(spec):
            if spec.params["offset_mm"] == 0.0:
                return "success" if spec.rep % 2 == 0 else "failure"
            return held_out(spec.params["joint_speed_rad_s"])

        trials = trial_rows(protocol, reps, outcome)
        calls.append((run_dir.name, reps, sorted(trials["trial_id"])))
        return trials, None

    spec = load(write_study(tmp_path, CAL))
    study_dir = tmp_path / "study"
    engine.Study(spec, engine.StudyOptions(study_dir), evaluate=fake).run()
    return load_optuna(study_dir, "heldout"), calls


def _fit_only(n: int) -> float:
    paper = {row_key("B", r): (r["successes"], r["n"]) for r in reference_rows("B", "paper")}
    keys = [(0, 0.8955, "predictive", 0), (0, 0.8955, "predictive", -133), (0, 0.8955, "reactive", None)]
    return sum(g_statistic(n // 2, n, *paper[k]) for k in keys)


def test_optuna_is_told_the_fit_rows_deviance_only(tmp_path):
    from optuna.trial import TrialState

    signal, calls = _run_study(tmp_path / "a", lambda speed: "success" if speed > 4.0 else "failure")
    speeds = [t.params["joint_speed_rad_s"] for t in signal.trials]
    assert min(speeds) < 4.0 < max(speeds)  # the held-out rows did change with the value
    assert [t.state for t in signal.trials] == [TrialState.COMPLETE] * 4
    for t in signal.trials:
        assert t.value == pytest.approx(_fit_only(4))
        assert t.intermediate_values == pytest.approx({0: _fit_only(2), 1: _fit_only(4)})
        assert t.user_attrs["fit_rows"] == 3 and t.user_attrs["fit_rows_missing"] == 0
    assert [c[1] for c in calls] == [2, None] * 4  # each evaluation: the first rung, then its own repetitions
    ids = {tuple(c[2]) for c in calls if c[1] is None}
    assert len(ids) == 1  # every evaluation ran the same trials (the same seeds) whatever its value

    poisoned, _ = _run_study(tmp_path / "b", lambda speed: "error" if speed > 4.0 else "failure")
    for study in (poisoned,):
        assert [t.params for t in study.trials] == [t.params for t in signal.trials]
        assert [t.value for t in study.trials] == [t.value for t in signal.trials]
        assert [t.intermediate_values for t in study.trials] == [t.intermediate_values for t in signal.trials]


def test_fit_rows_the_selection_never_runs_are_named():
    ran = [r for r in _sim(SIM) if r["group"] == "predictive"]  # no reactive row at all, not even errors
    total, detail = deviance("B", ran, REF, FIT)
    assert total == math.inf
    assert detail["fit_rows_unselected"] == 1 and "reactive" in detail["unselected_example"]
    errors_only = [r if r["group"] == "predictive" else {**r, "successes": 0, "n": 0, "errors": 3} for r in _sim(SIM)]
    total, detail = deviance("B", errors_only, REF, FIT)  # ran, but every trial an error: infinite, not unselected
    assert total == math.inf and "fit_rows_unselected" not in detail


def test_closing_lines_test_best_against_baseline_per_group_and_pooled():
    from scipy.stats import fisher_exact

    from scooplab.study.report import closing_lines

    results = [{"group": g, "arm": arm, "successes": s, "trials": 30}
               for g, arm, s in (("a", "best", 14), ("a", "baseline", 2), ("b", "best", 3), ("b", "baseline", 0))]
    lines = closing_lines(results, "object", {"lead_time_s": 0.17})
    assert "baseline (lead_time_s = 0.17)" in lines[0]
    assert lines[1].startswith("  object=a: best 14/30 (46.7 %) against baseline 2/30 (6.7 %), p <0.001")
    p_b = fisher_exact([[3, 27], [0, 30]])[1]
    assert lines[2].endswith(f"p = {p_b:.3f}") and lines[3].startswith("  pooled: best 17/60")
