"""PyBullet plant of paper B: a billiard ball rolling into a two-finger under-actuated tactile gripper.

The mechanism's behaviour lives here, the strategy does not: each finger has three revolute joints, each
velocity-PI controlled in TORQUE_CONTROL at the physics rate; when a finger is commanded to close, its first
joint gets a step in target velocity and each further joint starts only once its parent's actuator torque
exceeds a threshold (latched), as in the paper's Gazebo plugin. A lateral prismatic carriage and a lift carry
the hand; the carriage is a position controller commanded by a service call (a new target acts after
`carriage_latency_s`, then a move at `carriage_acc_m_s2` and at most the paper's 0.85 m/s).

Contacts are as the authors' Gazebo 9 / ODE had them by default: no restitution, and the hand pushes the ball
out at no more than ODE's max_vel (`contact_max_vel_m_s`): near-plastic impacts.

Channels (each field's unit and label are declared once, in `OBS_FIELDS`, `TRUTH_FIELDS` and the controllers'
`COMMAND_FIELDS`; `scooplab.log.units`):

* Observation (`OBS_FIELDS`, control rate; gripper frame = world translated by carriage and lift, see
  `tactile_gripper`, beside this module): time since the ball was released; the tracked ball centre in the gripper
  frame, with tracking noise and latency; each pad's normal force (left proximal, middle, distal, then right),
  delayed by the tactile latency; the carriage's world y and the lift above its rest height; each finger
  joint's angle (positive closing) and actuator torque, in the pads' order.
* Command (`scooplab.experiments.tactile.grasp_sequence.COMMAND_FIELDS`): close each finger (0 or 1), the carriage's
  target (world y), the lift's target (above the rest height), the controller's phase (logged only).
* Ground truth (`TRUTH_FIELDS`): the ball's position and velocity and the palm centre's y and z, world;
  whether the ball touches the ground, whether it touches any gripper part, how many pads touch it.
* Scenery (`scenery()`): the ground, drawn as a floor in the viewers.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from scooplab.experiments.tactile import tactile_gripper as G
from scooplab.experiments.tactile.tactile_params import PARAMS
from scooplab.log.trial_log import Body
from scooplab.log.units import Field, Fields
from scooplab.sim.physics import SimPlant, configure

# a contact point this far apart still counts for the max_vel cap: the step that pushed the ball out has
# already separated it (1 mm per step at 1 m/s and 1 kHz)
SEPARATION_WINDOW_M = 0.002

_PAD_NAMES = tuple(f"pad_{f}{k}" for f in ("l", "r") for k in range(G.N_PHALANGES))
_PHALANX_NAMES = tuple(f"phalanx_{f}{k}" for f in ("l", "r") for k in range(G.N_PHALANGES))


# pads, joints and torques are indexed in this order: left proximal .. distal, then right
_DIGITS = tuple(f"{finger} {phalanx}" for finger in G.FINGERS for phalanx in ("proximal", "middle", "distal"))

OBS_FIELDS = Fields([
    Field("t", "s", "time since the ball was released"),
    *(Field(f"ball_est.{a}", "m", f"tracked ball {a}, gripper frame") for a in "xy"),
    *(Field(f"pad_force[{i}]", "N", f"pad force, {d}") for i, d in enumerate(_DIGITS)),
    Field("carriage_y", "m", "carriage position, world y"),
    Field("lift_z", "m", "lift above its rest height"),
    *(Field(f"q[{i}]", "rad", f"joint angle, {d}") for i, d in enumerate(_DIGITS)),
    *(Field(f"tau[{i}]", "N m", f"joint torque, {d}") for i, d in enumerate(_DIGITS)),
])
TRUTH_FIELDS = Fields([
    *(Field(f"ball.{a}", "m", f"ball {a}, world") for a in "xyz"),
    *(Field(f"ball.v{a}", "m/s", f"ball velocity {a}, world") for a in "xyz"),
    *(Field(f"gripper.{a}", "m", f"palm centre {a}, world") for a in "yz"),
    Field("ball_ground", "1", "ball on the ground (0/1)"),
    Field("ball_gripper", "1", "ball touching the gripper (0/1)"),
    Field("contact_pads", "1", "pads touching the ball (count)"),
])
FLOOR_RGBA = (0.22, 0.42, 0.3, 1.0)  # billiard cloth
FLOOR_THICKNESS_M = 0.002  # drawn only: its top face is the physics' ground plane z = 0
FLOOR_MARGIN_M = 0.15  # floor drawn this far beyond the gripper's back and the ball's start


class TactileBallPlant(SimPlant):
    """The paper B scene behind the plant interface: reset / observe / apply / advance / truth."""

    PARAMS = PARAMS
    CONTACT_FIELD = "ball_gripper"  # the run index's t_contact_s: the first tick the ball touches the hand
    obs_fields = OBS_FIELDS
    truth_fields = TRUTH_FIELDS

    # -- lifecycle ---------------------------------------------------------------------------------
    def reset(self, params: dict[str, Any], random_state: np.random.Generator) -> dict[str, float]:
        """Rebuild the scene for one trial and release the ball. Returns the first observation."""
        self.params = P = params
        self._rng = random_state
        p = self._p
        configure(p, self.physics)
        self.radius = 0.5 * P["ball_diameter_m"]
        self.t = 0.0
        self._build_ground(P)
        self._build_gripper(P)
        self._build_ball(P)
        n_lat = int(round(P["tactile_latency_s"] / self.physics.control_timestep_s))
        self._pad_history = [[0.0] * G.N_PADS] * (n_lat + 1)
        n_track = int(round(P["tracking_latency_s"] / self.physics.control_timestep_s))
        start = (P["spawn_distance_m"] + self.radius, 1e-3 * P["offset_mm"] + P["ball_spawn_y_m"])
        self._track_history = [start] * (n_track + 1)
        self._t_active = [-1.0] * 6  # time each joint started closing, -1 = not yet
        self._tau = [0.0] * 6
        self._torque_limits = [P["joint_torque_max_n_m"]] * 6
        self._close = [False, False]
        self._carriage_target = 0.0
        self._carriage_calls: list[tuple[float, float]] = []  # (time it takes effect, target), pending
        self._carriage_goal = 0.0    # the target in effect, m
        self._carriage_ref = [0.0, 0.0]  # the position controller's profile: position (m), velocity (m/s)
        self._carriage_sent = False
        self._after_step = None  # (contacts, ball position, ball velocity) read after the last physics step
        self._lift_target = 0.0
        self._motors_sent: tuple | None = None  # (finger velocity targets, lift target) last sent to PyBullet
        self._read_state()
        return self.observe()

    # -- scene construction ------------------------------------------------------------------------
    def _build_ground(self, P):
        p = self._p
        shape = p.createCollisionShape(p.GEOM_PLANE)
        self.ground = p.createMultiBody(0.0, shape, -1, [0, 0, 0])
        p.changeDynamics(self.ground, -1, lateralFriction=P["ground_friction"], restitution=0.0)  # Gazebo's default

    def _build_ball(self, P):
        p = self._p
        r = self.radius
        shape = p.createCollisionShape(p.GEOM_SPHERE, radius=r)
        y0 = 1e-3 * P["offset_mm"] + P["ball_spawn_y_m"]
        self.ball = p.createMultiBody(P["ball_mass_kg"], shape, -1, [P["spawn_distance_m"] + r, y0, r])
        # Damping 0 (PyBullet's 0.04 default costs 30 % of the speed in 1 s); rolling resistance instead.
        p.changeDynamics(self.ball, -1, lateralFriction=P["ball_friction"], restitution=P["ball_restitution"],
                         rollingFriction=P["ball_rolling_friction"], linearDamping=0.0, angularDamping=0.0)
        v = P["ball_speed_m_s"] * P["ball_speed_scale"]
        # Rolling without slipping along -x: omega_y = -v / r.
        p.resetBaseVelocity(self.ball, [-v, 0.0, 0.0], [0.0, -v / r, 0.0])

    def _build_gripper(self, P):
        """One multibody: fixed anchor -> carriage (prismatic y) -> lift (prismatic z) -> palm, fingers."""
        p = self._p
        z0 = G.FINGER_HEIGHT_M / 2 + P["gripper_clearance_m"]
        self.rest_z = z0
        half = [s / 2 for s in G.PALM_SIZE_M]
        box = lambda hx, hy, hz: p.createCollisionShape(p.GEOM_BOX, halfExtents=[hx, hy, hz])  # noqa: E731
        masses, shapes, pos, orn, inertial, parents, jtypes, axes = [], [], [], [], [], [], [], []

        def link(mass, shape, position, parent, jtype, axis, yaw=0.0, com=(0, 0, 0)):
            masses.append(mass)
            shapes.append(shape)
            pos.append(list(position))
            orn.append(p.getQuaternionFromEuler([0, 0, yaw]))
            inertial.append(list(com))
            parents.append(parent)
            jtypes.append(jtype)
            axes.append(list(axis))
            return len(masses)  # link index + 1, i.e. the parent index for its children

        carriage = link(1.0, -1, (0, 0, 0), 0, p.JOINT_PRISMATIC, (0, 1, 0))
        lift = link(1.0, -1, (0, 0, 0), carriage, p.JOINT_PRISMATIC, (0, 0, 1))
        palm = link(0.2, box(*half), (-half[0], 0, 0), lift, p.JOINT_FIXED, (0, 0, 1))
        self._phalanx_links, self._pad_links, self._joint_links = [], [], []
        m = P["phalanx_mass_kg"]
        for finger in G.FINGERS:
            s = G.finger_sign(finger)
            parent = palm  # the palm's link frame is at its centre, half its depth behind the face
            position = np.array([G.PIVOT_X_M + half[0], s * P["pivot_y_m"], 0.0])
            yaw = s * math.radians(P["splay_open_deg"])
            for length in G.PHALANX_LENGTHS_M:
                # Link frame at the pivot, x along the phalanx; shape and centre of mass mid-length.
                # (PyBullet 3.2.7: a child's position is relative to its parent's link frame, and a
                # collision shape sits at its link frame unless given its own frame offset.)
                shape = p.createCollisionShape(
                    p.GEOM_BOX, halfExtents=[length / 2, G.FINGER_THICKNESS_M / 2, G.FINGER_HEIGHT_M / 2],
                    collisionFramePosition=[length / 2, 0, 0])
                idx = link(m, shape, position, parent, p.JOINT_REVOLUTE, (0, 0, -s), yaw=yaw,
                           com=(length / 2, 0, 0))
                self._joint_links.append(idx - 1)
                self._phalanx_links.append(idx - 1)
                pad_len = G.PAD_LENGTH_FRACTION * length
                pad_shape = box(pad_len / 2, G.PAD_THICKNESS_M / 2, G.PAD_HEIGHT_M / 2)
                off = -s * 0.5 * (G.FINGER_THICKNESS_M + G.PAD_THICKNESS_M)
                pad = link(0.002, pad_shape, (length / 2, off, 0.0), idx, p.JOINT_FIXED, (0, 0, 1))
                self._pad_links.append(pad - 1)
                parent, position, yaw = idx, np.array([length, 0.0, 0.0]), 0.0
        n = len(masses)
        self.gripper = p.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=-1, basePosition=[0, 0, z0],
            linkMasses=masses, linkCollisionShapeIndices=shapes, linkVisualShapeIndices=[-1] * n,
            linkPositions=pos, linkOrientations=orn, linkInertialFramePositions=inertial,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * n, linkParentIndices=parents,
            linkJointTypes=jtypes, linkJointAxis=axes,
        )
        self._carriage_joint, self._lift_joint = carriage - 1, lift - 1
        self._read_joints = [self._carriage_joint, self._lift_joint] + self._joint_links
        self._pad_index = {link: i for i, link in enumerate(self._pad_links)}
        self._palm_link = palm - 1
        g = self.gripper
        for j in self._joint_links:
            p.changeDynamics(g, j, lateralFriction=P["finger_friction"], restitution=P["finger_restitution"],
                             jointLowerLimit=G.JOINT_RANGE_RAD[0], jointUpperLimit=G.JOINT_RANGE_RAD[1],
                             linearDamping=0.0, angularDamping=0.0)
        p.changeDynamics(g, self._palm_link, lateralFriction=P["finger_friction"],
                         restitution=P["finger_restitution"])
        for j in self._pad_links:
            p.changeDynamics(g, j, lateralFriction=P["pad_friction"], contactStiffness=P["pad_stiffness_n_m"],
                             contactDamping=P["pad_damping_n_s_m"])
        for j in range(n):  # no collisions within the hand
            for k in range(j + 1, n):
                p.setCollisionFilterPair(g, g, j, k, 0)

    # -- plant interface ---------------------------------------------------------------------------
    def observe(self) -> dict[str, float]:
        """The controller's view: tracked ball, delayed pad forces, encoder kinematics, actuator states."""
        sigma = self.params["tracking_sigma_m"]
        bx, by = self._track_history[0]
        cy = self._carriage_y
        nx, ny = self._rng.normal(0.0, sigma, 2).tolist() if sigma > 0 else (0.0, 0.0)
        values = [self.t, bx + nx, by - cy + ny, *self._pad_history[0], cy, self._lift_z, *self._q, *self._tau]
        return dict(zip(OBS_FIELDS, values, strict=True))

    def apply(self, cmd: dict[str, float]) -> None:
        """Latch the controller's command until the next control tick."""
        self._close[0] = cmd["close_left"] > 0.5
        self._close[1] = cmd["close_right"] > 0.5
        target = float(cmd["carriage_y_target"])
        if target != self._carriage_target:  # a new service call: it takes effect after the latency
            self._carriage_target = target
            self._carriage_calls.append((self.t + self.params["carriage_latency_s"], target))
        self._lift_target = float(cmd["lift_z_target"])

    def advance(self) -> None:
        """One control tick: the finger sequencing, then `substeps` physics steps.

        Each joint is a velocity servo with a torque limit (PyBullet's VELOCITY_CONTROL motor, solved
        implicitly: the stiff-gain limit of the paper's velocity PI, and stable at any gain). Its target
        ramps to `joint_speed_rad_s` over `joint_ramp_s` so the start-up torque stays below the sequencing
        threshold; a joint's child starts once the joint's actuator torque exceeds the threshold, i.e.
        once it meets the ball or its limit. Sequencing runs at the control rate.
        """
        p, P = self._p, self.params
        g = self.gripper
        thr = P["joint_torque_threshold_n_m"]
        t_active, t = self._t_active, self.t
        for f in range(2):
            i = 3 * f
            if self._close[f] and t_active[i] < 0:
                t_active[i] = t
            for k in (i + 1, i + 2):
                if t_active[k] < 0 <= t_active[k - 1] and abs(self._tau[k - 1]) > thr:
                    t_active[k] = t
        # Plain Python on six numbers: numpy's per-call overhead would cost more than the arithmetic.
        ramp_s, speed = max(P["joint_ramp_s"], 1e-9), P["joint_speed_rad_s"]
        target = [speed * min(1.0, (t - ta) / ramp_s) if ta >= 0 else 0.0 for ta in t_active]
        # A motor keeps its last command, so a command equal to it is not sent again (most ticks: before the close
        # and once each joint is at speed); what PyBullet steps is the same.
        sent = self._motors_sent
        if sent is None or target != sent[0]:
            p.setJointMotorControlArray(g, self._joint_links, p.VELOCITY_CONTROL, targetVelocities=target,
                                        forces=self._torque_limits)
        if sent is None or self._lift_target != sent[1]:
            p.setJointMotorControl2(g, self._lift_joint, p.POSITION_CONTROL, targetPosition=self._lift_target,
                                    force=200.0, positionGain=0.2, maxVelocity=P["lift_speed_m_s"])
        self._motors_sent = (target, self._lift_target)
        while self._carriage_calls and self._carriage_calls[0][0] <= self.t + 1e-12:
            self._carriage_goal = self._carriage_calls.pop(0)[1]
        cap = P["contact_max_vel_m_s"]
        for _ in range(self.physics.substeps):
            self._drive_carriage(P)
            p.stepSimulation()
            self._after_step = self._cap_separation(cap) if cap < 100.0 else None
        self.t += self.physics.control_timestep_s
        self._read_state()

    def _drive_carriage(self, P) -> None:
        """The carriage's position controller for one physics step: a move to the goal in effect at
        `carriage_acc_m_s2` and at most `carriage_speed_max_m_s` (decelerating to stop on it), tracked by a
        velocity servo with a position correction (bandwidth 50 rad/s), as the paper A arm carriage. The motor
        is sent a new target only while the profile moves."""
        h = self.physics.timestep_s
        acc, vmax = P["carriage_acc_m_s2"], P["carriage_speed_max_m_s"]
        x, v = self._carriage_ref
        dx = self._carriage_goal - x
        v_stop = math.copysign(math.sqrt(2.0 * acc * abs(dx)), dx)  # the fastest speed that still stops on it
        v_des = max(-vmax, min(vmax, v_stop))
        v += max(-acc * h, min(acc * h, v_des - v))
        x += v * h
        if abs(self._carriage_goal - x) < 1e-6 and abs(v) < acc * h:
            x, v = self._carriage_goal, 0.0
        if [x, v] == self._carriage_ref and self._carriage_sent:
            return  # at rest on its goal: the motor already holds it (Bullet re-reads the joint every step)
        self._carriage_ref = [x, v]
        # PyBullet's PD motor, solved implicitly with the joint's state at the step: the velocity it asks for is
        # kd (v - qdot) + kp (x - q) / h, so kp = 50 h and kd = 1 track the profile with a 50 rad/s correction
        p = self._p
        p.setJointMotorControl2(self.gripper, self._carriage_joint, p.POSITION_CONTROL, targetPosition=x,
                                targetVelocity=v, positionGain=50.0 * h, velocityGain=1.0, force=200.0)
        self._carriage_sent = True

    def _cap_separation(self, cap: float) -> tuple[tuple, tuple | None, tuple | None]:
        """ODE's max_vel on the ball's contacts with the hand: the part of the ball's velocity that separates it
        from a touched link faster than `cap` (m/s, along the contact normal, relative to the link's own
        velocity at the contact point) is removed. The hand is driven by servos, so it is not pushed back.
        Returns what it read (the contacts; the ball's position and velocity, or None if it needed neither), for
        `_read_state` to reuse: a velocity reset changes no contact."""
        p = self._p
        contacts = p.getContactPoints(self.ball, self.gripper)
        if not any(c[8] <= SEPARATION_WINDOW_M for c in contacts):
            return contacts, None, None
        (vx, vy, vz), (wx, wy, wz) = vel = p.getBaseVelocity(self.ball)
        pos = p.getBasePositionAndOrientation(self.ball)[0]
        bx, by, bz = pos
        links = sorted({c[4] for c in contacts if c[8] <= SEPARATION_WINDOW_M})
        states = dict(zip(links, p.getLinkStates(self.gripper, links, computeLinkVelocity=1), strict=True))
        changed = False
        for c in contacts:
            if c[8] > SEPARATION_WINDOW_M:  # not touching, nor just separated by this step
                continue
            (ax, ay, az), (qx, qy, qz), (nx, ny, nz) = c[5], c[6], c[7]  # on the ball, on the link, link -> ball
            st = states[c[4]]
            (lx, ly, lz), (lvx, lvy, lvz), (lwx, lwy, lwz) = st[0], st[6], st[7]
            rx, ry, rz = ax - bx, ay - by, az - bz  # ball centre -> contact
            sx, sy, sz = qx - lx, qy - ly, qz - lz  # link's centre of mass -> contact
            u = ((vx + wy * rz - wz * ry) - (lvx + lwy * sz - lwz * sy)) * nx \
                + ((vy + wz * rx - wx * rz) - (lvy + lwz * sx - lwx * sz)) * ny \
                + ((vz + wx * ry - wy * rx) - (lvz + lwx * sy - lwy * sx)) * nz
            if u > cap:
                k = u - cap
                vx, vy, vz = vx - k * nx, vy - k * ny, vz - k * nz
                changed = True
        if changed:
            p.resetBaseVelocity(self.ball, [vx, vy, vz], [wx, wy, wz])
            vel = ((vx, vy, vz), (wx, wy, wz))
        return contacts, pos, vel

    def _read_state(self) -> None:
        """Read everything the tick needs from PyBullet once: actuators, ball, contacts."""
        p = self._p
        states = p.getJointStates(self.gripper, self._read_joints)
        self._carriage_y = states[0][0]
        self._lift_z = states[1][0]
        self._q = [s[0] for s in states[2:]]
        self._tau = [s[3] for s in states[2:]]
        forces = [0.0] * G.N_PADS
        after, self._after_step = self._after_step, None
        contacts = after[0] if after is not None else p.getContactPoints(self.ball, self.gripper)
        pad_index = self._pad_index
        for c in contacts:
            i = pad_index.get(c[4])
            if i is not None and c[8] <= 0.0:
                forces[i] += c[9]
        self._ball_gripper = bool(contacts)
        self._contact_pads = sum(f > 0 for f in forces)
        self._ball_ground = bool(p.getContactPoints(self.ball, self.ground))
        self._pad_history = self._pad_history[1:] + [forces]
        if after is not None and after[1] is not None:
            self._ball_pos, self._ball_vel = after[1], after[2][0]
        else:
            self._ball_pos, _ = p.getBasePositionAndOrientation(self.ball)
            self._ball_vel, _ = p.getBaseVelocity(self.ball)
        self._track_history = self._track_history[1:] + [self._ball_pos[:2]]

    def truth(self) -> dict[str, float]:
        """Simulator ground truth for the judge and the log."""
        x, y, z = self._ball_pos
        vx, vy, vz = self._ball_vel
        return {"ball.x": x, "ball.y": y, "ball.z": z, "ball.vx": vx, "ball.vy": vy, "ball.vz": vz,
                "gripper.y": self._carriage_y, "gripper.z": self.rest_z + self._lift_z,
                "ball_ground": float(self._ball_ground), "ball_gripper": float(self._ball_gripper),
                "contact_pads": float(self._contact_pads)}

    # -- drawing -----------------------------------------------------------------------------------
    def bodies(self) -> list[Body]:
        """Primitives to draw; poses come from `poses()` in the same order."""
        half = G.PALM_SIZE_M
        out = [Body("ball", "sphere", (self.radius,), (0.95, 0.85, 0.1, 1.0)),
               Body("palm", "box", tuple(half), (0.4, 0.4, 0.45, 1.0))]
        for name, length in zip(_PHALANX_NAMES, G.PHALANX_LENGTHS_M * 2, strict=True):
            out.append(Body(name, "box", (length, G.FINGER_THICKNESS_M, G.FINGER_HEIGHT_M),
                            (0.55, 0.55, 0.6, 1.0)))
        for name, length in zip(_PAD_NAMES, G.PHALANX_LENGTHS_M * 2, strict=True):
            out.append(Body(name, "box", (G.PAD_LENGTH_FRACTION * length, G.PAD_THICKNESS_M, G.PAD_HEIGHT_M),
                            (0.9, 0.3, 0.3, 1.0)))
        return out

    def scenery(self) -> list[Body]:
        """What never moves, to draw: the ground under the ball's path and the gripper (its top face at z = 0)."""
        x_max = self.params["spawn_distance_m"] + 2 * self.radius + FLOOR_MARGIN_M
        x_min = -G.PALM_SIZE_M[0] - FLOOR_MARGIN_M
        half_y = 0.5 * G.PALM_SIZE_M[1] + 0.1 + FLOOR_MARGIN_M
        pose = (0.5 * (x_min + x_max), 0.0, -0.5 * FLOOR_THICKNESS_M, 0.0, 0.0, 0.0, 1.0)
        return [Body("ground", "box", (x_max - x_min, 2 * half_y, FLOOR_THICKNESS_M), FLOOR_RGBA, pose)]

    def poses(self) -> list[float]:
        """World poses (px, py, pz, qx, qy, qz, qw) of `bodies()`, flattened."""
        p = self._p
        pos, orn = p.getBasePositionAndOrientation(self.ball)
        out = list(pos) + list(orn)
        links = [self._palm_link] + self._phalanx_links + self._pad_links
        for st in p.getLinkStates(self.gripper, links):
            out += list(st[0]) + list(st[1])  # centre-of-mass frame: the shapes are centred there
        return out

    def diverged(self) -> str | None:
        """A reason when the physics blew up (NaN, the ball flying off), else None."""
        x, y, z = self._ball_pos
        if not all(math.isfinite(v) for v in (x, y, z)):
            return "physics diverged: ball position is not finite"
        if abs(x) > 5.0 or abs(y) > 5.0 or z > 2.0 or z < -0.1:
            return f"physics diverged: ball at ({x:.2f}, {y:.2f}, {z:.2f}) m"
        return None
