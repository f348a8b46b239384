"""Digitize the authors' UR10 TCP z-speed plot around a collision and fit the arm's response to the lift speedl.

Not a test: run ``python bench/arm_plot_digitize.py [--png PATH] [--mirror GITDIR]``. The evidence is the
public repository JS-RML/high_speed_scooping (mirrored as a bare git directory, default below):

* ``HEAD:media/plot_light/spd.png`` (committed 2022-03-01 in 73b328e, the README's figure): x 0-2.5 s, y m/s,
  solid red = measured ``get_tcp_speed()[2]``, dashed red = ``get_cmd_spd`` (data_logger.py), vertical dashed
  grey = collision detection. A run at 0.40 m/s, slow_dist 0.02 (acc_slow = 0.40^2 / 0.04 = 4 m/s^2),
  lift_vel 0.40, stop_acc 5.
* ``media/plot_light/data.json`` at three earlier commits (2022-01-28, the same configuration, removed in
  73b328e): the raw logs behind the earlier versions of the figure, speed samples every ~7 ms (10 Hz in
  8d4838b), printed here beside the PNG's samples.

What the script does, in order: calibrates pixel -> data from the axes frame and the grid lines (x: the
frame's edges are the 0.0 and 2.5 s ticks, 4 grid lines between; y: the 5 grid lines are -0.4 ... 0.4 m/s),
finds the collision line (the grey column), separates the solid curve from the dashed one (connected
components of the red pixels: a dash is a small component), traces the solid curve's centre column by
column, finds the polyline's corners (Ramer-Douglas-Peucker, then each corner refined as the intersection of
the straight fits on both sides) and prints them relative to the collision line: each corner is one logged
sample, the straight pieces between corners are matplotlib joining samples. Then it fits the response to the
post-collision ``speedl([0, 0, 0.40], 4)`` under two rules (see results/paper_a/arm_response.md):

* R1, one ramp: after a latency d the speed ramps at a single acceleration a until the lift speed (the rule
  scooplab.robots.speedl declares: a reversing command runs at reverse_acc all the way);
* R2, shed then commanded: after d the velocity opposing the new command is shed at a_rev, then the speed
  climbs to the lift speed at the commanded a (the alternative, not chosen: it needs a_rev >= ~20 m/s^2).

Ranges: each corner is read to +-1.5 px (2.7 ms, 0.003 m/s), and a logged value may be up to one real-time
packet (8 ms at the UR's 125 Hz) older than its timestamp; the fits are taken at every corner of that box.
A bigger caveat, printed with the numbers: the logger reads the speed last in each sample, after the ODrive
reads, so after the collision (one sample per ~54 ms) a value may be up to one logger period younger than
its timestamp. The January logs are fitted with the same response shapes (rms over 0..+250 ms).
"""

from __future__ import annotations

import argparse
import io
import itertools
import json
import subprocess
from pathlib import Path

import numpy as np
from matplotlib import image as mpimg

MIRROR = Path("/work/.mirror/JS-RML+high_speed_scooping/repo")
PNG_REV = "HEAD:media/plot_light/spd.png"
# the January 2022 raw logs (same configuration, 0.40 m/s, slow_dist 0.02, stop_acc 5), newest first
# 8d4838b logs the speed after a blocking getl(wait=True) (the next 10 Hz secondary-interface packet): each value
# is read up to 100 ms after its timestamp, so its times say little
JSON_REVS = {"930ed59": "930ed596422db9abbd9227ea2d875a238cf0b093",
             "bb5c4e2": "bb5c4e2a1727ecdc5ab23568fcb4330cdd3f0108",
             "8d4838b": "8d4838b00dfa6f276fd31d4b637652e43bd00526"}

X_TICKS_S = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5)  # left frame edge, 4 grid lines, right frame edge (tick labels)
Y_TICKS_M_S = (0.4, 0.2, 0.0, -0.2, -0.4)   # the 5 horizontal grid lines, top to bottom (tick labels)
RED = (214, 39, 40)                          # matplotlib tab:red
GRID_GREY, LINE_GREY = 204, 169              # grid lines; the collision line (darkgray)
MIN_SOLID_PX = 150                           # a dash of the dashed line is ~40 px; the solid pieces are larger
READ_PX = 1.5                                # corner reading uncertainty, pixels
STALE_S = 0.008                              # a logged speed may be one 125 Hz packet old
ONSET = 0.05                                 # a sample more than 5 % off the slam speed: the response has begun

