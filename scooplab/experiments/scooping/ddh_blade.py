"""The blade of paper A's digits as PyBullet collision shapes: a thin plate's edge, face and bevel on fixed links of
the digit (`blade_links`, used by `ddh_hand.DDHHand`). Lengths m, angles rad, in the digit's link frame."""

from __future__ import annotations

import math

from scooplab.robots import ddh_inertia as I

EDGE_LENGTH_M = 0.0035  # the blade's last 3.5 mm, where it is under 0.85 mm thick: capsules (blade_links)


def blade_links(geo: dict, tip_face_m: float, width_m: float):
    """The blade, on three fixed links of the digit: [(name, frame origin in the digit's link frame, quaternion,
    [(kind "capsule" | "box", size, centre in the link frame)])]; capsules lie along the width (the link's z).

    The blade (finger_tip.STL): a flat inner face on the line at phi through the tip, the body 5 mm thick behind it,
    tapering over the last 26 mm (back bevel 10.46 deg) to a `tip_face_m` tip face. PyBullet gives a box a 1 mm
    collision margin that `changeDynamics` cannot change on a multibody link: a box collides exactly on its faces
    only when every half extent is above 1 mm, and its corners are rounded by 1 mm (measured with getClosestPoints:
    a 0.2 mm plate tilted 30 deg reaches 1.17 mm below its true corner). Capsules collide exactly (their margin is
    their radius). So:
    - "edge" (frame at the tip, x along the inner face toward the tip, y toward the back): two 0.01 mm capsules on
      the tip face's corners (a square tip face), then capsules inscribed between the inner face and the bevel,
      1.5 radii apart (the face ripples by a third of a radius: < 0.15 mm), over the first `EDGE_LENGTH_M`;
    - "blade" (same frame): the inner face as a box 2 mm thick from there on (its faces exact), and the 5 mm body
      behind the bevel. Between 3.5 and 9.7 mm from the tip that box stands up to 1.25 mm proud of the real bevel,
      on the back, where only the table can touch it, and then only at attack angles below 30 deg;
    - "bevel" (rotated by the bevel angle): the bevel's face as a 2 mm box, from where the wedge is 2 mm thick to
      the body.
    PyBullet keeps only the first 16 shapes of a compound, hence three links.
    """
    tx, ty = geo["tip"]
    phi, q = geo["phi"][0], geo["q"][0]
    sb = math.copysign(1.0, math.sin(phi - q))  # the back of the blade: the side the clevis bar is on
    t, lb, wh = tip_face_m, I.BLADE_BEVEL_LENGTH_M, width_m / 2
    tan_b, cos_b = math.tan(math.radians(I.BLADE_BEVEL_DEG)), math.cos(math.radians(I.BLADE_BEVEL_DEG))

    def inscribed(u):  # radius of the circle tangent to the face and the bevel, centred u behind the tip
        return (t + u * tan_b) / (1.0 + 1.0 / cos_b)

    half_box = 0.00101  # > PyBullet's 1 mm margin: faces exact
    tiny = 1e-5
    edge = [("capsule", (tiny, width_m - 2 * tiny), (-tiny, sb * tiny, 0.0)),
            ("capsule", (tiny, width_m - 2 * tiny), (-tiny, sb * (t - tiny), 0.0))]
    u = inscribed(0.0)
    while u < EDGE_LENGTH_M and len(edge) < 16:
        r = inscribed(u)
        edge.append(("capsule", (r, width_m - 2 * r), (-u, sb * r, 0.0)))
        u += 1.5 * r
    u_face = min(u, EDGE_LENGTH_M)
    body, th = I.BLADE_LENGTH_M - lb, I.BLADE_THICKNESS_M
    face = [("box", ((I.BLADE_LENGTH_M - u_face) / 2, half_box, wh),
             (-(u_face + I.BLADE_LENGTH_M) / 2, sb * half_box, 0.0)),
            ("box", (body / 2, th / 2, wh), (-(lb + body / 2), sb * th / 2, 0.0))]
    frame = (tx, ty, 0.0), _quat_z(phi)
    # the bevel: its outer face the line from the tip face's back corner at the bevel angle, from where the wedge is
    # 2 half_box thick to the body
    n = (-math.sin(phi), math.cos(phi))
    corner = (tx + sb * t * n[0], ty + sb * t * n[1], 0.0)
    lo, hi = (2 * half_box - t) / tan_b / cos_b, lb / cos_b
    bevel = ("bevel", corner, _quat_z(phi - sb * math.radians(I.BLADE_BEVEL_DEG)),
             [("box", ((hi - lo) / 2, half_box, wh), (-(lo + hi) / 2, -sb * half_box, 0.0))])
    return [("edge", *frame, edge), ("blade", *frame, face), bevel]


def _quat_z(angle: float) -> list[float]:
    return [0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)]
