"""Paper A's criterion decides a trial early only when the outcome can no longer change: from the lift on, with the
object on the table below the hand's reach (truth reach_gap), and the plant's reach_gap is a true bound."""

from __future__ import annotations

import numpy as np
import pytest

from scooplab.experiments.scooping import scooping
from scooplab.experiments.scooping.criteria import HeldAtLiftEnd
from scooplab.experiments.scooping.ddh_scoop import REACH_BOUND_M, DDHScoopPlant
from scooplab.sim.physics import PhysicsSpec

TRUTH = {"broken": 0.0, "obj_pinched": 0.0, "obj_between": 0.0, "obj_table": 1.0, "reach_gap": 0.05}


def judge(phase: int, **truth) -> tuple[str, str] | None:
    crit = HeldAtLiftEnd({k: v.default for k, v in HeldAtLiftEnd.PARAMS.items()})
    return crit.update(0.5, {**TRUTH, **truth}, {"phase": float(phase)})


@pytest.mark.parametrize("phase", [scooping.ScoopPhase.LIFT, scooping.ScoopPhase.HOLD])
def test_object_left_out_of_reach_fails_from_the_lift_on(phase):
    outcome, reason = judge(phase)
    assert outcome == "failure" and reason.startswith("left on the table at t = 0.500 s")


@pytest.mark.parametrize("phase, truth", [
    (scooping.ScoopPhase.SLAM, {}),                    # the arm still comes down
    (scooping.ScoopPhase.SCOOP, {}),
    (scooping.ScoopPhase.LIFT, {"reach_gap": -0.001}),  # a digit could still reach it
    (scooping.ScoopPhase.LIFT, {"obj_table": 0.0}),     # off the table: in the hand or falling
])
def test_no_early_decision_while_the_object_can_still_be_held(phase, truth):
    assert judge(phase, **truth) is None


def test_logs_without_reach_gap_are_judged_as_before():
    truth = {k: v for k, v in TRUTH.items() if k != "reach_gap"}
    crit = HeldAtLiftEnd({k: v.default for k, v in HeldAtLiftEnd.PARAMS.items()})
    assert crit.update(0.5, truth, {"phase": float(scooping.ScoopPhase.LIFT)}) is None


def test_no_part_of_the_hand_reaches_below_the_reach_bound():
    """Through a scoop (the digits at their prescoop, scoop and grasp poses, the tips on the table), every collision
    shape of the hand stays above the gripper origin minus REACH_BOUND_M (AABBs: lower than the shapes)."""
    params = {k: v.default for k, v in scooping.PARAMS.items()}
    plant = DDHScoopPlant(PhysicsSpec(timestep_s=0.00025, control_timestep_s=0.002))
    try:
        obs = plant.reset(params, np.random.default_rng(0))
        ctrl = scooping.Scooping(params)
        p, body = plant._p, plant.hand.body
        shaped = [j for j in range(p.getNumJoints(body)) if p.getCollisionShapeData(body, j)]
        margins, phases = [], set()
        while obs["t"] < 1.6:
            cmd = ctrl.step(obs)
            phases.add(int(cmd["phase"]))
            plant.apply(cmd)
            plant.advance()
            obs = plant.observe()
            lowest = min(p.getAABB(body, j)[0][2] for j in shaped)
            margins.append(lowest - (obs["tcp.z"] - REACH_BOUND_M))
        assert {scooping.ScoopPhase.SCOOP, scooping.ScoopPhase.LIFT} <= phases
        assert min(margins) > 0.0, f"a hand shape {-min(margins) * 1e3:.1f} mm below the bound"
    finally:
        plant.close()
