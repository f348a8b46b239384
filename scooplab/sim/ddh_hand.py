"""PyBullet model of paper A's direct-drive hand (DDH) on a speedl carriage, with ODrive axes at the physics rate.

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
filter) updated every physics step on the exact joint state (or, with ``encoder_model = "pll"``, on the board's
encoder estimator, ``EncoderPLL``), through the gimbal voltage model: shaft torque
= s x command with s = Kt / (Kt_board R) = 0.25 (Kt 0.1 Nm/A, R = 10 ohm: estimates), stall torque 0.1 Nm,
back-EMF damping included. Sampled-loop stability at 1 kHz needs k = s vel_gain dt / (2 pi J) < 2: with the
GB54-2 rotor estimated at J = 4e-5 kg m^2 and vel_gain 1, k = 1.0 for a bare rotor, less with the linkage on
it (the proximal link adds ~7e-6 kg m^2 at least). See ``HAND_PARAMS``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from scooplab.params import Param
from scooplab.robots import ddh
from scooplab.robots.encoder_pll import EncoderPLL
from scooplab.robots.odrive_axis import AxisConfig, AxisController
from scooplab.robots.speedl import SpeedlProfile

MM = 1e-3
SIDES = ("L", "R")
AXIS_ORDER = ("L0", "L1", "R0", "R1")  # the controllers' order

HAND_PARAMS: dict[str, Param] = {
    "rotor_inertia_kg_m2": Param(4e-5, "GB54-2 rotor inertia on each motor axis, kg m^2 (estimate, not published: "
                                 "outer rotor with magnets ~50 g at ~28 mm radius)", lo=1e-7, hi=1e-2),
    "motor_torque_constant_nm_a": Param(0.1, "real GB54-2 torque constant for the gimbal voltage model, Nm/A "
                                        "(estimate: a ~80 rpm/V gimbal motor, Kt = 8.27 / KV; the board's 0.04 "
                                        "is the uncalibrated firmware default)", lo=1e-3, hi=1.0),
    "motor_phase_resistance_ohm": Param(10.0, "GB54-2 phase resistance for the gimbal voltage model, ohm "
                                        "(assumed, as in test_odrive_axis; never measured by the authors). Torque "
                                        "scale s = 0.1 / (0.04 x 10) = 0.25 shaft Nm per commanded Nm, stall "
                                        "torque 0.1 x 10 V / 10 ohm = 0.1 Nm; k = s vel_gain dt / (2 pi J) = 1.0 "
                                        "< 2 at 1 kHz for vel_gain 1 on the bare rotor, less with the links",
                                        lo=0.1, hi=100.0),
    "vel_integrator_gain": Param(0.0, "ODrive vel_integrator_gain of every axis, Nm/turn: 0, paper A Sec. IV-A "
                                 "'we implement the stiffness control ... as proportional-derivative (PD) motion "
                                 "control' (the firmware default 0.333 would wind up against gravity and contact "
                                 "loads: a digit at pos_gain 10 crept 0.5 deg/s and tripped the 0.3 deg collision "
                                 "check mid-air)", lo=0.0, hi=100.0),
    "digit_mass_kg": Param(ddh.DIGIT_MASS_KG, "mass of each digit body (distal link + fingertip), kg (paper A: "
                           "25 g per digit)", lo=1e-3, hi=0.5),
    "link_mass_kg": Param(0.008, "mass of each proximal link and of the plain distal link, kg (assumed: printed "
                          "links; the motors are carried by the arm)", lo=1e-4, hi=0.5),
    "digit_friction": Param(0.5, "lateral friction of the thumb (its nail) and, unless finger_friction is set, "
                            "the finger; pairs are products: x 0.5 table = 0.25 so the thumb slides, x 0.5 object "
                            "= 0.25, which scoops (DESIGN: card-nail 1.0 jams, 0.25 scoops)", lo=0.0, hi=2.0),
    "finger_friction": Param(2.0, "lateral friction of the finger (L) digit; -1 = digit_friction. 2.0: a rubbery "
                             "fingertip pad, pair value 1.0 on the 0.5 objects (rubber on plastic 0.8-1.2), assumed: "
                             "paper A's finger 'keeps pushing down on the object' while the thumb pushes under it, "
                             "which it can only do by friction. Domino, 12 jittered trials each at 2 kHz: with 0.5 "
                             "(pair 0.25) scoop 1/12, pinch 0/12; with 2.0 scoop 4/12, pinch 5/12",
                             lo=-1.0, hi=4.0),
    "thumb_nail_half_m": Param(0.00015, "half thickness of the thumb's nail (its flat face), m: a 0.3 mm nail "
                               "(assumed); at the attack angle its leading edge rides ~0.17 mm above the table, "
                               "low on a 0.75 mm card's rounded edge", lo=5e-5, hi=0.005),
    "digit_width_m": Param(0.012, "width of the digits along the motor shafts, m (assumed)", lo=0.002, hi=0.05),
    "encoder_model": Param("pll", "what each AxisController is fed: 'pll', the board's estimator (EncoderPLL: "
                           "16384 counts, bandwidth 1000 rad/s, 8 kHz ticks), as on the rig; or 'exact' joint "
                           "position and velocity. With 'exact' the rigid impact's velocity spike, which grows as "
                           "the step shrinks, reaches the overspeed check: at 4 kHz it tripped ODrive overspeed "
                           "errors in 7 of 10 domino scoops, at 2 kHz in none", choices=("exact", "pll")),
    "carriage_force_n": Param(2000.0, "force limit of each carriage axis servo, N (a UR10 is motion controlled: "
                              "far stronger than the digits)", lo=1.0, hi=1e5),
    "arm_speed_max_m_s": Param(1.0, "TCP speed limit of the carriage, m/s (UR10 typical maximum tool speed)",
                               lo=0.01, hi=3.0),
    "arm_acc_max_m_s2": Param(25.0, "TCP acceleration limit of the carriage, m/s^2 (above the configs' largest "
                              "reversal, 0.47^2 / (2 x 0.01) = 11 m/s^2)", lo=0.1, hi=100.0),
}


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


@dataclass
class Finger:
    side: str
    prox: tuple[int, int] = (0, 0)   # link indices of proximal links 0 and 1 (= joints theta0, theta1)
    distal: int = 0                  # plain distal link on proximal link 0
    digit: int = 0                   # digit body on proximal link 1
    constraint: int = -1
    nail: int = -1                   # the thumb's nail link (fixed on the digit), -1 for the finger
    geo: dict = field(default_factory=dict)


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
        self.profile = SpeedlProfile(P["arm_speed_max_m_s"], P["arm_acc_max_m_s2"])  # offsets from origin0
        self.carriage_force = [P["carriage_force_n"]] * 3
        cfg = AxisConfig(phase_resistance_ohm=P["motor_phase_resistance_ohm"],
                         motor_torque_constant=P["motor_torque_constant_nm_a"],
                         vel_integrator_gain=P["vel_integrator_gain"])
        self.axes = {a: AxisController(cfg, dt) for a in AXIS_ORDER}
        self._dir = {a: ddh.MOTOR_DIR[a] for a in AXIS_ORDER}
        # turns = dir (theta - link_offset) / 360 + offset, inlined (ddh.turns_from_theta goes through numpy)
        self._cal = {a: (ddh.MOTOR_DIR[a], ddh.LINK_OFFSET_DEG[a], ddh.MOTOR_OFFSET_TURNS[a]) for a in AXIS_ORDER}
        pos, _ = self.motor_turns()
        self.encoders = {a: EncoderPLL(dt) for a in AXIS_ORDER} if P["encoder_model"] == "pll" else None
        for a in AXIS_ORDER:
            self.axes[a].reset(pos[a])
            if self.encoders is not None:
                self.encoders[a].reset(pos[a])
        self.torque = dict.fromkeys(AXIS_ORDER, 0.0)
        # per axis, what `step` needs at the physics rate, looked up once: (name, dir, link offset, turns
        # offset, controller, encoder or None), in AXIS_ORDER
        self._axis_steps = [(a, *self._cal[a], self.axes[a], self.encoders[a] if self.encoders else None)
                            for a in AXIS_ORDER]

    # -- construction --------------------------------------------------------------------------------
    def _build(self, P, thetas_deg):
        p = self._p
        l1, l2 = ddh.L1_MM * MM, ddh.L2_MM * MM
        w = P["digit_width_m"]
        m_link, m_digit, j_rotor = P["link_mass_kg"], P["digit_mass_kg"], P["rotor_inertia_kg_m2"]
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
        self.palm = link(0.3, -1, (0, 0, 0), cz + 1, p.JOINT_FIXED, (0, 0, 1), (-0.03, 0, 0), (1e-4,) * 3,
                         _quat_from_matrix(self.R))
        self.carriage = (cx, cy, cz)
        i_prox = m_link * l1**2 / 12
        i_dist = m_link * l2**2 / 12
        for side in SIDES:
            f = self.fingers[side]
            g = f.geo
            motor = (0.0, ddh.MOTOR_Y_MM[side] * MM, 0.0)
            # Two proximal links on the motor axis; the rotor inertia sits on each.
            inert_p = (i_prox * 0.1 + 1e-7, i_prox + j_rotor, i_prox + j_rotor)
            # (listed depth first: PyBullet numbers the links of createMultiBody in DFS order)
            p0 = link(m_link, -1, motor, self.palm + 1, p.JOINT_REVOLUTE, (0, 0, 1), (l1 / 2, 0, 0), inert_p)
            d0 = link(m_link, -1, (l1, 0, 0), p0 + 1, p.JOINT_REVOLUTE, (0, 0, 1), (l2 / 2, 0, 0),
                      (i_dist * 0.1 + 1e-8, i_dist, i_dist))
            p1 = link(m_link, -1, motor, self.palm + 1, p.JOINT_REVOLUTE, (0, 0, 1), (l1 / 2, 0, 0), inert_p)
            # The digit: distal link box, fingertip bar at gamma, and (thumb) a flat face at beta at the tip.
            tx, ty = g["tip"]
            q = g["q"][0]
            l3 = ddh.L3_MM * MM
            # the thumb's bar stops 12 mm short of the tip, behind its nail (no blunt end in front of the face)
            lb = l3 - (0.012 if side == "R" else 0.0)
            half = [[l2 / 2, 0.003, w / 2], [lb / 2, 0.002, w / 2]]
            centres = [[l2 / 2, 0, 0], [l2 + 0.5 * lb * math.cos(q), 0.5 * lb * math.sin(q), 0]]
            quats = [ident, p.getQuaternionFromEuler([0, 0, q])]
            shape = p.createCollisionShapeArray([p.GEOM_BOX] * len(half), halfExtents=half,
                                                collisionFramePositions=centres, collisionFrameOrientations=quats)
            c_dig = ((l2 / 2 + 2 * centres[1][0]) / 3, (2 * centres[1][1]) / 3, 0.0)
            L = l2 + l3
            i_dig = m_digit * L**2 / 12
            dg = link(m_digit, shape, (l1, 0, 0), p1 + 1, p.JOINT_REVOLUTE, (0, 0, 1), c_dig,
                      (i_dig * 0.2, i_dig, i_dig))
            f.prox, f.distal, f.digit = (p0, p1), d0, dg
            f.geo["com_digit"] = c_dig
            if side == "R":
                # The thumb's flat face (paper A Fig. 2): a thin nail 20 mm long ending at the tip, its face on
                # the line at beta through the tip, its thickness behind the face (the side the tip bar is on),
                # so the leading edge is sharp. Its own link on a fixed joint, rotated by the link frame: in
                # PyBullet 3.2.7 a thin box given a rotated collision frame collides as if ~1 mm thicker on
                # one side (measured with getClosestPoints); in a rotated link frame it is exact.
                phi, hn = g["phi"][0], P["thumb_nail_half_m"]
                nx, ny = -math.sin(phi), math.cos(phi)
                centre = (tx - 0.010 * math.cos(phi) + hn * nx, ty - 0.010 * math.sin(phi) + hn * ny, 0.0)
                nail_shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.010, hn, w / 2])
                f.nail = link(0.001, nail_shape, centre, dg + 1, p.JOINT_FIXED, (0, 0, 1), (0, 0, 0),
                              (1e-8, 3.4e-8, 3.4e-8), p.getQuaternionFromEuler([0, 0, phi]))
                f.geo["nail_half"] = (0.010, hn, w / 2)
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
            for j in (f.digit, f.nail):
                if j >= 0:
                    p.changeDynamics(b, j, lateralFriction=mu, restitution=0.0)
        # free the revolute joints of PyBullet's default velocity motors
        revolute = [j for j in range(n) if jtypes[j] == p.JOINT_REVOLUTE]
        p.setJointMotorControlArray(b, revolute, p.VELOCITY_CONTROL, forces=[0.0] * len(revolute))
        colliding = [j for f in self.fingers.values() for j in (f.digit, f.nail) if j >= 0]
        for i, j in enumerate(colliding):
            for k in colliding[i + 1:]:
                p.setCollisionFilterPair(b, b, j, k, 0)
        self.set_thetas(thetas_deg)
        for side in SIDES:
            f = self.fingers[side]
            piv_p = [l2 - l2 / 2, 0.0, 0.0]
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
            a = p.multiplyTransforms(s0[0], s0[1], [l2 / 2, 0, 0], ident)[0]
            d = p.multiplyTransforms(s1[0], s1[1], [l2 - c[0], -c[1], 0.0], ident)[0]
            t = p.multiplyTransforms(s1[0], s1[1], [tx - c[0], ty - c[1], 0.0], ident)[0]
            err = max(err, math.dist(a, d))
            pts[s] = ((d[0], d[2]), (t[0], t[2]))
        return err, pts

    # -- commands -----------------------------------------------------------------------------------------
    def command_axis(self, axis: str, input_pos: float, pos_gain: float, vel_gain: float, bandwidth: float):
        ax = self.axes[axis]
        ax.set_input_pos(input_pos)
        ax.set_gains(pos_gain=pos_gain, vel_gain=vel_gain)
        if bandwidth != ax.config.input_filter_bandwidth:
            ax.set_bandwidth(bandwidth)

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
            for a, tau in zip(AXIS_ORDER, shaft_torques, strict=True):
                self.torque[a] = tau
            torques = [self._dir[a] * tau for a, tau in zip(AXIS_ORDER, shaft_torques, strict=True)]
            p.setJointMotorControlArray(self.body, self._motor_list, p.TORQUE_CONTROL, forces=torques)
            return
        torques = []
        torque, degrees, two_pi = self.torque, math.degrees, 2.0 * math.pi
        for (a, d, lo, off, ax, enc), st in zip(self._axis_steps, states[3:], strict=True):
            turns = d * (degrees(st[0]) - lo) / 360.0 + off
            vel = d * st[1] / two_pi
            if enc is None:
                ax.update(turns, vel)
            else:
                ax.update(*enc.update(turns))
            tau = ax.shaft_torque(vel)
            torque[a] = tau
            torques.append(d * tau)
        p.setJointMotorControlArray(self.body, self._motor_list, p.TORQUE_CONTROL, forces=torques)

    # -- truth and drawing ----------------------------------------------------------------------------------
    def digit_points(self) -> dict[str, tuple[tuple[float, float], tuple[float, float]]]:
        """Per side ((x, z) of the distal joint, (x, z) of the tip), world, m (the hand's plane is y ~ 0)."""
        return self.tick_state()[1]

    def _drawn(self):
        """(name, link, local position from the link's centre of mass, local quaternion, size)."""
        if hasattr(self, "_drawn_cache"):
            return self._drawn_cache
        p = self._p
        l1, l2, l3 = ddh.L1_MM * MM, ddh.L2_MM * MM, ddh.L3_MM * MM
        w = 0.012
        ident = [0, 0, 0, 1]
        # the palm: the two motor housings (GB54-2, 54 mm across) and their plate, drawn only (it does not
        # collide): 40 mm behind the motor axes, 124 mm across, 30 mm along the shafts; its centre of mass is
        # 30 mm behind the axes
        out = [("palm", self.palm, [0.01, 0, 0], ident, (0.04, 0.124, 0.03))]
        for s in SIDES:
            f = self.fingers[s]
            c = f.geo["com_digit"]
            q = f.geo["q"][0]
            out.append((f"prox{s}0", f.prox[0], [0, 0, 0], ident, (l1, 0.006, w)))
            out.append((f"prox{s}1", f.prox[1], [0, 0, 0], ident, (l1, 0.006, w)))
            out.append((f"distal{s}0", f.distal, [0, 0, 0], ident, (l2, 0.006, w)))
            out.append((f"distal{s}1", f.digit, [l2 / 2 - c[0], -c[1], 0], ident, (l2, 0.006, w)))
            mid = [l2 + 0.5 * l3 * math.cos(q) - c[0], 0.5 * l3 * math.sin(q) - c[1], 0]
            out.append((f"tip{s}", f.digit, mid, p.getQuaternionFromEuler([0, 0, q]), (l3, 0.004, w)))
            if f.nail >= 0:
                hx, hy, hz = f.geo["nail_half"]
                out.append((f"nail{s}", f.nail, [0, 0, 0], ident, (2 * hx, 2 * hy, 2 * hz)))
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
