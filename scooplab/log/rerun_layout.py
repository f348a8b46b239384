"""How a trial's Rerun recording looks when it opens: the 3D eye, the colours of the series, where each plot's
legend goes, and the default blueprint. Built from the log's structure only (bodies, poses, field groups);
nothing here knows papers or particular field names.

* The eye frames every body at every logged pose: it looks at the centre of their bounding box over the whole
  trial from a fixed oblique direction (`EYE_DIRECTION`: from -y, a little +x, above, in the world frame, z up),
  far enough that the box's bounding sphere fits in a cone of half-angle `EYE_HALF_ANGLE_DEG` around the line of
  sight. Rerun's 3D view is wider than that cone in both directions at any aspect the layout gives it, so the
  scene is whole from the first frame to the last. A static body much larger than the moving ones (a table)
  counts only where it lies under them (its extent in x and y clipped to theirs widened by a quarter; its height
  kept), so that a 0.8 m table does not shrink a 50 mm hand to a few pixels.
* Colours: within a view, each series its own hue (matplotlib's tab10, in order); a set point takes the hue of
  the series it sets, lighter and thinner.
* A plot's legend goes in the corner its data leave emptiest.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun.blueprint as rrb

from scooplab.log.trial_log import Body, Channel
from scooplab.log.units import unit_of

TIME, TICK = "sim_time", "tick"  # the recording's timelines (rerun_io writes them)

#: From the scene's centre towards the eye, world frame (z up): mostly from -y, a little from +x, 30 deg up.
EYE_DIRECTION = np.array([0.45, -1.0, 0.65]) / np.linalg.norm([0.45, -1.0, 0.65])
#: Half-angle, degrees, of the cone around the line of sight that holds the scene's bounding sphere.
EYE_HALF_ANGLE_DEG = 15.0
_STATIC_MARGIN = 0.25  # a large static body is clipped to the moving bodies' box widened by this fraction
_POSE = ("px", "py", "pz")
#: matplotlib's tab10 colours (RGB), distinct hues for the series of one view.
PALETTE = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
           (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207))
_LIGHTER = 0.5  # a set point's colour: this far from its series' colour towards white


def body_radius(body: Body) -> float:
    """Radius, m, of a sphere around the body's centre that holds all of it."""
    size = np.asarray(body.size, dtype=np.float64)
    if body.shape == "sphere":
        return float(size[0])
    if body.shape == "cylinder":
        return float(np.hypot(size[0], size[1] / 2.0))
    return float(np.linalg.norm(size[:3]) / 2.0)


def _half_extents(body: Body, quat: Sequence[float]) -> np.ndarray:
    """Half extents, m, world axes, of the body's axis-aligned box at orientation `quat` (x, y, z, w)."""
    size = np.asarray(body.size, dtype=np.float64)
    if body.shape == "sphere":
        return np.full(3, size[0])
    local = size[:3] / 2.0 if body.shape == "box" else np.array([size[0], size[0], size[1] / 2.0])
    x, y, z, w = (float(v) for v in quat)
    n = x * x + y * y + z * z + w * w
    if not np.isfinite(n) or n < 1e-12:
        return np.full(3, np.linalg.norm(local))
    x, y, z, w = (v / np.sqrt(n) for v in (x, y, z, w))
    rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    return np.abs(rot) @ local