V_SLAM, V_LIFT, A_CMD = -0.40, 0.40, 4.0     # the run: speedl(-0.40) slam, speedl(+0.40, 4) after detection
SMACK_ACC, LIFT_DIST, STOP_ACC = 0.40, 0.22, 5.0  # the rest of its configuration (hss_*.yaml, 0.40 m/s)


# -- the image ----------------------------------------------------------------------------------------------
def load_png(path: str | None, mirror: Path) -> np.ndarray:
    """RGB as uint8, from a file or from the mirror's git object."""
    if path:
        a = mpimg.imread(path)
    else:
        raw = subprocess.run(["git", "-C", str(mirror), "show", PNG_REV], check=True, capture_output=True).stdout
        a = mpimg.imread(io.BytesIO(raw), format="png")
    return (np.asarray(a)[..., :3] * 255).round().astype(int)


def _groups(idx: np.ndarray) -> list[float]:
    """Centres (pixel-edge coordinates: pixel i spans [i, i+1]) of runs of adjacent indices."""
    out, run = [], [int(idx[0])] if len(idx) else []
    for i in idx[1:]:
        if i == run[-1] + 1:
            run.append(int(i))
        else:
            out.append((run[0] + run[-1] + 1) / 2)
            run = [int(i)]
    if run:
        out.append((run[0] + run[-1] + 1) / 2)
    return out


def calibrate(img: np.ndarray) -> dict:
    """Pixel -> data maps from the frame and the grid, and the collision line's time."""
    grey = img.std(axis=2) < 3
    dark = grey & (img.sum(axis=2) < 150)
    h, w = dark.shape
    fx = _groups(np.where(dark.sum(axis=0) > 0.5 * h)[0])
    fy = _groups(np.where(dark.sum(axis=1) > 0.5 * w)[0])
    left, right, top, bottom = fx[0], fx[-1], fy[0], fy[-1]
    r0, r1, c0, c1 = int(top) + 2, int(bottom) - 2, int(left) + 2, int(right) - 2
    inner = np.zeros_like(grey)
    inner[r0:r1, c0:c1] = True
    grid = grey & inner & (np.abs(img[..., 0] - GRID_GREY) <= 8)
    gx = _groups(np.where(grid.sum(axis=0) > 0.6 * (r1 - r0))[0])
    gy = _groups(np.where(grid.sum(axis=1) > 0.6 * (c1 - c0))[0])
    if len(gx) != len(X_TICKS_S) - 2 or len(gy) != len(Y_TICKS_M_S):
        raise SystemExit(f"calibration: found {len(gx)} vertical and {len(gy)} horizontal grid lines, "
                         f"expected {len(X_TICKS_S) - 2} and {len(Y_TICKS_M_S)}")
    px_x = np.array([left, *gx, right])
    kx, bx = np.polyfit(px_x, X_TICKS_S, 1)
    ky, by = np.polyfit(gy, Y_TICKS_M_S, 1)
    line = grey & inner & (np.abs(img[..., 0] - LINE_GREY) <= 8)
    lc = _groups(np.where(line.sum(axis=0) > 0.3 * (r1 - r0))[0])
    if len(lc) != 1:
        raise SystemExit(f"calibration: expected one collision line, found columns {lc}")
    return {"kx": kx, "bx": bx, "ky": ky, "by": by, "frame": (left, right, top, bottom), "grid_x": gx,
            "grid_y": gy, "res_x_px": np.abs(px_x * kx + bx - X_TICKS_S).max() / kx,
            "res_y_px": np.abs(np.array(gy) * ky + by - Y_TICKS_M_S).max() / abs(ky),
            "line_px": lc[0], "t_col": kx * lc[0] + bx, "inner": (r0, r1, c0, c1)}


