"""Paper A's objects as rigid primitives, and the hard table they lie on.

Sizes: the authors' configs give object_length (along the scooping direction) and object_thickness
(``shared/reference/scooping_configs.csv``); the paper's Dimensions column is empty, so widths and masses are
stated here per object, with their reasoning. Every object is a maximal-coordinate body (CCD works there).

Friction (PyBullet: a pair's value is the product of both bodies'): table 0.5 (laminate), digits 0.5 (see
``ddh_hand``), objects 0.5 unless stated: object-table 0.25, object-digit 0.25 (DESIGN: card-nail 1.0 jams,
0.25 scoops), digit-table 0.25 (the thumb slides on the surface). Restitution 0 throughout (hard, lossy
impacts of small light parts; a bounce would be a plant artefact, not a finding).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

MM = 1e-3


@dataclass(frozen=True)
class ObjectSpec:
    """One object. Sizes in m along (scooping direction, across, thickness); shape "box" or "lens"."""

    name: str
    shape: str
    size: tuple[float, float, float]
    mass_kg: float
    friction: float
    break_force_n: float  # windowed mean normal force (digits on the object) that breaks it; inf = durable
    note: str
    edge_radius: float = 0.0  # rounding of the edges across the scooping direction, m (0: sharp box)


OBJECTS: dict[str, ObjectSpec] = {
    "domino_block": ObjectSpec(
        "domino_block", "box", (43 * MM, 21 * MM, 3 * MM), 0.004, 0.5, math.inf,
        "43 x 3 mm from hss_domino_fast; width 21 mm (a domino is twice as long as wide); 4 g (2.7 cm^3 of "
        "~1.5 g/cm^3 plastic); moulded edges rounded at 1 mm, assumed. The rounding decides both of its rows, in "
        "opposite directions (12 jittered trials of table1.toml each, 2 kHz): sharp edges pinch 11/12, scoop "
        "0/12 (the nail only pushes a vertical face along); 1 mm pinch 5/12, scoop 4/12; full 1.5 mm rounding "
        "pinch 0/12 (the tips close on its lower rounding and squeeze it up and out), scoop 8/12. Rigid contacts "
        "cannot show what lets a real nail under a sharp edge (paper A: a thumb harder than the object)",
        1.0 * MM),
    "go_stone": ObjectSpec(
        "go_stone", "lens", (23 * MM, 23 * MM, 6 * MM), 0.005, 0.5, math.inf,
        "23 mm diameter, 6 mm thick (hss_go_fast): a lens of two spherical caps (stacked discs); 5 g (glass or "
        "slate stones weigh 4-6 g)"),
    "thin_plastic_card": ObjectSpec(
        "thin_plastic_card", "box", (54 * MM, 86 * MM, 0.75 * MM), 0.005, 0.5, math.inf,
        "ISO/IEC 7810 ID-1 card 85.6 x 54 x 0.76 mm, scooped along its short side (object_length 54); 5 g (PVC); "
        "a plain box (DESIGN: thin parts as GEOM_BOX; sub-mm cylinders jitter on the table, their margin is "
        "comparable to their radius)"),
    "cracker": ObjectSpec(
        "cracker", "box", (88 * MM, 44 * MM, 5 * MM), 0.007, 0.5, 4.0,
        "88 x 5 mm (hss_cracker), 44 mm wide (a rectangular cracker, half as wide as long); 7 g. Breaks at a 4 N "
        "windowed mean digit force: crackers fail in bending at a few N, and the hand's stall force per finger "
        "(2 x 0.1 Nm at ~0.1 m) is about 2 N, so only a stiff pinch against the table or both digits reaches it; "
        "baked edges rounded at 1 mm", 1.0 * MM),
    "chip": ObjectSpec(
        "chip", "box", (40 * MM, 35 * MM, 1.5 * MM), 0.002, 0.5, 1.5,
        "a tortilla chip as a flat 40 x 35 x 1.5 mm plate: 40 mm from hss_doritos, whose 3 mm thickness is the "
        "chip's curvature, not modelled; 2 g; breaks at a 1.5 N "
        "windowed mean digit force (chip fracture forces are 1-3 N); edges fully round", 0.75 * MM),
    "acrylic_block": ObjectSpec(
        "acrylic_block", "box", (33 * MM, 33 * MM, 4 * MM), 0.005, 0.5, math.inf,
        "33 x 4 mm from hss_scoop_spd_exp, square (width assumed); PMMA 1.18 g/cm^3: 5 g; cut edges broken "
        "(deburred) at 1 mm, assumed: rounding below ~1 mm on a 4 mm block made it jitter on the table (edge "
        "cylinders of 0.3-0.5 mm radius: 7-23 % of ticks in contact at rest)", 1.0 * MM),
    "book": ObjectSpec(
        "book", "box", (148 * MM, 210 * MM, 8 * MM), 0.2, 0.5, math.inf,
        "148 x 8 mm from hss_wall_book (an A5 notebook, 148 x 210 mm, scooped across its short side); 80 sheets "
        "of 80 g/m^2 paper: 0.2 kg; spine and edges rounded at 2 mm", 2.0 * MM),
}

TABLE_FRICTION = 0.5
TABLE_HALF = (0.4, 0.4, 0.02)


def build_table(p) -> int:
    """A static box whose top face is z = 0 (a primitive: its margin is inside it)."""
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=list(TABLE_HALF))
    body = p.createMultiBody(0.0, shape, -1, [0.0, 0.0, -TABLE_HALF[2]])
    p.changeDynamics(body, -1, lateralFriction=TABLE_FRICTION, restitution=0.0)
    return body


WALL_HALF = (0.005, 0.15, 0.1)  # a 10 mm thick, 300 mm wide, 200 mm high wall (its size does not matter)


def build_wall(p, x_face: float) -> int:
    """A static vertical wall whose face toward -x is the plane x = `x_face` (world, m), standing on the table."""
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=list(WALL_HALF))
    body = p.createMultiBody(0.0, shape, -1, [x_face + WALL_HALF[0], 0.0, WALL_HALF[2]])
    p.changeDynamics(body, -1, lateralFriction=TABLE_FRICTION, restitution=0.0)
    return body


def lens_radius(diameter: float, thickness: float) -> float:
    """Sphere radius of each cap of a symmetric lens: (a^2 + h^2) / (2 h), a = d / 2, h = t / 2."""
    a, h = diameter / 2, thickness / 2
    return (a * a + h * h) / (2 * h)


def _lens_shape(p, spec: ObjectSpec, n_discs: int = 5) -> int:
    """A lens (two spherical caps) as coaxial cylinders, inscribed: disc k spans +-z_k at the lens radius there.

    Primitives, not a convex mesh: PyBullet meshes keep a ~1 mm margin (DESIGN) and the margin of a 6 mm stone
    would be a sixth of it. The rim steps (z_k = k t / (2 n)) stand for the caps' curvature.
    """
    d, t = spec.size[0], spec.size[2]
    R, h = lens_radius(d, t), t / 2
    radii, lengths = [], []
    for k in range(1, n_discs + 1):
        z = h * k / n_discs
        zr = z if k < n_discs else h * (n_discs - 0.5) / n_discs  # the crown disc: the radius half a step down
        radii.append(math.sqrt(max(R * R - (zr + R - h) ** 2, 0.0)))
        lengths.append(2 * z)
    n = len(radii)
    return p.createCollisionShapeArray([p.GEOM_CYLINDER] * n, radii=radii, lengths=lengths,
                                       collisionFramePositions=[[0, 0, 0]] * n)


def _rounded_box(p, spec: ObjectSpec) -> int:
    """A box whose four edges across the scooping direction (along y) are rounded at ``edge_radius``.

    Two boxes (the full length less the rounding at full thickness, the full length at the thickness less the
    rounding) and four cylinders along y at the edges: a rounded rectangle extruded across. The rounding is
    what a thumb's nail wedges under: a sharp 3 mm face met by a nail edge a fraction of a mm above the table
    only gets pushed along.
    """
    lx, ly, lz = spec.size
    r = min(spec.edge_radius, lz / 2, lx / 2)
    types, kw = [], {"halfExtents": [], "radii": [], "lengths": [], "collisionFramePositions": [],
                     "collisionFrameOrientations": []}
    along_y = p.getQuaternionFromEuler([math.pi / 2, 0, 0])

    def add(kind, half=(0, 0, 0), radius=0.0, length=0.0, pos=(0, 0, 0), orn=(0, 0, 0, 1)):
        types.append(kind)
        kw["halfExtents"].append(list(half))
        kw["radii"].append(radius)
        kw["lengths"].append(length)
        kw["collisionFramePositions"].append(list(pos))
        kw["collisionFrameOrientations"].append(list(orn))

    add(p.GEOM_BOX, half=(lx / 2 - r, ly / 2, lz / 2))
    if lz / 2 - r > 1e-6:
        add(p.GEOM_BOX, half=(lx / 2, ly / 2, lz / 2 - r))
    zs = (0.0,) if lz / 2 - r <= 1e-6 else (-(lz / 2 - r), lz / 2 - r)
    for x in (-(lx / 2 - r), lx / 2 - r):
        for z in zs:
            # 2 % thinner than the rounding: resting flat, only the boxes touch the table (cylinder-box line
            # contacts jitter in Bullet); at a nail or when tilted, the cylinders are the edge
            add(p.GEOM_CYLINDER, radius=0.98 * r, length=ly, pos=(x, 0, z), orn=along_y)
    return p.createCollisionShapeArray(types, **kw)


def build_object(p, spec: ObjectSpec, centre, yaw: float = 0.0, pitch: float = 0.0) -> int:
    """The object at `centre` (world, m), lying flat (its x along world x) unless rotated."""
    if spec.shape == "lens":
        shape = _lens_shape(p, spec)
    elif spec.edge_radius > 0:
        shape = _rounded_box(p, spec)
    else:
        shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[s / 2 for s in spec.size])
    body = p.createMultiBody(spec.mass_kg, shape, -1, list(centre), p.getQuaternionFromEuler([0.0, pitch, yaw]))
    p.changeDynamics(body, -1, lateralFriction=spec.friction, restitution=0.0, linearDamping=0.0,
                     angularDamping=0.0)
    return body
