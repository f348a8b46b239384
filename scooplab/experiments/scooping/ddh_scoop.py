"""PyBullet plant of paper A: high-speed scooping with the direct-drive hand (DDH) on a UR10-like carriage.

The plant speaks the rig's language (DESIGN "Controllers speak the rig's language"): per motor axis an ODrive
position controller (``AxisController``, the 0.5 cascade with its input filter, run at the physics rate in
TORQUE_CONTROL), and a carriage with UR speedl semantics. Hand, carriage and axes: ``ddh_hand`` (beside
this module); objects and table: ``scoop_objects`` (rigid primitives, the card as three segments on two bending
hinges whose springs the object applies before each physics step: `SceneObject.step`).

Scene (world: table top z = 0, x along the scooping direction, y along the motor shafts): the hand is tilted
by ``gripper_tilt_deg`` so the controllers' support-surface line (``prescoop_points``) is the table; the
prescoop fingertips start ``start_height_m`` above the table, the digits at their prescoop set points (the
same formula as ``scooplab.experiments.scooping.scooping.prescoop_points``), and the object lies where the script
expects it: its centre ``finger_offset = F_dist - L / 2`` short of the finger's prescoop point.

Channels (each field's unit and label are declared once, in `OBS_FIELDS`, `TRUTH_FIELDS` and the controllers'
`COMMAND_FIELDS`; `scooplab.log.units`). Units on the hand are the ODrive's own (turns, turns/s, ...).

* Observation (`OBS_FIELDS`, control rate): time since reset; per axis (L0, L1, R0, R1) ODrive
  encoder.pos_estimate through the rig calibration (the board's PLL) and encoder.vel_estimate (the PLL's;
  exact joint state: encoder_model); the gripper-frame origin (between the motor axes) and its velocity, world.
* Command (`scooplab.experiments.scooping.scooping.COMMAND_FIELDS`): per axis the ODrive set point and gains
  (input_pos, pos_gain, vel_gain, input_filter_bandwidth), the arm's speedl velocity and acceleration, and the
  phase (logged only).
* Ground truth (`TRUTH_FIELDS`): the object's pose and velocity (its base's centre of mass: the Go stone's
  lies 0.28 mm below its mid-height, the card's is its centre segment's); obj_table / obj_finger / obj_thumb (touching
  the table, the finger L, the thumb R), obj_between (the object's centre inside the quadrilateral distal
  joint L - tip L - tip R - distal joint R, in the hand's plane; a fingertip pinch holds it at the tips,
  outside), obj_pinched (touching both digits and not the table), obj_force (the digits' total normal force on
  the object, mean over the last ``break_window_s``), broken (once that mean exceeded the object's break force;
  latched, also appended to ``events``; the first tick the object is pinched off the table is the event
  ``object_pinched``), the fingertips' positions (world), axis_errors (ODrive axes in error, e.g. overspeed),
  loop_err (the five-bar loops' closure error), reach_gap (how far the object's bounding sphere lies below the
  lowest point any part of the hand could reach from where the carriage is: `REACH_BOUND_M` below the gripper
  origin; > 0: no motion of the digits can touch the object until the arm comes down).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from scooplab.experiments.scooping import scoop_objects as O
from scooplab.experiments.scooping.ddh_hand import AXIS_ORDER, HAND_PARAMS, MM, DDHHand
from scooplab.experiments.scooping.scoop_geometry import prescoop_points
from scooplab.log.trial_log import Body
from scooplab.log.units import Field, Fields
from scooplab.params import Param
from scooplab.robots import ddh
from scooplab.sim.physics import SimPlant, configure

# Parameters the scene shares with the scooping controller (same names, same defaults: hss_domino_fast);
# the scene needs them to place the hand and the object where the authors' script assumes them.
SHARED_DEFAULTS = {"gripper_tilt_deg": 60.0, "contact_distance_mm": 150.0, "object_length_mm": 43.0,
                   "finger_prescoop_position": 0.9, "thumb_prescoop_position": 0.2, "gripper_center": 0.8}

PARAMS: dict[str, Param] = {
    "object": Param("domino_block", "object on the table (scoop_objects.OBJECTS: sizes, masses, break forces)",
                    choices=tuple(O.OBJECTS)),
    "gripper_tilt_deg": Param(60.0, "gripper tilt, deg: approach axis vs. the table (shared with the scooping "
                              "controller; hss_domino_fast)", lo=0.0, hi=90.0),
    "contact_distance_mm": Param(150.0, "gripper frame to the table along the approach axis when the prescoop "
                                 "tips touch it, mm (shared with the controller)", lo=90.0, hi=170.0),
    "start_height_m": Param(0.24, "height of the prescoop fingertips above the table at reset, m: the slam "
                            "(smack_acc = smack_vel) needs 0.235 m to reach 0.47 m/s; 10 mm inside the controllers' "
                            "approach_travel_m (0.25 m, the authors' gripper_height), which would otherwise abort "
                            "right at the contact. At least 0.001: at 0 the tips start on the table, with no slam "
                            "and no collision to detect, and every trial fails", lo=0.001, hi=1.0),
    "object_placement": Param("scoop", "where the object lies: 'scoop' = where the scooping script assumes it "
                              "(centre finger_offset short of the finger's prescoop point); 'centred' = under the "
                              "gripper's centre line (direct pinch, gripper_tilt_deg = 90)",
                              choices=("scoop", "centred")),
    "object_dx_m": Param(0.0, "placement error of the object along the scooping direction (world x), m: where a "
                         "person puts the object differs by a few mm from trial to trial (declare it as noise)",
                         lo=-0.05, hi=0.05),
    "object_yaw_deg": Param(0.0, "placement error of the object's heading about the vertical, deg (noise, as "
                            "object_dx_m)", lo=-45.0, hi=45.0),
    "support_wall": Param("none", "a vertical wall on the table: 'none', or 'far': touching the object's far end "
                          "(beyond the finger), as the book of paper A's Table I leans on one",
                          choices=("none", "far")),
    "card_modulus_gpa": Param(3.0, "Young's modulus of the plastic card's PVC, GPa: the stiffness of its two "
                              "bending hinges (scoop_objects.HingedCard). Assumed: no card datasheet was found; "
                              "rigid PVC bends at 2.5 GPa (PVC pipe datasheets: flexural 360 kpsi, ASTM D790) to "
                              "3.5 GPa (uPVC property tables), and tables give its tensile modulus as 2.4-4.1 GPa "
                              "(the plausible range); 3.0 the middle. ISO/IEC 7810's 13-35 mm bending band would "
                              "pin it with the ISO/IEC 10373-1 rig's geometry, not in our sources", lo=0.5, hi=10.0,
                              evidence="assumed", plausible=(2.4, 4.1)),
    "cracker_break_force_n": Param(4.0, "windowed mean digit force that breaks the cracker, N. Assumed: no cracker "
                                   "fracture force was found (paper_a_evidence.md); a 5 mm baked plate fails in "
                                   "bending at a few N, and the hand's stall pinch is 1.6-3.2 N: plausible 2-10 N",
                                   lo=0.1, hi=100.0, evidence="assumed", plausible=(2.0, 10.0)),
    "chip_break_force_n": Param(1.5, "windowed mean digit force that breaks the chip, N. Assumed: the only measured "
                                "scale is potato chips under quasi-static ball penetration, 1.1-3.3 N (a different "
                                "snack and load rate, paper_a_evidence.md): plausible 1.1-3.3 N", lo=0.1, hi=100.0,
                                evidence="assumed", plausible=(1.1, 3.3)),
    "break_window_s": Param(0.003, "window of the mean digit normal force that breaks a fragile object, s "
                            "(DESIGN: 2-5 ms; per-step peaks scale with 1/dt)", lo=0.0005, hi=0.05),
    **HAND_PARAMS,
}

OBS_FIELDS = Fields([
    Field("t", "s", "time since reset"),
    *(f for a in AXIS_ORDER for f in (Field(f"{a}.pos", "turns", f"axis {a} position (encoder.pos_estimate)"),
                                      Field(f"{a}.vel", "turns/s", f"axis {a} velocity (encoder.vel_estimate)"))),
    *(Field(f"tcp.{a}", "m", f"gripper origin {a}, world") for a in "xyz"),
    *(Field(f"tcp.v{a}", "m/s", f"gripper origin velocity {a}, world") for a in "xyz"),
])
TRUTH_FIELDS = Fields([
    *(Field(f"obj.{a}", "m", f"object {a}, world") for a in "xyz"),
    *(Field(f"obj.q{a}", "1", f"object orientation q{a}, world") for a in "xyzw"),
    *(Field(f"obj.v{a}", "m/s", f"object velocity {a}, world") for a in "xyz"),
    *(Field(f"obj_{k}", "1", f"object {what} (0/1)") for k, what in (
        ("table", "on the table"), ("finger", "touching the finger L"), ("thumb", "touching the thumb R"),
        ("between", "between the digits"), ("pinched", "pinched off the table"))),
    Field("obj_force", "N", "digits' normal force on the object (windowed mean)"),
    Field("broken", "1", "object broken (0/1, latched)"),
    *(Field(f"tip{side}.{a}", "m", f"fingertip {side} {a}, world") for side in "LR" for a in "xz"),
    Field("axis_errors", "1", "ODrive axes in error (count)"),
    Field("loop_err", "m", "five-bar loop closure error"),
    Field("reach_gap", "m", "object below the hand's reach (> 0: out of reach of every digit pose)"),
])

# How far below the gripper origin any part of the hand can be, m: the motor axes lie within ddh.MOTOR_Y_MM of the
# origin and every point of a digit within its farthest fingertip (ddh.TIP_REACH_MAX_MM) of its motor axis; 20 mm
# more for what the fingertip radius leaves out (the blade's 5 mm body, the joints' hubs). The palm and carriage
# have no collision shapes.
REACH_BOUND_M = (max(abs(y) for y in ddh.MOTOR_Y_MM.values()) + ddh.TIP_REACH_MAX_MM + 20.0) * MM


def _param(P: dict[str, Any], name: str):
    return P[name] if name in P else (PARAMS[name].default if name in PARAMS else SHARED_DEFAULTS[name])


def prescoop_thetas(P: dict[str, Any]) -> tuple[dict[str, float], tuple[float, float]]:
    """Link angles (deg) of the prescoop pose and (F, T) distances along the surface line (mm, world x).

    The controllers' geometry (`scoop_geometry.prescoop_points`, with the thumb's `thumb_offset_mm` where a
    controller declares it); a point out of a digit's reach starts that digit at a fallback pose, which the settle
    phase then leaves for the controller's set point.
    """
    length = _param(P, "object_length_mm")
    fg, tb = _param(P, "finger_prescoop_position") * length, _param(P, "thumb_prescoop_position") * length
    c = _param(P, "gripper_center") * length
    pts = prescoop_points(length, _param(P, "gripper_tilt_deg"), _param(P, "contact_distance_mm"),
                          _param(P, "finger_prescoop_position"), _param(P, "thumb_prescoop_position"),
                          _param(P, "gripper_center"), float(P.get("thumb_offset_mm", 0.0)))
    out = {}
    for side, pt, fallback in (("L", pts.finger_motor, (140.0, 20.0)), ("R", pts.thumb_motor, (140.0, -20.0))):
        try:
            th = ddh.link_angles(*pt, side)
        except ValueError:
            th = ddh.link_angles(*fallback, side)
        a0, a1 = ddh.SIDE_AXES[side]
        out[a0], out[a1] = th
    return out, (fg - c, -(c + tb))


def _inside(pt, poly) -> bool:
    x, y = pt
    inside = False
    n = len(poly)
    for i in range(n):
        (x1, y1), (x2, y2) = poly[i], poly[(i + 1) % n]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


class DDHScoopPlant(SimPlant):
    """The paper A scene behind the plant interface: reset / observe / apply / advance / truth."""

    PARAMS = PARAMS
    obs_fields = OBS_FIELDS
    truth_fields = TRUTH_FIELDS

    # -- lifecycle ---------------------------------------------------------------------------------
    def reset(self, params: dict[str, Any], random_state: np.random.Generator) -> dict[str, float]:
        """Rebuild the scene for one trial. Returns the first observation."""
        self.params = P = {**SHARED_DEFAULTS, **{k: v.default for k, v in PARAMS.items()}, **params}
        self._rng = random_state
        p = self._p
        configure(p, self.physics)
        self.t = 0.0
        self.events: list[tuple[str, dict[str, Any]]] = []
        self.spec = O.OBJECTS[P["object"]]
        thetas, (f_dist, _) = prescoop_thetas(P)
        d, tilt = P["contact_distance_mm"] * MM, math.radians(P["gripper_tilt_deg"])
        z0 = d * math.sin(tilt) + P["start_height_m"]
        self.table = O.build_table(p)
        self.hand = DDHHand(p, P, (0.0, 0.0, z0), thetas, self.physics.timestep_s)
        # the object's centre: finger_offset = F_dist - L / 2 short of the finger's prescoop point, on world x
        length = P["object_length_mm"] * MM
        x_f = d * math.cos(tilt) + f_dist * MM
        fg = P["finger_prescoop_position"] * length
        x_obj = x_f - (fg - length / 2) if P["object_placement"] == "scoop" else d * math.cos(tilt)
        x_obj += P["object_dx_m"]
        self.object = O.make_object(p, self.spec, (x_obj, 0.0, self.spec.size[2] / 2),
                                    yaw=math.radians(P["object_yaw_deg"]), timestep_s=self.physics.timestep_s,
                                    modulus_pa=P["card_modulus_gpa"] * 1e9)
        self.obj = self.object.body  # contacts by body id count every link of a hinged card
        # the wall touches the object's far end: its nearest corner, for an object turned by its yaw noise (the
        # face of a yawed box reaches L/2 |cos yaw| + W/2 |sin yaw| beyond its centre along x)
        yaw = math.radians(P["object_yaw_deg"])
        reach = length / 2 * abs(math.cos(yaw)) + self.spec.size[1] / 2 * abs(math.sin(yaw))
        self.wall = O.build_wall(p, x_obj + reach) if P["support_wall"] == "far" else -1
        self._break_n = P.get(f"{self.spec.name}_break_force_n", self.spec.break_force_n)
        self._fragile = math.isfinite(self._break_n)
        n_win = max(1, int(round(P["break_window_s"] / self.physics.timestep_s)))
        self._force_win = [0.0] * n_win
        self._force_sum = 0.0
        self._k = 0
        self.broken = False
        self._obj_radius = 0.5 * math.hypot(*self.spec.size)  # bounding sphere about the centre, m
        self._pinched_once = False
        self._digits = {j: s for s, f in self.hand.fingers.items() for j in f.colliders}
        self._read_state()
        return self.observe()

    # -- plant interface ---------------------------------------------------------------------------
    def observe(self) -> dict[str, float]:
        return dict(self._obs)

    def apply(self, cmd: dict[str, float]) -> None:
        """Latch the controller's command: ODrive writes per axis, a speedl for the arm."""
        h = self.hand
        for a in AXIS_ORDER:
            h.command_axis(a, cmd[f"{a}.input_pos"], cmd[f"{a}.pos_gain"], cmd[f"{a}.vel_gain"],
                           cmd[f"{a}.bandwidth"], armed=cmd.get(f"{a}.armed", 1.0) >= 0.5)
        h.speedl((cmd["arm.vx"], cmd["arm.vy"], cmd["arm.vz"]), cmd["arm.acc"])

    def advance(self) -> None:
        """One control tick: `substeps` physics steps, each with the carriage profile and the four ODrive axes."""
        for _ in range(self.physics.substeps):
            self.physics_step()
        self.t += self.physics.control_timestep_s
        self.end_tick()

    def physics_step(self, shaft_torques=None) -> None:
        """One physics step: the carriage, the four axes (or the given shaft torques, Nm, AXIS_ORDER: an emulated
        board's, see DDHHand.step), the physics, the fragile object's force window. `t` is not advanced."""
        self.hand.step(shaft_torques)
        self.object.step()  # the card's hinge springs; nothing for a rigid object
        self._p.stepSimulation()
        if self._fragile:
            self._window_force()

    def end_tick(self) -> None:
        """After the steps of a tick: read the state once, and note the first pinch."""
        self._read_state()
        if not self._pinched_once and self._touch["L"] and self._touch["R"] and not self._obj_table:
            # paper A's "pinch grasp obtained": the end of the dynamic interaction that began at the collision
            self._pinched_once = True
            self.events.append(("object_pinched", {"t": self.t, "obj_z_m": self._obj_pos[2]}))

    def _hand_force(self) -> float:
        return sum(c[9] for c in self._p.getContactPoints(self.obj, self.hand.body) if c[8] <= 0.0)

    def _window_force(self) -> None:
        f = self._hand_force()
        win = self._force_win
        i = self._k % len(win)
        self._force_sum += f - win[i]
        win[i] = f
        self._k += 1
        mean = self._force_sum / len(win)
        if not self.broken and mean > self._break_n:
            self.broken = True
            self.events.append(("object_broken", {"t": self.t, "mean_force_n": mean,
                                                  "threshold_n": self._break_n}))

    def _read_state(self) -> None:
        p, h = self._p, self.hand
        pos, vel = h.motor_turns()
        cpos, cvel = h.carriage_state()
        o = h.origin0
        obs = {"t": self.t}
        for a in AXIS_ORDER:
            obs[f"{a}.pos"] = pos[a]
            obs[f"{a}.vel"] = vel[a]
        obs.update({"tcp.x": o[0] + cpos[0], "tcp.y": o[1] + cpos[1], "tcp.z": o[2] + cpos[2],
                    "tcp.vx": cvel[0], "tcp.vy": cvel[1], "tcp.vz": cvel[2]})
        self._obs = obs
        self._obj_pos, self._obj_orn = p.getBasePositionAndOrientation(self.obj)
        self._obj_vel, _ = p.getBaseVelocity(self.obj)
        touching = {"L": False, "R": False}
        for c in p.getContactPoints(self.obj, h.body):
            side = self._digits.get(c[4])
            if side is not None and c[8] <= 0.0:
                touching[side] = True
        self._touch = touching
        self._obj_table = any(c[8] <= 0.0 for c in p.getContactPoints(self.obj, self.table))
        self._loop_err, pts = h.tick_state()  # closure error; {"L": (distal, tip), "R": ...}, world (x, z)
        self._tips = pts
        poly = [pts["L"][0], pts["L"][1], pts["R"][1], pts["R"][0]]
        self._between = _inside((self._obj_pos[0], self._obj_pos[2]), poly)

    def truth(self) -> dict[str, float]:
        x, y, z = self._obj_pos
        qx, qy, qz, qw = self._obj_orn
        vx, vy, vz = self._obj_vel
        (_, tl), (_, tr) = self._tips["L"], self._tips["R"]
        mean_f = self._force_sum / len(self._force_win) if self._fragile else 0.0
        errors = sum(1 for a in self.hand.axes.values() if a.error)
        return {"obj.x": x, "obj.y": y, "obj.z": z, "obj.qx": qx, "obj.qy": qy, "obj.qz": qz, "obj.qw": qw,
                "obj.vx": vx, "obj.vy": vy, "obj.vz": vz, "obj_table": float(self._obj_table),
                "obj_finger": float(self._touch["L"]), "obj_thumb": float(self._touch["R"]),
                "obj_between": float(self._between),
                "obj_pinched": float(self._touch["L"] and self._touch["R"] and not self._obj_table),
                "obj_force": mean_f, "broken": float(self.broken),
                "tipL.x": tl[0], "tipL.z": tl[1], "tipR.x": tr[0], "tipR.z": tr[1], "axis_errors": float(errors),
                "loop_err": self._loop_err,
                "reach_gap": self._obs["tcp.z"] - REACH_BOUND_M - (z + self._obj_radius)}

    # -- drawing -----------------------------------------------------------------------------------
    def bodies(self) -> list[Body]:
        out = [Body("table", "box", tuple(2 * v for v in O.TABLE_HALF), (0.5, 0.45, 0.4, 1.0)),
               *self.object.bodies()]
        if self.wall >= 0:
            out.append(Body("wall", "box", tuple(2 * v for v in O.WALL_HALF), (0.6, 0.6, 0.65, 1.0)))
        return out + self.hand.bodies()

    def poses(self) -> list[float]:
        p = self._p
        out = [0.0, 0.0, -O.TABLE_HALF[2], 0.0, 0.0, 0.0, 1.0]
        out += self.object.poses()
        if self.wall >= 0:
            pos, orn = p.getBasePositionAndOrientation(self.wall)
            out += list(pos) + list(orn)
        return out + self.hand.poses()

    def diverged(self) -> str | None:
        x, y, z = self._obj_pos
        if not all(math.isfinite(v) for v in (x, y, z)):
            return "physics diverged: object position is not finite"
        if abs(x) > 2.0 or abs(y) > 2.0 or z > 2.0 or z < -0.05:
            return f"physics diverged: object at ({x:.2f}, {y:.2f}, {z:.2f}) m"
        err = self._loop_err
        if not err < 1e-3:
            return f"physics diverged: five-bar closure open by {err * 1e3:.3g} mm"
        return None