def red_weight(img: np.ndarray) -> np.ndarray:
    """0..1 coverage of tab:red per pixel (anti-aliased against white), 0 for anything not red."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    redish = (r - g > 40) & (np.abs(g - b) < 20)
    return np.where(redish, np.clip((255 - g) / (255 - RED[1]), 0, 1), 0.0)


def components(mask: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """8-connected labels (0 = background) and each label's size (index = label)."""
    lab = np.zeros(mask.shape, dtype=int)
    sizes = [0]
    h, w = mask.shape
    for r0, c0 in zip(*np.nonzero(mask), strict=True):
        if lab[r0, c0]:
            continue
        n = len(sizes)
        lab[r0, c0], stack, size = n, [(r0, c0)], 0
        while stack:
            r, c = stack.pop()
            size += 1
            for dr, dc in itertools.product((-1, 0, 1), repeat=2):
                rr, cc = r + dr, c + dc
                if 0 <= rr < h and 0 <= cc < w and mask[rr, cc] and not lab[rr, cc]:
                    lab[rr, cc] = n
                    stack.append((rr, cc))
        sizes.append(size)
    return lab, sizes


def cmd_polyline(t_col: float) -> np.ndarray:
    """The dashed line as data_logger.get_cmd_spd draws it for this run (ms rounding as there): (t s, v m/s)."""
    t_lift_acc = V_LIFT / A_CMD                                  # 0.1 s: the -v -> +v ramp drawn in one t_liftAcc
    t_const = (LIFT_DIST - 0.5 * A_CMD * t_lift_acc ** 2) / V_LIFT
    t_wp = [0.0, 0.130, 0.130 + round(-V_SLAM / SMACK_ACC) * 1.0, t_col, t_col + t_lift_acc,
            t_col + t_lift_acc + t_const, t_col + t_lift_acc + t_const + V_LIFT / STOP_ACC, 2.5]
    return np.array([t_wp, [0.0, 0.0, V_SLAM, V_SLAM, V_LIFT, V_LIFT, 0.0, 0.0]]).T


def band(poly_px: np.ndarray, c: int, half: float) -> tuple[float, float]:
    """Rows the polyline (pixel coordinates, x increasing) covers within column c, widened by `half`."""
    xs = np.array([c, c + 0.5, c + 1.0])
    ys = np.interp(xs, poly_px[:, 0], poly_px[:, 1])
    inside = poly_px[(poly_px[:, 0] > c) & (poly_px[:, 0] < c + 1), 1]
    ys = np.concatenate([ys, inside])
    return ys.min() - half, ys.max() + half


def trace(weight: np.ndarray, keep: np.ndarray, cal: dict, avoid: np.ndarray | None = None,
          half: float = 2.5) -> np.ndarray:
    """The kept pixels' centre per column, as (column centre, row centre) in pixel-edge coordinates; one run
    per column (the one nearest the previous centre where there are several). With `avoid` (a polyline in
    pixels, the dashed line), a run that comes within `half` px of it is left out: there the two lines merge
    and the centre is the dashed line's as much as the solid's."""
    r0, r1, c0, c1 = cal["inner"]
    pts, prev = [], None
    for c in range(c0, c1):
        rows = np.where(keep[r0:r1, c])[0] + r0
        if not len(rows):
            continue
        runs = np.split(rows, np.where(np.diff(rows) > 1)[0] + 1)
        cents = [float(np.average(rr + 0.5, weights=weight[rr, c])) for rr in runs]
        j = 0 if prev is None else int(np.argmin([abs(v - prev) for v in cents]))
        prev = cents[j]
        if avoid is not None:
            lo, hi = band(avoid, c, half)
            if runs[j][0] + 0.5 <= hi and runs[j][-1] + 0.5 >= lo:
                continue
        pts.append((c + 0.5, cents[j]))
    return np.array(pts)


def rdp(p: np.ndarray, eps: float) -> list[int]:
    """Ramer-Douglas-Peucker: indices of the kept points of the polyline p (N x 2)."""
    if len(p) < 3:
        return list(range(len(p)))
    a, b = p[0], p[-1]
    d = b - a
    n = np.hypot(*d)
    dist = np.abs(d[0] * (p[:, 1] - a[1]) - d[1] * (p[:, 0] - a[0])) / n if n else np.hypot(*(p - a).T)
    k = int(np.argmax(dist))
    if dist[k] <= eps:
        return [0, len(p) - 1]
    left, right = rdp(p[:k + 1], eps), rdp(p[k:], eps)
    return left[:-1] + [i + k for i in right]


