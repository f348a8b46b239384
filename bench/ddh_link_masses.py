"""Mass properties of paper A's printed hand parts from the authors' STL files (issue 13, part 1 "Digits").

A script, not a test. The meshes are the authors' (``JS-RML/ddh_hardware``, folder ``stl/``); they are read at run
time from a directory you give and are not part of this project::

    pip install trimesh scipy          # trimesh is not a project dependency
    git -C <ddh_hardware git dir> show <commit>:stl/proximal_link.STL > /tmp/ddh_stl/proximal_link.STL   # etc.
    python bench/ddh_link_masses.py /tmp/ddh_stl --commit <commit> \
        --csv scooplab/robots/data/ddh_links.csv

Material model (see results/paper_a/ddh_link_masses.md for the reasoning):

- PLA, 1.24 g/cm^3 (NatureWorks Ingeo 4043D technical data sheet, 3D-printing monofilament grade: specific gravity
  1.24, ASTM D792).
- FDM print: a solid shell of thickness t (walls and top/bottom skins, taken as one isotropic offset of the surface)
  around a core filled at fraction f. Material points deeper than t below the surface (a Euclidean distance
  transform of a voxelisation of the mesh) are core. Three cases: low = 2 walls of 0.4 mm (t 0.8 mm) + 20 %
  infill (the common slicer default); nominal = 3 walls (t 1.2 mm) + 30 %; high = solid (100 %, what
  ../shared/reference/paper_a_evidence.md assumed). The authors state no print settings.
- Mass, centre of mass and inertia of the solid part are trimesh's exact mesh integrals; the infill case subtracts
  the missing core material (1 - f of each core voxel) from them, with the parallel-axis theorem.

Units: the STL files carry none. The script checks that the bearing bores (10 mm OD bearings, BOM) measure ~10
and the distal link's bores are 35 mm apart (l2 of the authors' driver), i.e. the files are in mm.

It also measures the fingertip blade (width, tip-face thickness, back-bevel angle, bevel length) and assembles the
digit body (distal tip link + fingertip, on its two screw holes) to check l3, gamma and beta against the driver's
geometry and give the digit's combined mass properties about the proximal joint.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

RHO_PLA_KG_M3 = 1240.0  # NatureWorks Ingeo 4043D TDS: specific gravity 1.24 (ASTM D792)
MM3_TO_CM3 = 1e-3
# (name, shell thickness t in mm, core infill fraction f)
CASES = {"low": (0.8, 0.20), "nominal": (1.2, 0.30), "high": (0.0, 1.00)}
CASE_TEXT = {"low": "2 walls x 0.4 mm (0.8 mm shell) + 20 % infill", "nominal": "3 walls (1.2 mm shell) + 30 % infill",
             "high": "solid (100 %)"}

# The hand's printed parts (README BOM counts); the calibration stand and arm are tools, not part of the hand.
PARTS = {
    "proximal_link": ("stl/proximal_link.STL", 4, "moving: on a motor rotor (two per finger); motor axis at the "
                      "bolt-circle centre (7.5, y, 20) mm, the distal-side bore at (7.5, y, 70): l1 = 50 mm"),
    "distal_link": ("stl/distal_link.STL", 2, "moving: the plain distal link of each finger; bores at z 7.5 "
                    "and 42.5 mm (l2 = 35 mm)"),
    "distal_tip_link": ("stl/distal_tip_link.STL", 2, "moving: the digit's distal link that carries the "
                        "fingertip; bores at z 7.5 (proximal joint) and 42.5 mm (distal joint D)"),
    "finger_tip": ("stl/finger_tip.STL", 2, "moving: the blade, the same part on finger and thumb (BOM 'Finger "
                   "Tip x2'); screwed to the distal tip link"),
    "magnet_holder": ("stl/magnet_holder.STL", 4, "on each rotor (encoder magnet): adds to the rotor inertia"),
    "bearing_spacer": ("stl/bearing_spacer.STL", 0, "in stl/ but not in the README's print list"),
    "motor_plate": ("stl/motor_plate.STL", 4, "static: stator mount (palm)"),
    "gripper_shell": ("stl/gripper_shell.STL", 1, "static: the palm/base"),
    "coupler": ("stl/coupler.STL", 1, "static: arm coupler"),
}


@dataclass
class MassProps:
    volume_mm3: float
    mass_kg: float
    com_mm: np.ndarray      # STL frame
    inertia_kg_m2: np.ndarray  # 3x3 about the COM, STL axes


def _pa(r_mm: np.ndarray) -> np.ndarray:
    """Parallel-axis matrix |r|^2 E - r r^T, in m^2, for r in mm."""
    r = np.asarray(r_mm, float) * 1e-3
    return np.dot(r, r) * np.eye(3) - np.outer(r, r)


def occupancy(mesh, pitch: float):
    """Voxel-centre occupancy of a watertight mesh by ray parity along z, vectorised per triangle."""
    lo = mesh.bounds[0] - pitch
    shape = np.ceil((mesh.bounds[1] - lo) / pitch).astype(int) + 2
    jitter = np.array([1.234567e-4, 2.345678e-4]) * pitch  # keep column lines off the mesh's edges
    cx = lo[0] + (np.arange(shape[0]) + 0.5) * pitch + jitter[0]
    cy = lo[1] + (np.arange(shape[1]) + 0.5) * pitch + jitter[1]
    cols, zs = [], []
    for tri in mesh.triangles:
        (x0, y0, z0), (x1, y1, z1), (x2, y2, z2) = tri
        den = (y1 - y2) * (x0 - x2) + (x2 - x1) * (y0 - y2)
        if abs(den) < 1e-12:
            continue  # vertical triangle: no column crosses it
        i = np.nonzero((cx >= min(x0, x1, x2)) & (cx <= max(x0, x1, x2)))[0]
        j = np.nonzero((cy >= min(y0, y1, y2)) & (cy <= max(y0, y1, y2)))[0]
        if not len(i) or not len(j):
            continue
        gx, gy = np.meshgrid(cx[i], cy[j], indexing="ij")
        a = ((y1 - y2) * (gx - x2) + (x2 - x1) * (gy - y2)) / den
        b = ((y2 - y0) * (gx - x2) + (x0 - x2) * (gy - y2)) / den
        c = 1.0 - a - b
        inside = (a >= 0) & (b >= 0) & (c >= 0)
        gi, gj = np.meshgrid(i, j, indexing="ij")
        cols.append(gi[inside] * shape[1] + gj[inside])
        zs.append((a * z0 + b * z1 + c * z2)[inside])
    col, z = np.concatenate(cols), np.concatenate(zs)
    order = np.lexsort((z, col))
    col, z = col[order], z[order]
    if len(col) % 2:
        raise ValueError("odd number of crossings: mesh not watertight for the parity test")
    start, end = col[0::2], col[1::2]
    if np.any(start != end):
        raise ValueError("unpaired crossings in a column")
    k0 = np.clip(np.ceil((z[0::2] - lo[2]) / pitch - 0.5), 0, shape[2]).astype(int)
    k1 = np.clip(np.ceil((z[1::2] - lo[2]) / pitch - 0.5), 0, shape[2]).astype(int)
    diff = np.zeros((shape[0] * shape[1], shape[2] + 1), np.int16)
    np.add.at(diff, (start, k0), 1)
    np.add.at(diff, (start, k1), -1)
    occ = np.cumsum(diff[:, :-1], axis=1).reshape(shape) > 0
    return occ, lo


def mass_properties(mesh, shell_mm: float, infill: float, pitch: float, rho: float = RHO_PLA_KG_M3,
                    voxels=None) -> tuple[MassProps, dict]:
    """Mass properties of the printed part: solid mesh integrals minus the missing (1 - infill) of the core."""
    solid_v = float(mesh.volume)
    m_s = rho * solid_v * 1e-9
    c_s = np.asarray(mesh.center_mass, float)
    i_s = np.asarray(mesh.moment_inertia, float) * rho * 1e-15  # trimesh: density 1, about the COM, mm^5
    info = {"voxel_pitch_mm": pitch, "core_fraction": 0.0, "voxel_volume_error": float("nan")}
    if infill >= 1.0:
        return MassProps(solid_v, m_s, c_s, i_s), info
    from scipy.ndimage import distance_transform_edt

    occ, lo = voxels if voxels is not None else occupancy(mesh, pitch)
    info["voxel_volume_error"] = occ.sum() * pitch**3 / solid_v - 1.0
    depth = distance_transform_edt(occ, sampling=pitch) - 0.5 * pitch  # centre depth below the surface
    core = occ & (depth > shell_mm)
    idx = np.argwhere(core)
    v_core = len(idx) * pitch**3
    info["core_fraction"] = v_core / solid_v
    if not len(idx):
        return MassProps(solid_v, m_s, c_s, i_s), info
    pts = lo + (idx + 0.5) * pitch
    m_d = rho * (1.0 - infill) * v_core * 1e-9
    c_d = pts.mean(axis=0)
    r = (pts - c_d) * 1e-3
    self_i = pitch**2 * 1e-6 / 6.0  # a voxel's own inertia per unit mass about its centre, m^2
    i_d = (m_d / len(pts)) * (np.sum(r * r) * np.eye(3) - r.T @ r) + m_d * self_i * np.eye(3)
    m = m_s - m_d
    c = (m_s * c_s - m_d * c_d) / m
    i = (i_s + m_s * _pa(c_s - c)) - (i_d + m_d * _pa(c_d - c))
    return MassProps(solid_v, m, c, i), info


def pick_pitch(mesh, max_voxels: float) -> float:
    return float(max(0.05, (np.prod(mesh.extents + 0.5) / max_voxels) ** (1 / 3)))


def section_loops(mesh, normal_axis: int, at: float | None = None):
    """Closed loops of the section normal to ``normal_axis`` (at its mid-plane unless ``at``), largest first:
    (area mm^2, centroid as a 3D point on the plane)."""
    n = np.zeros(3)
    n[normal_axis] = 1.0
    o = mesh.bounds.mean(axis=0)
    if at is not None:
        o[normal_axis] = at
    sec = mesh.section(plane_origin=o, plane_normal=n)
    keep = [k for k in range(3) if k != normal_axis]
    out = []
    for d in sec.discrete:
        x, y = d[:, keep[0]], d[:, keep[1]]
        cr = x[:-1] * y[1:] - x[1:] * y[:-1]
        a = 0.5 * cr.sum()
        c = o.copy()
        c[keep] = np.array([((x[:-1] + x[1:]) * cr).sum(), ((y[:-1] + y[1:]) * cr).sum()]) / (6 * a)
        out.append((abs(a), c))
    return sorted(out, key=lambda t: -t[0])


def bore_loops(mesh, normal_axis: int):
    """Mid-plane section loops as (area, centroid in the plane's two other axes), and those axes."""
    keep = [k for k in range(3) if k != normal_axis]
    return [(a, c[keep]) for a, c in section_loops(mesh, normal_axis)], keep


def check_units(meshes) -> list[str]:
    """Bearing bores ~10 mm (BOM: 10 mm OD bearings) and l2 = 35 mm between the distal link's bores: mm."""
    notes = []
    loops, _ = bore_loops(meshes["distal_link"], 1)
    bores = [(2 * math.sqrt(a / math.pi), c) for a, c in loops[1:]]
    d_mean = float(np.mean([d for d, _ in bores]))
    spacing = float(np.linalg.norm(bores[0][1] - bores[1][1]))
    notes.append(f"distal_link bores: diameter {d_mean:.2f}, {spacing:.2f} apart (BOM bearing OD 10 mm, l2 35 mm)")
    if not (9.0 < d_mean < 11.0 and 34.0 < spacing < 36.0):
        raise SystemExit("units check failed: the STL files are not in mm as assumed")
    loops, _ = bore_loops(meshes["proximal_link"], 1)
    (_, bore), small = loops[1], [c for _, c in loops[2:4]]
    axis = 0.5 * (small[0] + small[1])
    notes.append(f"proximal_link: motor axis (rotor bolt-circle centre) at {axis.round(2)} (x, z), distal bore at "
                 f"{bore.round(2)}: l1 = {np.linalg.norm(bore - axis):.2f} mm")
    return notes


def blade_geometry(tip_mesh) -> dict:
    """Width, tip face, back bevel of the fingertip: its profile at mid-width (x = width, y = thickness, z = length)."""
    ext = tip_mesh.extents
    sec = tip_mesh.section(plane_origin=[tip_mesh.bounds.mean(axis=0)[0], 0, 0], plane_normal=[1, 0, 0])
    prof = max(sec.discrete, key=len)[:, 1:]  # (y, z)
    pts = np.unique(np.round(prof, 4), axis=0)
    z_tip = pts[:, 1].max()
    at_tip = pts[np.abs(pts[:, 1] - z_tip) < 1e-3]
    tip_face = float(at_tip[:, 0].max() - at_tip[:, 0].min())
    back_tip = at_tip[np.argmax(at_tip[:, 0])]
    # the back face: walk the profile from the tip's back corner, away from the tip face, while it stays straight
    ring = np.round(prof[:-1], 4)
    n = len(ring)
    k = int(np.nonzero(np.all(np.abs(ring - back_tip) < 1e-3, axis=1))[0][0])
    step = -1 if abs(ring[(k - 1) % n][1] - z_tip) > 1e-3 else 1
    start = ring[(k + step) % n]
    direction = (start - back_tip) / np.linalg.norm(start - back_tip)
    j = k + 2 * step
    while True:
        cand = ring[j % n]
        v = cand - back_tip
        if abs(direction[0] * v[1] - direction[1] * v[0]) > 1e-3 * np.linalg.norm(v):
            break
        start, j = cand, j + step
    dy, dz = back_tip[0] - start[0], back_tip[1] - start[1]
    inner = pts[np.abs(pts[:, 0] - pts[:, 0].min()) < 1e-3]
    return {"width_mm": float(ext[0]), "length_mm": float(ext[2]), "max_thickness_mm": float(start[0]),
            "tip_face_mm": tip_face, "bevel_deg": math.degrees(math.atan2(abs(dy), abs(dz))),
            "bevel_length_mm": float(abs(dz)), "bevel_start": start, "back_tip": back_tip,
            "inner_face_z_mm": (float(inner[:, 1].min()), float(inner[:, 1].max()))}


def _kabsch(src_pts: np.ndarray, dst_pts: np.ndarray) -> tuple[np.ndarray, float]:
    """Proper rigid transform (4x4) taking src_pts to dst_pts in least squares, and its RMS residual."""
    cs, cd = src_pts.mean(axis=0), dst_pts.mean(axis=0)
    u, _, vt = np.linalg.svd((src_pts - cs).T @ (dst_pts - cd))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    R = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, cd - R @ cs
    res = float(np.sqrt(np.mean(np.sum((src_pts @ R.T + T[:3, 3] - dst_pts) ** 2, axis=1))))
    return T, res


def _small_loops(mesh, normal_axis: int, at: float):
    """Centres of the ~3 mm screw holes (loops under 20 mm^2) in the section at ``at``."""
    return [c for a, c in section_loops(mesh, normal_axis, at) if a < 20.0]


def assemble_digit(link, tip):
    """Place the fingertip on the distal tip link by its two screw holes; returns (4x4 transform, check dict).

    The link (4 mm thick along y) sits in the fingertip's clevis (two tabs across x, centred at x = 10): the
    fingertip's hole axis (x) is the link's y, mid-planes matched (x = 10 -> y = 2), hole centre to hole centre.
    Of the two hole assignments and the two senses of the axis, the proper rigid fits are kept and, of those, the
    one whose blade tip lies farthest from the joints. The result is checked against the driver's l3, gamma, beta.
    """
    holes_l = _small_loops(link, 1, 2.0)
    tab = 0.5 * (4.75 + 7.75)  # through one clevis tab (x 4.75-7.75 mm); the hole axis is x, centred at x = 10
    holes_t = [c * [0.0, 1.0, 1.0] + [10.0, 0.0, 0.0] for c in _small_loops(tip, 0, tab)]
    if len(holes_l) != 2 or len(holes_t) != 2:
        raise ValueError("expected two screw holes on the distal tip link and on the fingertip")
    prox, dist = np.array([7.5, 2.0, 7.5]), np.array([7.5, 2.0, 42.5])  # the link's bores
    blade = blade_geometry(tip)
    tip_pt = np.array([10.0, 0.0, blade["length_mm"]])  # blade tip, inner-face corner, at mid-width
    best = None
    for s in (1.0, -1.0):
        for a, b in ((0, 1), (1, 0)):
            src_pts = np.array([holes_t[a], holes_t[b], holes_t[a] + [1.0, 0, 0]])
            dst_pts = np.array([holes_l[0], holes_l[1], holes_l[0] + [0, s, 0]])
            T, res = _kabsch(src_pts, dst_pts)
            if res > 0.05:
                continue
            t_link = T[:3, :3] @ tip_pt + T[:3, 3]
            reach = float(np.linalg.norm(t_link - prox))
            if best is None or reach > best[0]:
                best = (reach, T, t_link, res)
    _, T, t_link, res = best
    l2_vec, l3_vec = dist - prox, t_link - dist
    gamma = math.degrees(math.acos(np.dot(-l2_vec, l3_vec) / np.linalg.norm(l2_vec) / np.linalg.norm(l3_vec)))
    inner_dir = T[:3, :3] @ np.array([0.0, 0.0, -1.0])  # the flat inner face, from the tip back toward the link
    beta = math.degrees(math.acos(np.dot(-l2_vec, -inner_dir) / np.linalg.norm(l2_vec)))
    return T, {"tip_in_link": t_link, "l3_mm": float(np.linalg.norm(l3_vec)), "gamma_deg": gamma,
               "beta_deg": beta, "fit_rms_mm": res}


def combine(parts: list[MassProps]) -> MassProps:
    m = sum(p.mass_kg for p in parts)
    c = sum(p.mass_kg * p.com_mm for p in parts) / m
    i = sum(p.inertia_kg_m2 + p.mass_kg * _pa(p.com_mm - c) for p in parts)
    return MassProps(sum(p.volume_mm3 for p in parts), m, c, i)


def transformed(p: MassProps, T: np.ndarray) -> MassProps:
    R = T[:3, :3]
    return MassProps(p.volume_mm3, p.mass_kg, R @ p.com_mm + T[:3, 3], R @ p.inertia_kg_m2 @ R.T)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stl_dir", type=Path, help="directory holding the authors' stl/*.STL files")
    ap.add_argument("--commit", default="", help="the ddh_hardware commit the files came from")
    ap.add_argument("--csv", type=Path, default=None, help="write the table here")
    ap.add_argument("--max-voxels", type=float, default=8e6, help="voxel budget per part (sets the pitch)")
    ap.add_argument("--parts", nargs="*", default=list(PARTS))
    args = ap.parse_args(argv)
    try:
        import trimesh
    except ImportError:
        print("needs trimesh: pip install trimesh scipy", file=sys.stderr)
        return 2

    meshes = {}
    for name in args.parts:
        f = args.stl_dir / Path(PARTS[name][0]).name
        m = trimesh.load(f, force="mesh")
        if not (m.is_watertight and m.is_winding_consistent and m.volume > 0):
            raise SystemExit(f"{f}: not a closed, consistently wound mesh")
        meshes[name] = m
    print("units:")
    for line in check_units(meshes):
        print("  " + line)

    rows, props = [], {}
    for name, m in meshes.items():
        pitch = pick_pitch(m, args.max_voxels)
        vox = occupancy(m, pitch)
        res = {c: mass_properties(m, t, f, pitch, voxels=vox) for c, (t, f) in CASES.items()}
        props[name] = {c: r[0] for c, r in res.items()}
        nom, info = res["nominal"]
        frac = {c: r[0].mass_kg / (RHO_PLA_KG_M3 * m.volume * 1e-9) for c, r in res.items()}
        I = nom.inertia_kg_m2
        path, count, role = PARTS[name]
        rows.append({
            "part": name, "stl_path": path, "repo_commit": args.commit,
            "volume_cm3": f"{m.volume * MM3_TO_CM3:.4f}",
            "solid_fraction_low": f"{frac['low']:.3f}", "solid_fraction_high": f"{frac['high']:.3f}",
            "mass_g_low": f"{res['low'][0].mass_kg * 1e3:.3f}", "mass_g_nominal": f"{nom.mass_kg * 1e3:.3f}",
            "mass_g_high": f"{res['high'][0].mass_kg * 1e3:.3f}",
            "com_x_mm": f"{nom.com_mm[0]:.3f}", "com_y_mm": f"{nom.com_mm[1]:.3f}", "com_z_mm": f"{nom.com_mm[2]:.3f}",
            "ixx": f"{I[0, 0]:.4e}", "iyy": f"{I[1, 1]:.4e}", "izz": f"{I[2, 2]:.4e}",
            "ixy": f"{I[0, 1]:.4e}", "ixz": f"{I[0, 2]:.4e}", "iyz": f"{I[1, 2]:.4e}",
            "notes": (f"x{count} in the BOM; {role}; nominal solid fraction {frac['nominal']:.3f}; PLA 1.24 g/cm3; "
                      f"low {CASE_TEXT['low']}, nominal {CASE_TEXT['nominal']}, high {CASE_TEXT['high']}; voxel "
                      f"pitch {pitch:.3f} mm (voxel volume {100 * info['voxel_volume_error']:+.2f} % vs mesh); "
                      f"COM nominal, STL frame (mm); inertia nominal, about the COM, STL axes"),
        })
        print(f"{name:16s} V {m.volume * MM3_TO_CM3:7.3f} cm3  mass g low {res['low'][0].mass_kg * 1e3:7.2f} "
              f"nom {nom.mass_kg * 1e3:7.2f} high {res['high'][0].mass_kg * 1e3:7.2f}  com {nom.com_mm.round(2)}  "
              f"diag I {np.diag(I)}  pitch {pitch:.3f} vox err {100 * info['voxel_volume_error']:+.2f}%")

    if "proximal_link" in props:
        axis = np.array([7.5, 2.0, 20.0])
        for c, p in props["proximal_link"].items():
            d = p.com_mm - axis
            r = math.hypot(d[0], d[2])
            print(f"proximal_link {c}: COM {r:.2f} mm from the motor axis; I about the motor axis (y) "
                  f"{p.inertia_kg_m2[1, 1] + p.mass_kg * (r * 1e-3) ** 2:.4e} kg m2")
    for name, joint in (("distal_link", (7.5, 2.0, 7.5)),):
        if name in props:
            for c, p in props[name].items():
                d = p.com_mm - np.array(joint)
                r = math.hypot(d[0], d[2])
                print(f"{name} {c}: COM {r:.2f} mm from its bore at z 7.5; I about it (y) "
                      f"{p.inertia_kg_m2[1, 1] + p.mass_kg * (r * 1e-3) ** 2:.4e} kg m2")

    if "finger_tip" in meshes:
        b = blade_geometry(meshes["finger_tip"])
        print(f"blade: width {b['width_mm']:.2f} mm, tip face {b['tip_face_mm']:.3f} mm, back bevel "
              f"{b['bevel_deg']:.2f} deg over the last {b['bevel_length_mm']:.2f} mm (from {b['max_thickness_mm']:.2f} "
              f"mm thick to the tip face), flat inner face z {b['inner_face_z_mm']} mm, blade length "
              f"{b['length_mm']:.2f} mm")
    if "finger_tip" in meshes and "distal_tip_link" in meshes:
        T, chk = assemble_digit(meshes["distal_tip_link"], meshes["finger_tip"])
        print(f"digit assembly: tip at {chk['tip_in_link'].round(2)} (link frame, mm); l3 {chk['l3_mm']:.2f} mm "
              f"(driver 80.04), gamma {chk['gamma_deg']:.2f} deg (driver 160.66), beta {chk['beta_deg']:.2f} deg "
              f"(driver 150)")
        prox = np.array([7.5, 2.0, 7.5])
        for c in CASES:
            dig = combine([props["distal_tip_link"][c], transformed(props["finger_tip"][c], T)])
            d = dig.com_mm - prox
            along = d[2]  # l2 direction is link +z
            r = math.hypot(d[0], d[2])
            print(f"digit body (distal tip link + fingertip, printed parts only) {c}: {dig.mass_kg * 1e3:.2f} g, COM "
                  f"{r:.2f} mm from the proximal joint ({along:.2f} along l2, {d[0]:.2f} across, link frame), "
                  f"I about the COM (y) {dig.inertia_kg_m2[1, 1]:.4e}, about the proximal joint "
                  f"{dig.inertia_kg_m2[1, 1] + dig.mass_kg * (r * 1e-3) ** 2:.4e} kg m2")

    if args.csv:
        args.csv.parent.mkdir(parents=True, exist_ok=True)
        with open(args.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
            w.writeheader()
            w.writerows(rows)
        print(f"wrote {args.csv}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