def scene_box(bodies: Sequence[Body], poses: Channel,
              scenery: Sequence[Body] = ()) -> tuple[np.ndarray, np.ndarray] | None:
    """(low, high) corners, m, world frame, of the box that holds every body at every logged pose and the
    scenery (static bodies at their fixed poses; large static bodies clipped as the module docstring says);
    None without bodies."""
    col = {f: j for j, f in enumerate(poses.fields)}
    moving, static = [], []
    for b in scenery:  # a static body's own box (a table, a floor), not the sphere around it
        c, half = np.asarray(b.pose[:3], dtype=np.float64), _half_extents(b, b.pose[3:7])
        static.append((c - half, c + half))
    for b in bodies:
        cols = [col.get(f"{b.name}.{s}") for s in _POSE]
        if any(c is None for c in cols) or not len(poses):
            half = _half_extents(b, (0.0, 0.0, 0.0, 1.0))
            static.append((-half, half))
            continue
        centres = poses.values[:, cols]
        keep = np.all(np.isfinite(centres), axis=1)
        centres = centres[keep]
        if not len(centres):
            continue
        if np.any(centres.max(axis=0) - centres.min(axis=0) > 1e-9):
            r = body_radius(b)  # moving: the sphere around it, whatever its orientation
            moving.append((centres.min(axis=0) - r, centres.max(axis=0) + r))
        else:
            qcols = [col.get(f"{b.name}.{s}") for s in ("qx", "qy", "qz", "qw")]
            quat = poses.values[np.flatnonzero(keep)[0], qcols] if None not in qcols else (0.0, 0.0, 0.0, 1.0)
            half = _half_extents(b, quat)
            static.append((centres[0] - half, centres[0] + half))
    boxes = moving or static
    if not boxes:
        return None
    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    if moving:
        margin = _STATIC_MARGIN * (hi - lo)
        for s_lo, s_hi in static:  # clipped in x and y only: a table or floor keeps its height
            c_lo, c_hi = s_lo.copy(), s_hi.copy()
            c_lo[:2], c_hi[:2] = np.maximum(s_lo[:2], (lo - margin)[:2]), np.minimum(s_hi[:2], (hi + margin)[:2])
            if np.all(c_lo <= c_hi):
                lo, hi = np.minimum(lo, c_lo), np.maximum(hi, c_hi)
    return lo, hi


def eye(bodies: Sequence[Body], poses: Channel,
        scenery: Sequence[Body] = ()) -> tuple[np.ndarray, np.ndarray] | None:
    """(eye position, look target), m, world frame, that frame the whole scene (module docstring)."""
    box = scene_box(bodies, poses, scenery)
    if box is None:
        return None
    lo, hi = box
    target = (lo + hi) / 2.0
    radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-3)
    distance = radius / np.sin(np.radians(EYE_HALF_ANGLE_DEG))
    return target + EYE_DIRECTION * distance, target


def series_colors(n: int, lighter: bool = False) -> list[list[int]]:
    """`n` RGBA colours, one hue each (cycling after ten); `lighter` gives the set-point shades."""
    out = []
    for i in range(n):
        rgb = np.asarray(PALETTE[i % len(PALETTE)], dtype=np.float64)
        if lighter:
            rgb = rgb + (255.0 - rgb) * _LIGHTER
        out.append([int(round(v)) for v in rgb] + [255])
    return out


def emptiest_corner(time_s: np.ndarray, values: np.ndarray) -> str:
    """Which corner of a plot ("LeftTop", "RightTop", "LeftBottom", "RightBottom") its data leave emptiest:
    samples counted in the corner boxes (a quarter of the width, a third of the height), values scaled to the
    plot's range. Ties go to the top right, Rerun's default."""
    t = np.asarray(time_s, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64).reshape(len(t), -1)
    if not len(t) or not np.isfinite(v).any():
        return "RightTop"
    t_span = max(float(t.max() - t.min()), 1e-12)
    fin = v[np.isfinite(v)]
    v_lo, v_span = float(fin.min()), max(float(fin.max() - fin.min()), 1e-12)
    x = np.repeat((t - t.min()) / t_span, v.shape[1])
    y = ((v - v_lo) / v_span).ravel()
    ok = np.isfinite(y)
    x, y = x[ok], y[ok]
    counts = {
        "RightTop": np.count_nonzero((x > 0.75) & (y > 2 / 3)),
        "LeftTop": np.count_nonzero((x < 0.25) & (y > 2 / 3)),
        "RightBottom": np.count_nonzero((x > 0.75) & (y < 1 / 3)),
        "LeftBottom": np.count_nonzero((x < 0.25) & (y < 1 / 3)),
    }
    return min(counts, key=lambda k: counts[k])  # dicts keep order: RightTop wins a tie