def corners(pts: np.ndarray, eps_px: float = 1.5, short_px: float = 6.0,
            margin_px: float = 2.0) -> list[tuple[float, float]]:
    """The polyline's corners (pixel coordinates). Ramer-Douglas-Peucker cuts the trace into straight pieces;
    a piece shorter than `short_px` is the blunt (round-joined, anti-aliased) tip of a corner and is dropped;
    each corner is then the intersection of straight fits to the two pieces beside it (their points more
    than `margin_px` from the ends), or the middle of the dropped tip where the fits are nearly parallel."""
    keep = rdp(pts, eps_px)
    x = pts[:, 0]
    pieces = [(keep[j], keep[j + 1]) for j in range(len(keep) - 1) if x[keep[j + 1]] - x[keep[j]] >= short_px]

    def fit(i0, i1):
        sel = (x >= x[i0] + margin_px) & (x <= x[i1] - margin_px)
        if sel.sum() < 3:
            sel = (x >= x[i0]) & (x <= x[i1])
        return np.polyfit(x[sel], pts[sel, 1], 1)

    out = []
    for (a0, a1), (b0, b1) in itertools.pairwise(pieces):
        fa, fb = fit(a0, a1), fit(b0, b1)
        mid = ((x[a1] + x[b0]) / 2, (pts[a1, 1] + pts[b0, 1]) / 2)
        c = mid
        if abs(fa[0] - fb[0]) > 1e-3:
            xc = (fb[1] - fa[1]) / (fa[0] - fb[0])
            if x[a1] - short_px <= xc <= x[b0] + short_px:
                c = (xc, fa[0] * xc + fa[1])
        out.append(c)
    return out


# -- the fits -----------------------------------------------------------------------------------------------
def fit_r1(a_pt, b_pt, v_slam=V_SLAM):
    """One ramp through the samples A (still ~slam speed) and B: acceleration, latency (s, m/s^2)."""
    (ta, va), (tb, vb) = a_pt, b_pt
    a = (vb - va) / (tb - ta)
    return (ta - (va - v_slam) / a), a


def fit_r2(a_pt, b_pt, v_slam=V_SLAM, a_cmd=A_CMD):
    """Shed then commanded: B lies on the commanded climb from zero, so zero is reached at tb - vb / a_cmd;
    the shed from A's speed to zero takes the rest. Returns (latency, a_rev, zero time); a_rev inf if none."""
    (ta, va), (tb, vb) = a_pt, b_pt
    t0 = tb - vb / a_cmd
    if t0 <= ta:
        return ta, float("inf"), t0
    a_rev = -va / (t0 - ta)
    return ta - (va - v_slam) / a_rev, a_rev, t0


def box(pt, dt_read, dv_read, stale=STALE_S):
    """The corners of a sample's uncertainty box: time [t - stale - dt, t + dt], speed +- dv."""
    t, v = pt
    return [(t + e_t, v + e_v) for e_t in (-stale - dt_read, dt_read) for e_v in (-dv_read, dv_read)]


def ranges(a_pt, b_pt, dt_read, dv_read):
    r1 = [fit_r1(a, b) for a in box(a_pt, dt_read, dv_read) for b in box(b_pt, dt_read, dv_read)]
    r2 = [fit_r2(a, b) for a in box(a_pt, dt_read, dv_read) for b in box(b_pt, dt_read, dv_read)]
    return r1, r2


