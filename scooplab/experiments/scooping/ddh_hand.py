"""PyBullet model of paper A's direct-drive hand (DDH) on a speedl carriage, with ODrive axes at the physics rate or
at the board's own tick.

One multibody: a fixed anchor -> three prismatic joints (world x, y, z: the UR10's TCP translation, velocity
servoed along a speedl profile) -> the palm (fixed joint, tilted) -> per finger a symmetric five-bar: two
proximal links (l1) on the motor axis, a distal link (l2) on proximal link 0, and the *digit* on proximal
link 1: its distal link (l2) and the fingertip segment (l3 at gamma from it) as one rigid body, which is
what ``scooplab.robots.ddh`` derives (the tip direction q is rigid with the distal link through theta1's
joint). The loop closes at the distal joint with a JOINT_POINT2POINT constraint (pivots relative to each
link's centre of mass). Only the digits collide.

Frames: the palm's link frame is the gripper frame of ``scooplab.robots.ddh`` (in m): x the approach axis,
y across the hand (left motor at -35 mm, right at +35 mm), z along the motor shafts. Each proximal link's
joint angle *is* its link angle theta (rad): the link frame starts parallel to the palm and the link lies
along its +x. The tilt maps the gripper frame to the world (table top at z = 0, world y along the motor
shafts): gripper x -> (cos t, 0, -sin t), gripper y -> (-sin t, 0, -cos t), gripper z -> world +y, so the
support-surface line of the controllers' ``prescoop_points`` (direction (cos t, -sin t) in the gripper
frame) is horizontal, the thumb (R) on the -x side of the finger (L).

Each motor joint is driven in TORQUE_CONTROL by an ``AxisController`` (the ODrive 0.5 cascade with its input
filter) updated every physics step (``axis_rate = "step"``) on the exact joint state (or, with
``encoder_model = "pll"``, on the board's encoder estimator, ``EncoderPLL``), through the gimbal voltage model:
shaft torque = s x command with s = Kt / (Kt_board R) = 0.318 / (0.04 R) = 0.53-1.06 (Kt sourced, R assumed 7.5-15 ohm),
stall torque 0.21-0.42 Nm, back-EMF damping included. The sampled velocity loop needs k = s vel_gain dt / (2 pi J)
< 2: 0.35-1.05 at 4 kHz over the plausible R and rotor J (4-6e-5 kg m^2), up to 2.1 at 2 kHz. With
``axis_rate = "board"`` the cascade runs instead at the board's 8 kHz tick inside each physics step, on the shaft
predicted from its own inertia (`axis_law.axes_step_board`), which keeps the loop the board's at any physics step.
Links, blades and masses: `ddh_blade.blade_links` and ``scooplab.robots.ddh_inertia``; every constant: ``HAND_PARAMS``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from scooplab.experiments.scooping.ddh_blade import blade_links
from scooplab.experiments.scooping.ddh_hand_params import HAND_PARAMS  # noqa: F401 (declared there; re-exported)
from scooplab.robots import axis_law as L
from scooplab.robots import ddh
from scooplab.robots import ddh_inertia as I
from scooplab.robots.encoder_pll import EncoderPLL
from scooplab.robots.odrive_axis import AxisConfig, AxisController
from scooplab.robots.speedl import SpeedlProfile

MM = 1e-3
SIDES = ("L", "R")
AXIS_ORDER = ("L0", "L1", "R0", "R1")  # the controllers' order

def tilt_matrix(tilt_deg: float) -> tuple[tuple[float, float, float], ...]:
    """Rows of the world-from-gripper rotation (module docstring)."""
    s, c = math.sin(math.radians(tilt_deg)), math.cos(math.radians(tilt_deg))
    # columns: gripper x, y, z in world coordinates
    return ((c, -s, 0.0), (0.0, 0.0, 1.0), (-s, -c, 0.0))


def _quat_from_matrix(m) -> list[float]:
    (a, b, c), (d, e, f), (g, h, i) = m
    tr = a + e + i
    if tr > 0:
        w = math.sqrt(1.0 + tr) * 2
        return [(h - f) / w, (c - g) / w, (d - b) / w, 0.25 * w]
    if a > e and a > i:
        w = math.sqrt(1.0 + a - e - i) * 2
        return [0.25 * w, (b + d) / w, (c + g) / w, (h - f) / w]
    if e > i:
        w = math.sqrt(1.0 + e - a - i) * 2
        return [(b + d) / w, 0.25 * w, (f + h) / w, (c - g) / w]
    w = math.sqrt(1.0 + i - a - e) * 2
    return [(c + g) / w, (f + h) / w, 0.25 * w, (d - b) / w]


def _digit_geometry(side: str) -> dict[str, tuple[float, float]]:
    """Digit-frame points (m): origin at the proximal joint, x toward the distal joint D."""
    s = 1.0 if side == "L" else -1.0
    q = math.radians(s * (ddh.GAMMA_DEG - 180.0))
    l2, l3 = ddh.L2_MM * MM, ddh.L3_MM * MM
    tip = (l2 + l3 * math.cos(q), l3 * math.sin(q))
    return {"D": (l2, 0.0), "tip": tip, "q": (q, 0.0), "phi": (math.radians(s * (ddh.BETA_DEG - 180.0)), 0.0)}


def lumped(mass_kg: float, part: I.LinkMass, bores, hardware_kg: float, flip_y: float = 1.0):
    """(mass kg, COM x m, COM y m, inertia about the COM kg m^2) of a printed part plus point masses at its bores.

    The part's inertia scales with `mass_kg` (same shape); `bores` are (x, y) in its link frame, m; `flip_y`
    mirrors the part's COM across the link's x axis (a left digit bends the other way).
    """
    pts = [(mass_kg, part.com_m[0], flip_y * part.com_m[1])] + [(hardware_kg, x, y) for x, y in bores]
    m = sum(mi for mi, _, _ in pts)
    cx = sum(mi * x for mi, x, _ in pts) / m
    cy = sum(mi * y for mi, _, y in pts) / m
    izz = I.scaled(part, mass_kg) + sum(mi * ((x - cx) ** 2 + (y - cy) ** 2) for mi, x, y in pts)
    return m, cx, cy, izz


@dataclass
class Finger:
    side: str
    prox: tuple[int, int] = (0, 0)   # link indices of proximal links 0 and 1 (= joints theta0, theta1)
    distal: int = 0                  # plain distal link on proximal link 0
    digit: int = 0                   # digit body on proximal link 1
    constraint: int = -1
    blade: tuple[int, ...] = ()      # the blade's links (fixed on the digit): face, body, bevel
    geo: dict = field(default_factory=dict)

    @property
    def colliders(self) -> tuple[int, ...]:
        """The links that touch the world: the digit (distal link and clevis bar) and its blade."""
        return (self.digit, *self.blade)


class DDHHand:
    """The hand multibody, its carriage profile and its four ODrive axes."""

    def __init__(self, p, params, origin_world, thetas_deg: dict[str, float], dt: float):
        self._p, self.dt = p, dt
        P = params
        self.tilt_deg = float(P["gripper_tilt_deg"])
        self.R = tilt_matrix(self.tilt_deg)
        self.origin0 = tuple(float(v) for v in origin_world)
        self.fingers = {s: Finger(s, geo=_digit_geometry(s)) for s in SIDES}
        self._build(P, thetas_deg)
        # speedl profile state (world frame)
        self.profile = SpeedlProfile(P["arm_speed_max_m_s"], P["arm_acc_max_m_s2"],  # offsets from origin0
                                     latency_s=P["arm_latency_s"], reverse_acc=P["arm_reverse_acc_m_s2"] or None)
        self.carriage_force = [P["carriage_force_n"]] * 3
        cfg = AxisConfig(phase_resistance_ohm=P["motor_phase_resistance_ohm"],
                         motor_torque_constant=P["motor_torque_constant_nm_a"],
                         vel_integrator_gain=P["vel_integrator_gain"])
        # the four axes' state and configuration as rows of arrays that `axis_law.axes_step` advances in one call
        n = len(AXIS_ORDER)
        self._x, self._c = L.new_rows(n, L.N_X), L.new_rows(n, L.N_C)
        self._e, self._ec = L.new_rows(n, L.N_E), L.new_rows(n, L.N_EC)
        # axis_rate "board": the cascade at the board's tick (ticks per physics step) on a predicted shaft
        self._ticks = max(1, round(dt * cfg.control_rate_hz)) if P["axis_rate"] == "board" else 0
        axis_dt = dt / self._ticks if self._ticks else dt
        self._pred = L.new_rows(n, L.N_P)
        self._pred[:, L.P_INERTIA] = self._j_shaft
        self.axes = {a: AxisController(cfg, axis_dt, state=self._x[i], packed=self._c[i])
                     for i, a in enumerate(AXIS_ORDER)}
        self._dir = {a: ddh.MOTOR_DIR[a] for a in AXIS_ORDER}
        # turns = dir (theta - link_offset) / 360 + offset, inlined (ddh.turns_from_theta goes through numpy)
        self._cal = {a: (ddh.MOTOR_DIR[a], ddh.LINK_OFFSET_DEG[a], ddh.MOTOR_OFFSET_TURNS[a]) for a in AXIS_ORDER}
        self._cal_rows = np.array([self._cal[a] for a in AXIS_ORDER], dtype=np.float64)
        pos, _ = self.motor_turns()
        self.encoders = ({a: EncoderPLL(axis_dt, state=self._e[i], packed=self._ec[i])
                          for i, a in enumerate(AXIS_ORDER)}
                         if P["encoder_model"] == "pll" else None)
        for a in AXIS_ORDER:
            self.axes[a].reset(pos[a])
            self.axes[a].pack_config()
            if self.encoders is not None:
                self.encoders[a].reset(pos[a])
        self._q, self._qd = np.zeros(n), np.zeros(n)
        self._tau_shaft, self._tau_joint = np.zeros(n), np.zeros(n)

    # -- construction --------------------------------------------------------------------------------
    def _build(self, P, thetas_deg):
        p = self._p
        l1, l2 = ddh.L1_MM * MM, ddh.L2_MM * MM
        w = P["digit_width_m"]
        j_rotor, hw = P["rotor_inertia_kg_m2"], P["joint_hardware_mass_kg"]
        masses, shapes, pos, orn, com, parents, jtypes, axes, inertia = [], [], [], [], [], [], [], [], []
        ident = [0.0, 0.0, 0.0, 1.0]

        def link(mass, shape, position, parent, jtype, axis, centre, inert, quat=ident):
            masses.append(mass)
            shapes.append(shape)
            pos.append(list(position))
            orn.append(list(quat))
            com.append(list(centre))
            parents.append(parent)
            jtypes.append(jtype)
            axes.append(list(axis))
            inertia.append(inert)
            return len(masses) - 1  # link index

        big = (1.0, 1.0, 1.0)
        cx = link(1.0, -1, (0, 0, 0), 0, p.JOINT_PRISMATIC, (1, 0, 0), (0, 0, 0), big)
        cy = link(1.0, -1, (0, 0, 0), cx + 1, p.JOINT_PRISMATIC, (0, 1, 0), (0, 0, 0), big)
        cz = link(1.0, -1, (0, 0, 0), cy + 1, p.JOINT_PRISMATIC, (0, 0, 1), (0, 0, 0), big)
        self.palm = link(P["palm_mass_kg"], -1, (0, 0, 0), cz + 1, p.JOINT_FIXED, (0, 0, 1), (-0.03, 0, 0),
                         (1e-4,) * 3, _quat_from_matrix(self.R))
        self.carriage = (cx, cy, cz)
        self._width = w
        # Each link: its printed part (ddh_inertia, mass scaled to the parameter) plus joint_hardware_mass_kg at each
        # of its bores, as point masses on the joint axes: (mass, COM x, COM y, inertia about the COM, z).
        prox = lumped(P["proximal_link_mass_kg"], I.PROXIMAL, [(l1, 0.0)], hw)
        dist = lumped(P["distal_link_mass_kg"], I.DISTAL, [(0.0, 0.0), (l2, 0.0)], hw)
        self._com_prox = prox[1:3]
        # what turns rigidly with a motor shaft, about its axis: the rotor and the proximal link (axis_rate "board")
        self._j_shaft = j_rotor + prox[3] + prox[0] * (prox[1] ** 2 + prox[2] ** 2)
        for side in SIDES:
            f = self.fingers[side]
            g = f.geo
            sy = math.copysign(1.0, g["tip"][1])  # the digit's COM lies toward the side its tip bends to
            dig = lumped(P["digit_mass_kg"], I.DIGIT, [(0.0, 0.0), (l2, 0.0)], hw, flip_y=sy)
            motor = (0.0, ddh.MOTOR_Y_MM[side] * MM, 0.0)
            # Two proximal links on the motor axis; the rotor inertia sits on each.
            m, cxp, cyp, izz = prox
            inert_p = (0.1 * izz + 1e-8, izz + j_rotor, izz + j_rotor)
            # (listed depth first: PyBullet numbers the links of createMultiBody in DFS order)
            p0 = link(m, -1, motor, self.palm + 1, p.JOINT_REVOLUTE, (0, 0, 1), (cxp, cyp, 0), inert_p)
            m, cxd, cyd, izz = dist
            d0 = link(m, -1, (l1, 0, 0), p0 + 1, p.JOINT_REVOLUTE, (0, 0, 1), (cxd, cyd, 0),
                      (0.1 * izz + 1e-9, izz, izz))
            p1 = link(prox[0], -1, motor, self.palm + 1, p.JOINT_REVOLUTE, (0, 0, 1), (cxp, cyp, 0), inert_p)
            # The digit: its distal link (l2) and the clevis bar along q out to the blade's base; the blade itself
            # (inner face at phi through the tip, back bevel) rides on two fixed links: `blade_links`.
            q = g["q"][0]
            l3 = ddh.L3_MM * MM
            bar = l3 - I.BLADE_LENGTH_M * math.cos(abs(q - g["phi"][0]))  # D to where the blade begins
            half = [[l2 / 2, 0.003, w / 2], [bar / 2, 0.002, w / 2]]
            centres = [[l2 / 2, 0, 0], [l2 + 0.5 * bar * math.cos(q), 0.5 * bar * math.sin(q), 0]]
            quats = [ident, p.getQuaternionFromEuler([0, 0, q])]
            shape = p.createCollisionShapeArray([p.GEOM_BOX] * len(half), halfExtents=half,
                                                collisionFramePositions=centres, collisionFrameOrientations=quats)
            m, cxg, cyg, izz = dig
            c_dig = (cxg, cyg, 0.0)
            dg = link(m, shape, (l1, 0, 0), p1 + 1, p.JOINT_REVOLUTE, (0, 0, 1), c_dig, (0.2 * izz, izz, izz))
            f.prox, f.distal, f.digit = (p0, p1), d0, dg
            f.geo["com_digit"] = c_dig
            f.geo["com_distal"] = (cxd, cyd)
            blade, f.geo["bar"], f.geo["blade_parts"] = [], bar, []
            for name, origin, quat, parts in blade_links(g, P["blade_tip_face_m"], w):
                f.geo["blade_parts"].append((name, parts))
                kinds = [p.GEOM_CAPSULE if k == "capsule" else p.GEOM_BOX for k, _, _ in parts]
                sh = p.createCollisionShapeArray(
                    kinds, radii=[sz[0] if k == "capsule" else 0.0 for k, sz, _ in parts],
                    lengths=[sz[1] if k == "capsule" else 0.0 for k, sz, _ in parts],
                    halfExtents=[list(sz) if k == "box" else [0.0, 0.0, 0.0] for k, sz, _ in parts],
                    collisionFramePositions=[list(c) for _, _, c in parts])
                blade.append(link(1e-4, sh, origin, dg + 1, p.JOINT_FIXED, (0, 0, 1), (0, 0, 0),
                                  (1e-9, 1e-9, 1e-9), quat))
            f.blade = tuple(blade)
        n = len(masses)
        self.body = p.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=-1, basePosition=list(self.origin0),
            linkMasses=masses, linkCollisionShapeIndices=shapes, linkVisualShapeIndices=[-1] * n,
            linkPositions=pos, linkOrientations=orn, linkInertialFramePositions=com,
            linkInertialFrameOrientations=[ident] * n, linkParentIndices=parents,
            linkJointTypes=jtypes, linkJointAxis=axes)
        b = self.body
        for j in range(n):
            p.changeDynamics(b, j, linearDamping=0.0, angularDamping=0.0, localInertiaDiagonal=list(inertia[j]),
                             jointDamping=0.0)
        self.motor_joints: dict[str, int] = {}
        for side in SIDES:
            f = self.fingers[side]
            a0, a1 = ddh.SIDE_AXES[side]
            self.motor_joints[a0], self.motor_joints[a1] = f.prox
            mu = P["finger_friction"] if side == "L" and P["finger_friction"] >= 0 else P["digit_friction"]
            for j in f.colliders:
                p.changeDynamics(b, j, lateralFriction=mu, restitution=0.0)
        # free the revolute joints of PyBullet's default velocity motors
        revolute = [j for j in range(n) if jtypes[j] == p.JOINT_REVOLUTE]
        p.setJointMotorControlArray(b, revolute, p.VELOCITY_CONTROL, forces=[0.0] * len(revolute))
        colliding = [j for f in self.fingers.values() for j in f.colliders]
        for i, j in enumerate(colliding):
            for k in colliding[i + 1:]:
                p.setCollisionFilterPair(b, b, j, k, 0)
        self.set_thetas(thetas_deg)
        for side in SIDES:
            f = self.fingers[side]
            piv_p = [l2 - dist[1], -dist[2], 0.0]
            c = f.geo["com_digit"]
            piv_c = [l2 - c[0], -c[1], -c[2]]
            f.constraint = p.createConstraint(b, f.distal, b, f.digit, p.JOINT_POINT2POINT, [0, 0, 0], piv_p, piv_c)
            p.changeConstraint(f.constraint, maxForce=1000.0)
        self._motor_list = [self.motor_joints[a] for a in AXIS_ORDER]
        self._carriage_list = list(self.carriage)
        self._read_list = self._carriage_list + self._motor_list

    def set_thetas(self, thetas_deg: dict[str, float]) -> None:
        """Place the linkage (all joints, loop closed) at link angles theta (deg) per axis."""
        p, b = self._p, self.body
        for side in SIDES:
            f = self.fingers[side]
            a0, a1 = ddh.SIDE_AXES[side]
            t0, t1 = thetas_deg[a0], thetas_deg[a1]
            dx, dy = ddh.distal_joint(t0, t1)
            r0, r1 = math.radians(t0), math.radians(t1)
            l1 = ddh.L1_MM
            psi0 = math.atan2(dy - l1 * math.sin(r0), dx - l1 * math.cos(r0)) - r0
            psi1 = math.atan2(dy - l1 * math.sin(r1), dx - l1 * math.cos(r1)) - r1
            p.resetJointState(b, f.prox[0], r0)
            p.resetJointState(b, f.prox[1], r1)
            p.resetJointState(b, f.distal, psi0)
            p.resetJointState(b, f.digit, psi1)

    # -- state ------------------------------------------------------------------------------------------
    def motor_turns(self) -> tuple[dict[str, float], dict[str, float]]:
        """ODrive pos_estimate (turns) and vel_estimate (turns/s) of each axis: the PLL's, or the exact joint state."""
        encoders = getattr(self, "encoders", None)
        if encoders is not None:
            return ({a: e.pos_estimate for a, e in encoders.items()}, {a: e.vel_estimate for a, e in encoders.items()})
        states = self._p.getJointStates(self.body, self._motor_list)
        pos, vel = {}, {}
        for a, st in zip(AXIS_ORDER, states, strict=True):
            d, lo, off = self._cal[a]
            pos[a] = d * (math.degrees(st[0]) - lo) / 360.0 + off
            vel[a] = d * st[1] / (2.0 * math.pi)
        return pos, vel

    def carriage_state(self) -> tuple[list[float], list[float]]:
        states = self._p.getJointStates(self.body, list(self.carriage))
        return [s[0] for s in states], [s[1] for s in states]

    def tip_world(self, side: str) -> tuple[float, float, float]:
        """World position of a digit's tip."""
        p = self._p
        f = self.fingers[side]
        st = p.getLinkState(self.body, f.digit, computeForwardKinematics=1)
        c = f.geo["com_digit"]
        tx, ty = f.geo["tip"]
        return tuple(p.multiplyTransforms(st[0], st[1], [tx - c[0], ty - c[1], -c[2]], [0, 0, 0, 1])[0])

    def loop_error_m(self) -> float:
        """Largest distance between the two halves of a distal joint (the P2P closure error), m."""
        return self.tick_state()[0]

    def tick_state(self) -> tuple[float, dict[str, tuple[tuple[float, float], tuple[float, float]]]]:
        """(closure error, m; per side ((x, z) of the distal joint, (x, z) of the tip), world, m), one query.

        The links' states are current after a stepSimulation (and after a reset, which runs the forward
        kinematics), so no recomputation is asked for.
        """
        p = self._p
        l2 = ddh.L2_MM * MM
        links = []
        for s in SIDES:
            links += [self.fingers[s].distal, self.fingers[s].digit]
        states = p.getLinkStates(self.body, links)
        err, pts = 0.0, {}
        ident = [0, 0, 0, 1]
        for i, s in enumerate(SIDES):
            f = self.fingers[s]
            s0, s1 = states[2 * i], states[2 * i + 1]
            c = f.geo["com_digit"]
            tx, ty = f.geo["tip"]
            cd = f.geo["com_distal"]
            a = p.multiplyTransforms(s0[0], s0[1], [l2 - cd[0], -cd[1], 0.0], ident)[0]
            d = p.multiplyTransforms(s1[0], s1[1], [l2 - c[0], -c[1], 0.0], ident)[0]
            t = p.multiplyTransforms(s1[0], s1[1], [tx - c[0], ty - c[1], 0.0], ident)[0]
            err = max(err, math.dist(a, d))
            pts[s] = ((d[0], d[2]), (t[0], t[2]))
        return err, pts

    # -- commands -----------------------------------------------------------------------------------------
    def command_axis(self, axis: str, input_pos: float, pos_gain: float, vel_gain: float, bandwidth: float,
                     armed: bool = True):
        """One axis's ODrive writes: set point (turns), gains, filter bandwidth, and its state (armed: closed loop,
        else idle)."""
        ax = self.axes[axis]
        if ax.idle == armed:
            est = self.encoders[axis].pos_estimate if self.encoders is not None else self.motor_turns()[0][axis]
            ax.set_idle(not armed, est)
        ax.set_input_pos(input_pos)
        ax.set_gains(pos_gain=pos_gain, vel_gain=vel_gain)
        if bandwidth != ax.config.input_filter_bandwidth:
            ax.set_bandwidth(bandwidth)
        ax.pack_config()  # the compiled step reads the packed row

    @property
    def torque(self) -> dict[str, float]:
        """Each axis's shaft torque over the last physics step, Nm (motor direction)."""
        return dict(zip(AXIS_ORDER, self._tau_shaft.tolist(), strict=True))

    def speedl(self, v, acc: float) -> None:
        """UR speedl: approach the TCP velocity v (m/s, world) at acceleration acc (m/s^2), both clamped."""
        self.profile.command(v, acc)

    def step(self, shaft_torques=None) -> None:
        """One physics step's actuation (call before stepSimulation): carriage profile and the four axes.

        ``shaft_torques``: the four motors' shaft torques (Nm, motor direction, AXIS_ORDER) from outside, as an
        emulated board computes them (``scooplab.hw.emulated_world``); None: this hand's own ODrive axes.
        """
        p, dt = self._p, self.dt
        prof = self.profile
        prof.step(dt)
        vp, xp = prof.v, prof.x
        states = p.getJointStates(self.body, self._read_list)
        # velocity servo on the profile with a position correction (bandwidth 50 rad/s) against drift
        target = [vp[i] + 50.0 * (xp[i] - states[i][0]) for i in range(3)]
        p.setJointMotorControlArray(self.body, self._carriage_list, p.VELOCITY_CONTROL, targetVelocities=target,
                                    forces=self.carriage_force)
        if shaft_torques is not None:
            self._tau_shaft[:] = shaft_torques
            torques = [self._dir[a] * tau for a, tau in zip(AXIS_ORDER, shaft_torques, strict=True)]
            p.setJointMotorControlArray(self.body, self._motor_list, p.TORQUE_CONTROL, forces=torques)
            return
        q, qd = self._q, self._qd
        for i, st in enumerate(states[3:]):
            q[i], qd[i] = st[0], st[1]
        if self._ticks:
            L.axes_step_board(q, qd, dt, self._ticks, self._cal_rows, self._x, self._c, self._e, self._ec,
                              self.encoders is not None, self._pred, self._tau_shaft, self._tau_joint)
        else:
            L.axes_step(q, qd, self._cal_rows, self._x, self._c, self._e, self._ec, self.encoders is not None,
                        self._tau_shaft, self._tau_joint)
        p.setJointMotorControlArray(self.body, self._motor_list, p.TORQUE_CONTROL, forces=self._tau_joint.tolist())

    # -- truth and drawing ----------------------------------------------------------------------------------
    def digit_points(self) -> dict[str, tuple[tuple[float, float], tuple[float, float]]]:
        """Per side ((x, z) of the distal joint, (x, z) of the tip), world, m (the hand's plane is y ~ 0)."""
        return self.tick_state()[1]

    def _drawn(self):
        """(name, link, local position from the link's centre of mass, local quaternion, size)."""
        if hasattr(self, "_drawn_cache"):
            return self._drawn_cache
        p = self._p
        l1, l2 = ddh.L1_MM * MM, ddh.L2_MM * MM
        w = self._width
        ident = [0, 0, 0, 1]
        # the palm: the two motor housings (GB54-2, 54 mm across) and their plate, drawn only (it does not
        # collide): 40 mm behind the motor axes, 124 mm across, 30 mm along the shafts; its centre of mass is
        # 30 mm behind the axes
        out = [("palm", self.palm, [0.01, 0, 0], ident, (0.04, 0.124, 0.03))]
        cp = self._com_prox
        for s in SIDES:
            f = self.fingers[s]
            c, cd = f.geo["com_digit"], f.geo["com_distal"]
            q = f.geo["q"][0]
            bar = f.geo["bar"]
            out.append((f"prox{s}0", f.prox[0], [l1 / 2 - cp[0], -cp[1], 0], ident, (l1, 0.006, w)))
            out.append((f"prox{s}1", f.prox[1], [l1 / 2 - cp[0], -cp[1], 0], ident, (l1, 0.006, w)))
            out.append((f"distal{s}0", f.distal, [l2 / 2 - cd[0], -cd[1], 0], ident, (l2, 0.006, w)))
            out.append((f"distal{s}1", f.digit, [l2 / 2 - c[0], -c[1], 0], ident, (l2, 0.006, w)))
            mid = [l2 + 0.5 * bar * math.cos(q) - c[0], 0.5 * bar * math.sin(q) - c[1], 0]
            out.append((f"tip{s}", f.digit, mid, p.getQuaternionFromEuler([0, 0, q]), (bar, 0.004, w)))
            for j, (name, parts) in zip(f.blade, f.geo["blade_parts"], strict=True):
                boxes = [(sz, c) for k, sz, c in parts if k == "box"]
                names = {"blade": ("face", "body"), "bevel": ("bevel",), "edge": ()}[name]
                for label, (half, centre) in zip(names, boxes, strict=True):
                    out.append((f"{label}{s}", j, list(centre), ident, tuple(2 * h for h in half)))
                caps = [(sz, c) for k, sz, c in parts if k == "capsule"]
                if caps:  # the capsule row drawn as the wedge's box hull
                    xs = [c[0] for _, c in caps]
                    ys = [c[1] + sgn * sz[0] for sz, c in caps for sgn in (-1, 1)]
                    centre = [(min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2, 0.0]
                    size = (max(xs) - min(xs) + 0.0002, max(ys) - min(ys), w)
                    out.append((f"edge{s}", j, centre, ident, size))
        self._drawn_cache = out
        return out

    def bodies(self):
        from scooplab.log.trial_log import Body

        colour = {"L": (0.3, 0.5, 0.8, 1.0), "R": (0.8, 0.4, 0.3, 1.0), "palm": (0.35, 0.35, 0.38, 1.0)}
        return [Body(name, "box", size, colour["palm" if name == "palm" else "L" if "L" in name else "R"])
                for name, *_, size in self._drawn()]

    def poses(self) -> list[float]:
        p = self._p
        drawn = self._drawn()
        states = p.getLinkStates(self.body, [d[1] for d in drawn])
        out: list[float] = []
        for (_, _, lp, lq, _), st in zip(drawn, states, strict=True):
            pos, orn = p.multiplyTransforms(st[0], st[1], lp, lq)
            out += list(pos) + list(orn)
        return out