def shared_unit(plot, channels: dict[str, Channel]) -> str | None:
    """The unit every series of a view (a group and its set points) has, or None when they differ or are unknown."""
    units = {unit_of(channels[p.channel], f) for p in (plot, *plot.setpoints) for f in p.fields}
    return units.pop() if len(units) == 1 and "" not in units else None


_EVENT_COLUMNS = rrb.TextLogColumns(
    timeline_columns=[rrb.components.TimelineColumn(TIME), rrb.components.TimelineColumn(TICK, visible=False)],
    text_log_columns=[rrb.components.TextLogColumn("Body"), rrb.components.TextLogColumn("EntityPath", visible=False),
                      rrb.components.TextLogColumn("LogLevel", visible=False)],
)


def blueprint(with_scene: bool, plots: Sequence, channels: dict[str, Channel],
               eye: tuple[np.ndarray, np.ndarray] | None = None) -> rrb.Blueprint:
    """The default layout: 3D scene | a tab per channel, a grid of one time series per group; below them the
    events (time and text, the full width they need) | meta."""
    tabs = []
    for channel in dict.fromkeys(p.channel for p in plots):
        views = [_plot_view(p, channels) for p in plots if p.channel == channel and p.setpoint_of is None]
        if views:
            tabs.append(rrb.Grid(*views, name=channel))
    top: list[rrb.Container | rrb.View] = []
    shares: list[float] = []
    if with_scene:
        controls = None if eye is None else rrb.EyeControls3D(
            position=[float(v) for v in eye[0]], look_target=[float(v) for v in eye[1]], eye_up=[0.0, 0.0, 1.0])
        top.append(rrb.Spatial3DView(origin="world", name="scene", eye_controls=controls))
        shares.append(2.0)
    if tabs:
        top.append(rrb.Tabs(*tabs, name="plots"))
        shares.append(3.0)
    bottom = rrb.Horizontal(
        rrb.TextLogView(origin="events", name="events", columns=_EVENT_COLUMNS),
        rrb.TextDocumentView(origin="meta", name="meta"),
        column_shares=[3, 1],
    )
    rows = [rrb.Horizontal(*top, column_shares=shares), bottom] if top else [bottom]
    return rrb.Blueprint(
        rrb.Vertical(*rows, row_shares=[3, 1] if top else [1]),
        rrb.TimePanel(timeline=TIME),
        collapse_panels=False,
    )


def _plot_view(plot, channels: dict[str, Channel]) -> rrb.TimeSeriesView:
    """One group's time series, with its set points (from any channel) in the same view, the legend in the
    corner the data leave emptiest."""
    parts = [plot, *plot.setpoints]
    step = max(1, len(channels[plot.channel]) // 2000)  # the corner needs the shape of the data, not every sample
    t = np.concatenate([channels[p.channel].time_s[::step] for p in parts])
    width = max(len(p.columns) for p in parts)
    v = np.full((len(t), width), np.nan)
    row = 0
    for p in parts:
        block = channels[p.channel].values[::step][:, p.columns]
        v[row:row + len(block), : block.shape[1]] = block
        row += len(block)
    legend = rrb.PlotLegend(corner=getattr(rrb.components.Corner2D, emptiest_corner(t, v)))
    unit = shared_unit(plot, channels)
    name = f"{plot.group} [{unit}]" if unit and unit != "1" else plot.group
    if not plot.setpoints:
        return rrb.TimeSeriesView(origin=plot.entity, name=name, plot_legend=legend)
    return rrb.TimeSeriesView(
        origin="plots",
        contents=[f"/{plot.entity}", *(f"/{sp.entity}" for sp in plot.setpoints)],
        name=name,
        plot_legend=legend,
    )