# -- the January raw logs -------------------------------------------------------------------------------------
def jan_logs(mirror: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{commit: (t - t_col in s, vz in m/s)} from media/plot_light/data.json at the January commits."""
    out = {}
    for short, rev in JSON_REVS.items():
        try:
            raw = subprocess.run(["git", "-C", str(mirror), "show", f"{rev}:media/plot_light/data.json"],
                                 check=True, capture_output=True).stdout
        except (subprocess.CalledProcessError, FileNotFoundError):
            continue
        d = json.loads(raw)
        v = np.asarray(d["UR_Z_SPD"], float)
        tk = next(k for k in d if k.startswith("t") and k != "t_col" and len(d[k]) == len(v))
        out[short] = ((np.asarray(d[tk], float) - d["t_col"][0]) / 1000.0, v)
    return out


def describe_log(t: np.ndarray, v: np.ndarray) -> dict:
    """The response in one raw log: onset bracket (the last sample within ONSET of the slam speed and the
    next), zero crossing, the climb's slope (least squares over the densely logged samples from 0.05 to
    0.38 m/s, after the last logger gap), the first sample at the lift speed, and the same for the stop."""
    w = t >= -0.15
    tp, vp = t[w], v[w]
    n = np.arange(len(tp))
    k = int(np.where((tp > -0.03) & (np.abs(vp - V_SLAM) > ONSET * abs(V_SLAM)))[0][0])
    z = int(np.where((tp > 0) & (vp >= 0))[0][0])
    t_zero = tp[z - 1] + (0 - vp[z - 1]) * (tp[z] - tp[z - 1]) / (vp[z] - vp[z - 1])
    lift = int(np.where((tp > 0) & (vp >= 0.39))[0][0])
    gap = np.where(np.diff(tp) > 0.03)[0]
    dense_from = max([g + 1 for g in gap if g < lift] or [z])
    climb = (n >= dense_from) & (n < lift) & (vp >= 0.05) & (vp <= 0.38)
    a_climb = np.polyfit(tp[climb], vp[climb], 1)[0] if climb.sum() >= 4 else float("nan")
    s = int(np.where((tp > tp[lift] + 0.2) & (vp < 0.37))[0][0])          # the stopl's first sample
    neg = int(np.where((n > s) & (vp < 0))[0][0])
    dec = (n >= s) & (n < neg) & (vp <= 0.32)
    a_stop = -np.polyfit(tp[dec], vp[dec], 1)[0] if dec.sum() >= 4 else float("nan")
    gaps = [(round(tp[i] * 1e3), round((tp[i + 1] - tp[i]) * 1e3)) for i in gap if -0.05 < tp[i] < 0.3]
    return {"onset": ((tp[k - 1], vp[k - 1]), (tp[k], vp[k])), "t_zero": t_zero, "a_climb": a_climb,
            "climb_n": int(climb.sum()), "lift": (tp[lift], vp[lift]), "peak": float(vp[lift:lift + 8].max()),
            "stop": ((tp[s - 1], vp[s - 1]), (tp[s], vp[s])), "a_stop": a_stop, "stop_n": int(dec.sum()),
            "undershoot": float(vp[s:s + 25].min()), "gaps_ms": gaps,
            "window": [(round(a * 1e3), round(float(b), 3)) for a, b in zip(tp, vp, strict=True) if -0.05 <= a <= 0.3]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--png", help="the PNG (default: the mirror's HEAD:media/plot_light/spd.png)")
    ap.add_argument("--mirror", type=Path, default=MIRROR, help="bare git dir of JS-RML/high_speed_scooping")
    args = ap.parse_args()

    img = load_png(args.png, args.mirror)
    cal = calibrate(img)
    kx, bx, ky, by = cal["kx"], cal["bx"], cal["ky"], cal["by"]
    ms_px, ms_v = kx * 1e3, abs(ky)
    print(f"image {img.shape[1]}x{img.shape[0]}; frame x {cal['frame'][0]:.1f}-{cal['frame'][1]:.1f} px, grid x "
          f"{cal['grid_x']}, grid y {cal['grid_y']}")
    print(f"x: {ms_px:.4f} ms/px (fit residual {cal['res_x_px']:.2f} px); y: {ms_v * 1e3:.4f} mm/s per px "
          f"(residual {cal['res_y_px']:.2f} px)")
    print(f"collision line at column {cal['line_px']:.1f} -> t_col = {cal['t_col']:.4f} s")

    w = red_weight(img)
    lab, sizes = components(w > 0.3)
    solid_labels = [i for i, s in enumerate(sizes) if i and s >= MIN_SOLID_PX]
    solid = np.isin(lab, solid_labels)
    dashed = (lab > 0) & ~solid
    print(f"red components: {len(sizes) - 1}; solid pieces (>= {MIN_SOLID_PX} px): "
          f"{[sizes[i] for i in solid_labels]}; dash pieces: {len(sizes) - 1 - len(solid_labels)}")

    to_t = lambda x: kx * x + bx  # noqa: E731
    to_v = lambda y: ky * y + by  # noqa: E731
    to_px = np.array([[1 / kx, -bx / kx], [1 / ky, -by / ky]])
    cmd = cmd_polyline(cal["t_col"])
    cmd_px = np.c_[cmd[:, 0] * to_px[0, 0] + to_px[0, 1], cmd[:, 1] * to_px[1, 0] + to_px[1, 1]]
    pts = trace(w, solid, cal, avoid=cmd_px)
    cs = [(to_t(x) - cal["t_col"], to_v(y)) for x, y in corners(pts)]
    win = [(t, v) for t, v in cs if -0.1 <= t <= 0.85]
    print("\nsolid curve corners (= logged samples) from -100 to +850 ms, time from the collision line:")
    for i, (t, v) in enumerate(win):
        dt = f"  (+{(t - win[i - 1][0]) * 1e3:5.1f} ms)" if i else ""
        print(f"  {t * 1e3:+7.1f} ms  {v:+.3f} m/s{dt}")

    # the dashed reversal ramp: the dash pixels between the line and +100 ms, -0.35 .. +0.35 m/s
    dp = trace(w, dashed, cal)
    dt_, dv_ = to_t(dp[:, 0]) - cal["t_col"], to_v(dp[:, 1])
    sel = (dt_ > 0.005) & (dt_ < 0.095) & (np.abs(dv_) < 0.35)
    slope, icpt = np.polyfit(dt_[sel], dv_[sel], 1)
    print(f"\ndashed 'commanded' reversal: slope {slope:.2f} m/s^2, -0.40 at {(-0.40 - icpt) / slope * 1e3:+.1f} ms,"
          f" +0.40 at {(0.40 - icpt) / slope * 1e3:+.1f} ms (get_cmd_spd draws -v -> +v in lift_vel/acc_slow = "
          f"0.1 s; a real 4 m/s^2 reversal takes 0.2 s)")

    # the post-collision samples: A = the last one still within 2 % of the slam speed, B the next, C the peak
    post = [(t, v) for t, v in win if t > 0.0]
    ia = next(i for i, (_, v) in enumerate(post) if abs(post[i + 1][1] - V_SLAM) > ONSET * abs(V_SLAM))
    a_pt, b_pt = post[ia], post[ia + 1]
    c_pt = max(post[ia + 1: ia + 4], key=lambda p: p[1])
    r1, r2 = fit_r1(a_pt, b_pt), fit_r2(a_pt, b_pt)
    dt_read, dv_read = READ_PX * kx, READ_PX * abs(ky)
    b1, b2 = ranges(a_pt, b_pt, dt_read, dv_read)
    print(f"\nA {a_pt[0] * 1e3:+.1f} ms {a_pt[1]:+.3f};  B {b_pt[0] * 1e3:+.1f} ms {b_pt[1]:+.3f};  "
          f"C (peak) {c_pt[0] * 1e3:+.1f} ms {c_pt[1]:+.3f} m/s; reading +-{dt_read * 1e3:.1f} ms +-{dv_read:.4f} m/s,"
          f" staleness 0..{STALE_S * 1e3:.0f} ms")
    print(f"polyline (matplotlib's straight join) crosses zero at "
          f"{(a_pt[0] - a_pt[1] * (b_pt[0] - a_pt[0]) / (b_pt[1] - a_pt[1])) * 1e3:+.1f} ms and 0.40 at "
          f"{(b_pt[0] + (V_LIFT - b_pt[1]) * (c_pt[0] - b_pt[0]) / (c_pt[1] - b_pt[1])) * 1e3:+.1f} ms")
    d_lo, d_hi = min(x[0] for x in b1), max(x[0] for x in b1)
    a_lo, a_hi = min(x[1] for x in b1), max(x[1] for x in b1)
    t_zero1 = r1[0] - V_SLAM / r1[1]
    print(f"R1 one ramp: d = {r1[0] * 1e3:.1f} ms [{d_lo * 1e3:.1f}, {d_hi * 1e3:.1f}], a = {r1[1]:.2f} m/s^2 "
          f"[{a_lo:.2f}, {a_hi:.2f}] = {r1[1] / A_CMD:.2f} x commanded; zero at {t_zero1 * 1e3:+.1f} ms, "
          f"0.40 at {(r1[0] + (V_LIFT - V_SLAM) / r1[1]) * 1e3:+.1f} ms")
    fin = [x for x in b2 if np.isfinite(x[1])]
    print(f"R2 shed then {A_CMD:g} m/s^2: d = {r2[0] * 1e3:.1f} ms, a_rev = {r2[1]:.0f} m/s^2 "
          f"[{min(x[1] for x in fin):.0f}, {'inf' if len(fin) < len(b2) else f'{max(x[1] for x in fin):.0f}'}], "
          f"zero at {r2[2] * 1e3:+.1f} ms [{min(x[2] for x in b2) * 1e3:+.1f}, {max(x[2] for x in b2) * 1e3:+.1f}],"
          f" 0.40 at {(r2[2] + V_LIFT / A_CMD) * 1e3:+.1f} ms")
    period = b_pt[0] - a_pt[0]
    late_a, late_b = (a_pt[0] + period - 0.0033) * 1e3, (b_pt[0] + period - 0.0033) * 1e3
    print(f"if every value was read at the end of its logger sample (the speed is read last, after the ODrive "
          f"reads; {period * 1e3:.1f} ms per sample after the line): A at ~{late_a:+.0f}, B at ~{late_b:+.0f} ms: "
          f"the same slope, the latency ~{period * 1e3:.0f} ms longer; and the detection itself fell inside the "
          f"line's sample, 0 to {(a_pt[0] - 0.0033) * 1e3:.0f} ms after the line")
    print(f"  depth below the detection height: R1 {_travel(r1[0], r1[1]) * 1e3:.1f} mm, R2 "
          f"{_travel(r2[0], r2[1]) * 1e3:.1f} mm (the commanded profile without latency: "
          f"{V_SLAM ** 2 / (2 * A_CMD) * 1e3:.1f} mm)")
    declared(a_pt, b_pt, c_pt)

    from scooplab.robots.speedl import UR10_LATENCY_S as UR10_LAT_DECLARED
    from scooplab.robots.speedl import UR10_REVERSE_ACC_M_S2 as UR10_REV_DECLARED

    logs = jan_logs(args.mirror)
    for name, (t, v) in logs.items():
        d = describe_log(t, v)
        (t1, v1), (t2, v2) = d["onset"]
        (s1, u1), (s2, u2) = d["stop"]
        print(f"\nJanuary log {name}, samples -50 .. +300 ms (ms, m/s): {d['window']}")
        print(f"  onset: last sample within {ONSET:.0%} of the slam speed {t1 * 1e3:+.0f} ms {v1:+.3f}, next "
              f"{t2 * 1e3:+.0f} ms {v2:+.3f}; logger gaps > 30 ms (start, length ms) {d['gaps_ms']}")
        print(f"  zero crossing (interpolated) {d['t_zero'] * 1e3:+.0f} ms; climb {d['a_climb']:.2f} m/s^2 "
              f"({d['climb_n']} samples); first >= 0.39 at {d['lift'][0] * 1e3:+.0f} ms; peak {d['peak']:.3f}")
        print(f"  stopl(5): last plateau sample {s1 * 1e3:+.0f} ms {u1:.3f}, next {s2 * 1e3:+.0f} ms {u2:.3f}; "
              f"then {d['a_stop']:.2f} m/s^2 ({d['stop_n']} samples) to zero; undershoot {d['undershoot']:+.3f}")
        d_id, rms_id = fit_latency(t, v)
        d_r1, rms_r1 = fit_latency(t, v, a_shed=UR10_REV_DECLARED, a_climb=UR10_REV_DECLARED)
        print(f"  rms speed error 0..+250 ms: the ideal reversal at 4 m/s^2 with its best latency {d_id * 1e3:.1f} ms: "
              f"{rms_id:.3f}; one {UR10_REV_DECLARED:g} m/s^2 ramp with its best latency {d_r1 * 1e3:.1f} ms: "
              f"{rms_r1:.3f}; the declared profile ({UR10_LAT_DECLARED * 1e3:.0f} ms, {UR10_REV_DECLARED:g}): "
              f"{rms_after(t, v, UR10_LAT_DECLARED, UR10_REV_DECLARED, UR10_REV_DECLARED):.3f}; the README run's R2 "
              f"({r2[0] * 1e3:.0f} ms, {r2[1]:.0f}, then 4): {rms_after(t, v, r2[0], r2[1]):.3f} m/s")


def declared(a_pt, b_pt, c_pt, dt: float = 0.0001) -> None:
    """The profile with the declared UR10 values (scooplab.robots.speedl) at the plot's sample times."""
    from scooplab.robots.speedl import UR10_LATENCY_S, UR10_REVERSE_ACC_M_S2, SpeedlProfile

    p = SpeedlProfile(1.0, 25.0, latency_s=UR10_LATENCY_S, reverse_acc=UR10_REVERSE_ACC_M_S2)
    p.command((0.0, 0.0, V_SLAM), SMACK_ACC)
    while p.t < 1.2 - 1e-12:
        p.step(min(dt, 1.2 - p.t))
    p.command((0.0, 0.0, V_LIFT), A_CMD)
    t0, z0, out = p.t, p.x[2], []
    while p.t < t0 + 0.3 - 1e-12:
        p.step(min(dt, t0 + 0.3 - p.t))
        out.append((p.t - t0, p.v[2], p.x[2] - z0))
    at = {name: min(out, key=lambda o, t=pt[0]: abs(o[0] - t))[1] for name, pt in (("A", a_pt), ("B", b_pt),
                                                                                     ("C", c_pt))}
    t_zero = next(t for t, v, _ in out if v >= 0)
    t_lift = next(t for t, v, _ in out if v >= V_LIFT - 1e-12)
    print(f"declared profile (latency {UR10_LATENCY_S * 1e3:.0f} ms, the reversal at {UR10_REVERSE_ACC_M_S2:g} "
          f"m/s^2 all the way): A {at['A']:+.3f}, B {at['B']:+.3f}, C {at['C']:+.3f} m/s; zero at "
          f"{t_zero * 1e3:+.1f} ms, 0.40 at {t_lift * 1e3:+.1f} ms, depth {-min(z for *_, z in out) * 1e3:.1f} mm")


