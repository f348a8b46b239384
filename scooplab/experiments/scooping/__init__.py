"""Paper A: high-speed scooping with a direct-drive hand (two five-bar digits on ODrive boards) under stiffness
control, carried by a UR10, in simulation and on the real rig (or its emulation)."""

from scooplab.registry import Experiment

EXPERIMENT = Experiment(
    name="scooping",
    summary="paper A: scooping thin and fragile objects with a direct-drive hand on a UR arm (Table I)",
    scenes={"ddh_scoop": "scooplab.experiments.scooping.ddh_scoop:DDHScoopPlant",
            "ddh_rig": "scooplab.hw.rig_plant:RigPlant"},
    controllers={"scooping": "scooplab.experiments.scooping.scooping:Scooping",
                 "direct_pinch": "scooplab.experiments.scooping.direct_pinch:DirectPinch"},
    criteria={"held_at_lift_end": "scooplab.experiments.scooping.criteria:HeldAtLiftEnd",
              "operator_label": "scooplab.experiments.scooping.criteria:OperatorLabel"},
    papers={"A": "scooplab.experiments.scooping.report.scooping_paper:PAPER"},
    real_time_scenes=("ddh_rig",),
    protocols="scooplab:protocols/scooping",
    studies="scooplab:protocols/studies",
    calibrations="scooplab:protocols/calibrations",
    layouts="scooplab:protocols/foxglove",
    smoke="smoke.toml",
    traces="scooplab.experiments.scooping.scoop_traces:SPEC",  # link angles, psi, tip heights, the arm
    importers={"ddh-logger": "scooplab.experiments.scooping.ddh_logger:read"},  # the authors' data_logger JSON
    trial_figure="scooplab.experiments.scooping.report.scooping_figures:trial_timeline",  # a Fig. 4-like timeline
)
