"""The direct-drive hand's declared parameters (paper A): the GB54-2 motors on ODrive v3 boards, the printed links
and their hardware, the blades, the carriage's UR10 response; each sourced, assumed (with its plausible range) or a
setting, as its doc says. `ddh_hand` builds the hand from them."""

from __future__ import annotations

from scooplab.params import Param
from scooplab.robots import ddh_inertia as I
from scooplab.robots import speedl as S

HAND_PARAMS: dict[str, Param] = {
    # -- the motors (T-Motor GB54-2 in gimbal mode on ODrive v3, firmware 0.5) ------------------------------------
    "rotor_inertia_kg_m2": Param(5e-5, "GB54-2 rotor inertia on each motor axis, kg m^2. Assumed: published "
                                 "nowhere; a ~70 g outer rotor (magnets and can) at ~25-27 mm, less for its end "
                                 "disc: plausible 4e-5 .. 6e-5 (paper_a_evidence.md)", lo=1e-7, hi=1e-2,
                                 evidence="assumed", plausible=(4e-5, 6e-5)),
    "motor_torque_constant_nm_a": Param(0.318, "the GB54-2's real torque constant, Nm/A. Sourced: KV 26 rpm/V "
                                        "(T-Motor's listing; the group's 2024 motor configuration) and ODrive's "
                                        "Kt = 8.27 / KV; the board keeps its uncalibrated 0.04 (firmware default, "
                                        "GB54-2.json), so shaft torque = Kt / (0.04 R) x command",
                                        lo=1e-3, hi=1.0, evidence="sourced"),
    "motor_phase_resistance_ohm": Param(15.0, "GB54-2 phase resistance for the gimbal voltage model, ohm. Assumed: "
                                        "the vendor's 'internal resistance 15 ohm' does not say line-to-line (7.5 "
                                        "per phase) or per phase (15): plausible 7.5-15. Default 15: the rig ran "
                                        "vel_gain 1 stably through its 1000 rad/s encoder PLL, which favours the "
                                        "low torque scale (paper_a_evidence.md). Torque scale 0.318 / (0.04 R) = "
                                        "0.53-1.06 shaft Nm per commanded Nm; stall torque at the 10 V gimbal "
                                        "limit 0.318 x 10 / R = 0.21-0.42 Nm", lo=0.1, hi=100.0,
                                        evidence="assumed", plausible=(7.5, 15.0)),
    "vel_integrator_gain": Param(0.3333, "ODrive vel_integrator_gain of every axis, Nm/turn. Sourced: the authors' "
                                 "saved board file (HKUST-RML/ddh_driver odrive_config/GB54-2.json, the firmware "
                                 "default), which no script changes (the driver's arm() sets pos_gain and vel_gain "
                                 "only): what the boards ran, as far as any file records. Paper A calls the "
                                 "stiffness control PD, which pos_gain and vel_gain are. Until the sourced motor and "
                                 "masses it was 0 here: with the old 0.1 Nm/A and 25 g digits the integrator wound "
                                 "up against gravity and a digit crept 0.5 deg/s into the 0.3 deg collision check "
                                 "mid-air; re-tested with the sourced constants, no trial detected a false "
                                 "collision (results/paper_a/integrator.md)", lo=0.0, hi=100.0, evidence="sourced"),
    # -- the digits (printed PLA; JS-RML/ddh_hardware STL, scooplab.robots.ddh_inertia) ---------------------------
    "digit_mass_kg": Param(I.DIGIT.mass_kg, "printed mass of each digit body (distal tip link + fingertip blade), "
                           "kg. Sourced: the authors' STL at PLA 1.24 g/cm^3, nominal print (3 perimeters, 30 % "
                           "infill; the band 6.2 g light - 10.1 g solid); COM 59.2 mm along l2 and 8.8 mm toward "
                           "the tip's side, 7.75e-6 kg m^2 about it (scaled with this mass). Joint hardware: "
                           "joint_hardware_mass_kg", lo=1e-3, hi=0.5, evidence="sourced"),
    "proximal_link_mass_kg": Param(I.PROXIMAL.mass_kg, "printed mass of each proximal link, kg. Sourced: STL as "
                                   "digit_mass_kg (band 3.1-5.0 g); COM 17.2 mm from the motor axis, 1.85e-6 kg m^2 "
                                   "about it", lo=1e-4, hi=0.5, evidence="sourced"),
    "distal_link_mass_kg": Param(I.DISTAL.mass_kg, "printed mass of each plain distal link, kg. Sourced: STL as "
                                 "digit_mass_kg (band 1.8-2.7 g); COM midway, 4.2e-7 kg m^2 about it",
                                 lo=1e-4, hi=0.5, evidence="sourced"),
    "joint_hardware_mass_kg": Param(0.002, "steel carried at each bore of a link (three joints per finger, a bore on "
                                    "each side of each): half a 6 x 10 mm dowel pin (BOM; 2.22 g steel: sourced) and "
                                    "one 6/10 mm bearing (width not in the BOM, 0.6-1.2 g: assumed), kg, a point "
                                    "mass on the joint axis; plausible 1.7-2.3 g", lo=0.0, hi=0.05,
                                    evidence="assumed", plausible=(0.0017, 0.0023)),
    "palm_mass_kg": Param(I.PALM_PRINTED_KG, "printed palm (shell, coupler, motor plates), kg. Sourced: STL (band "
                          "0.15-0.36 kg); carried by the speed-servoed carriage, so it only loads the carriage servo",
                          lo=0.0, hi=10.0, evidence="sourced"),
    "digit_friction": Param(0.7, "lateral friction of both blades (bare PLA: there is no pad or nail in the BOM; "
                            "the finger that presses on the object is the same blade as the thumb). PyBullet pairs "
                            "are products: x 0.5 table or object = 0.35. Assumed: no sourced PLA coefficient was "
                            "found; printed PLA on smooth plastics, laminate and paper is quoted 0.2-0.6 in "
                            "tribology tests, so plausible 0.4-1.2 here (pairs 0.2-0.6)", lo=0.0, hi=2.0,
                            evidence="assumed", plausible=(0.4, 1.2)),
    "finger_friction": Param(-1.0, "lateral friction of the finger (L) blade alone; -1 = digit_friction (the "
                             "default: the same bare PLA blade as the thumb, BOM 'Finger Tip x2'). A sensitivity "
                             "knob, not a model constant", lo=-1.0, hi=4.0),
    "blade_tip_face_m": Param(I.BLADE_TIP_FACE_M, "thickness of the blade at its tip, m. Sourced: finger_tip.STL "
                              "(0.200 mm); with its back corner on the table its inner edge rides 0.2 cos(psi) "
                              "above it", lo=5e-5, hi=0.005, evidence="sourced"),
    "digit_width_m": Param(I.BLADE_WIDTH_M, "width of the blades along the motor shafts, m. Sourced: finger_tip.STL "
                           "(20.0 mm)", lo=0.002, hi=0.05, evidence="sourced"),
    "encoder_model": Param("pll", "what each AxisController is fed: 'pll', the board's estimator (EncoderPLL: "
                           "16384 counts, bandwidth 1000 rad/s, 8 kHz ticks), as on the rig; or 'exact' joint "
                           "position and velocity. With 'exact' the rigid impact's velocity spike, which grows as "
                           "the step shrinks, reaches the overspeed check: at 4 kHz it tripped ODrive overspeed "
                           "errors in 7 of 10 domino scoops, at 2 kHz in none", choices=("exact", "pll")),
    "axis_rate": Param("step", "when each ODrive axis runs its position and velocity loops: 'step', once per "
                       "physics step on the step's state, the torque held over the step (the sampled loop needs "
                       "k = s vel_gain dt / (2 pi J) < 2: up to 2.1 at 2 kHz over the plausible R and J); or "
                       "'board', at the board's 8 kHz tick (ODrive v3 CURRENT_MEAS_HZ) on the shaft predicted within "
                       "the step (its rotor and proximal link under each tick's torque, the rest of the mechanism "
                       "held at what the last step showed; axis_law.axes_step_board), the step's mean torque "
                       "applied. At a step of 1/8000 s the two agree", choices=("step", "board")),
    # -- the arm (UR10 under speedl) -------------------------------------------------------------------------------
    "carriage_force_n": Param(2000.0, "force limit of each carriage axis servo, N (a UR10 is motion controlled: "
                              "far stronger than the digits)", lo=1.0, hi=1e5),
    "arm_speed_max_m_s": Param(1.0, "TCP speed limit of the carriage, m/s (UR10 typical maximum tool speed)",
                               lo=0.01, hi=3.0),
    "arm_acc_max_m_s2": Param(25.0, "TCP acceleration limit of the carriage, m/s^2 (above the configs' largest "
                              "reversal, 0.47^2 / (2 x 0.01) = 11 m/s^2)", lo=0.1, hi=100.0),
    "arm_latency_s": Param(S.UR10_LATENCY_S, "time from a speedl (or stopl) to the TCP starting to follow it, s. "
                           "Assumed, because its sources disagree: the authors' plot of the UR10's measured z speed "
                           "around a collision (JS-RML/high_speed_scooping@73b328e media/plot_light/spd.png, "
                           "digitized by bench/arm_plot_digitize.py) keeps the slam speed to its +32 ms sample "
                           "(20-35 ms; the default), their raw logs of the same config (data.json at 8d4838b, "
                           "bb5c4e2, 930ed59, 2022-01-28) to +50-58 ms, reversing from ~65 ms; the logger reads the "
                           "speed up to one logger period after its stamp: plausible 20-85 ms "
                           "(results/paper_a/arm_response.md)", lo=0.0, hi=0.5, evidence="assumed",
                           plausible=(0.020, 0.085)),
    "arm_reverse_acc_m_s2": Param(S.UR10_REVERSE_ACC_M_S2, "acceleration of a speedl that reverses the TCP's motion "
                                  "(the post-collision lift), m/s^2, used when above the commanded one; 0 (or "
                                  "anything below the commanded) = the commanded. Assumed, because its sources "
                                  "disagree: the README plot shows one 10.9 m/s^2 ramp (8.6-14.5; the default) where "
                                  "the script commanded v^2 / (2 slow_dist) = 4 m/s^2, the January logs the "
                                  "commanded 3.9-4.0: plausible 0-14.5", lo=0.0, hi=100.0, evidence="assumed",
                                  plausible=(0.0, 14.5)),
}