def response(t: np.ndarray, d: float, a_shed: float = A_CMD, a_climb: float = A_CMD) -> np.ndarray:
    """vz after the detection for the lift speedl: the slam speed until the latency d, then the downward speed
    shed at a_shed, then the climb at a_climb, clipped at the lift speed. Ideal: (d, 4, 4); R1: (d, a, a);
    R2: (d, a_rev, 4)."""
    t0 = d - V_SLAM / a_shed
    v = np.where(t < d, V_SLAM, np.where(t < t0, V_SLAM + a_shed * (t - d), a_climb * (t - t0)))
    return np.minimum(v, V_LIFT)


def rms_after(t: np.ndarray, v: np.ndarray, *args) -> float:
    w = (t >= 0) & (t <= 0.25)
    return float(np.sqrt(np.mean((response(t[w], *args) - v[w]) ** 2)))


def fit_latency(t: np.ndarray, v: np.ndarray, a_shed: float = A_CMD,
                a_climb: float = A_CMD) -> tuple[float, float]:
    """The latency (s) minimising the rms speed error (m/s) from 0 to +0.25 s, for the given shape."""
    ds = np.arange(0.0, 0.12, 0.0005)
    rms = [rms_after(t, v, d, a_shed, a_climb) for d in ds]
    k = int(np.argmin(rms))
    return float(ds[k]), rms[k]


def _travel(d: float, a: float) -> float:
    """Depth travelled after the detection until the speed is zero: latency at slam speed, then the shed."""
    return -V_SLAM * d + V_SLAM ** 2 / (2 * a) if np.isfinite(a) else -V_SLAM * d


if __name__ == "__main__":
    main()
