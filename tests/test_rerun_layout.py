"""What a trial's Rerun recording shows when it opens: the 3D eye frames the whole scene at every logged pose,
series in one view have distinct hues (a set point its series' hue, lighter), legends sit where the data are not,
events read in full."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from scooplab.log import rerun_layout as layout
from scooplab.log.mcap_io import read_trial
from scooplab.log.rerun_io import _event_text, _plot_plan
from scooplab.log.trial_log import Event

GOLDEN = sorted((Path(__file__).parent / "golden").glob("*.mcap"))


@pytest.mark.parametrize("path", GOLDEN, ids=lambda p: p.name.split("__")[0])
def test_the_eye_frames_every_body_at_every_logged_pose(path):
    log = read_trial(path)
    poses = log.channels["truth_poses"]
    position, target = layout.eye(log.geometry, poses)
    sight = (target - position) / np.linalg.norm(target - position)
    half = np.radians(layout.EYE_HALF_ANGLE_DEG)
    lo, hi = layout.scene_box(log.geometry, poses)
    moving = 0
    for b in log.geometry:
        cols = [poses.fields.index(f"{b.name}.{s}") for s in ("px", "py", "pz")]
        centres = poses.values[:, cols]
        if np.ptp(centres, axis=0).max() < 1e-9 and b.size[0] > 0.3:
            continue  # the table: only the part under the hand is framed (its edges may leave the view)
        moving += 1
        r = layout.body_radius(b)
        rel = centres - position
        dist = np.linalg.norm(rel, axis=1)
        angle = np.arccos(np.clip(rel @ sight / dist, -1, 1)) + np.arcsin(np.minimum(r / dist, 1))
        assert angle.max() <= half + 1e-9, (b.name, np.degrees(angle.max()))  # the whole body, every pose
        assert np.all(centres >= lo - 1e-9) and np.all(centres <= hi + 1e-9)
    assert moving >= 3
    # not absurdly far: the scene's box spans at least a fifth of the view's height
    assert np.linalg.norm(hi - lo) / (2 * np.linalg.norm(target - position) * np.tan(half)) > 0.2


def test_a_large_table_is_clipped_to_the_moving_bodies():
    from scooplab.log.trial_log import Body, Channel

    bodies = [Body("table", "box", (2.0, 2.0, 0.04), (1, 1, 1, 1)), Body("ball", "sphere", (0.02,), (1, 0, 0, 1))]
    t = np.arange(3) * 0.1
    values = np.array([[0, 0, -0.02, 0.0, 0.0, 0.1], [0, 0, -0.02, 0.1, 0.0, 0.1], [0, 0, -0.02, 0.2, 0.0, 0.1]])
    poses = Channel(("table.px", "table.py", "table.pz", "ball.px", "ball.py", "ball.pz"), np.arange(3), t, values)
    lo, hi = layout.scene_box(bodies, poses)
    assert hi[0] - lo[0] < 0.5 and lo[2] < 0  # the ball's 0.24 m path widened by half, and the table's top


def test_colours_are_distinct_in_a_view_and_a_set_point_shares_its_series_hue():
    c = layout.series_colors(6)
    assert len({tuple(x) for x in c}) == 6
    light = layout.series_colors(6, lighter=True)
    for a, b in zip(c, light, strict=True):
        a_, b_ = np.array(a[:3], float), np.array(b[:3], float)
        assert b_.sum() > a_.sum()  # lighter
        # same hue: the light shade is the colour moved towards white
        assert np.allclose((255 - b_), (255 - a_) * (1 - 0.5), atol=1)


def test_the_paired_plots_of_a_golden_trial_get_matching_hues():
    from scooplab.log.rerun_io import _series_lines

    log = read_trial(next(p for p in GOLDEN if p.name.startswith("scooping")))
    plans = _plot_plan({k: v for k, v in log.channels.items() if k != "truth_poses"})
    (paired,) = [p for p in plans if p.group == "pos" and p.channel == "obs"]
    (sp,) = paired.setpoints
    main = _series_lines(paired, log.channels["obs"]).as_component_batches()
    shade = _series_lines(sp, log.channels["cmd"]).as_component_batches()
    colors = {b.component_descriptor().component: b.as_arrow_array().to_pylist() for b in main}
    shades = {b.component_descriptor().component: b.as_arrow_array().to_pylist() for b in shade}
    key = next(k for k in colors if k.endswith("colors"))
    assert len(set(colors[key])) == len(paired.fields)
    assert len(set(shades[key])) == len(sp.fields) and not set(shades[key]) & set(colors[key])


@pytest.mark.parametrize("data, corner", [
    (lambda t: t, "LeftTop"),            # rising: the top left is empty
    (lambda t: 1 - t, "RightTop"),       # falling: the top right is empty
    (lambda t: np.zeros_like(t), "RightTop"),  # flat (no range): the default
])
def test_the_legend_goes_where_the_data_are_not(data, corner):
    t = np.linspace(0, 1, 200)
    assert layout.emptiest_corner(t, data(t)) == corner


def test_series_are_named_by_pad_and_joint_with_units():
    from scooplab.log.rerun_io import _series_names
    from scooplab.protocol import load
    from scooplab.runner.trial import run_trial

    proto = load(Path(__file__).parent / "golden" / "golden.toml")  # a fresh trial: the golden logs predate labels
    obs = run_trial(proto, proto.trials(reps=1)[0]).channels["obs"]
    pads = [f for f in obs.fields if f.startswith("pad_force")]
    assert _series_names(obs, pads, with_unit=False)[:2] == ["left proximal", "left middle"]
    assert _series_names(obs, ["ball_est.x", "carriage_y"], with_unit=True) == ["ball_est.x [m]", "carriage_y [m]"]
    old = read_trial(next(p for p in GOLDEN if p.name.startswith("reactive"))).channels["obs"]
    assert _series_names(old, pads, with_unit=True) == pads  # an old log: its names, no units


def test_event_text_is_readable():
    e = Event(tick=3, time_s=0.006, kind="phase", detail={"phase": "closing", "predicted_contact_s": 0.6912345,
                                                           "n": 3, "v": [1, 2]})
    assert _event_text(e) == "phase  phase=closing, predicted_contact_s=0.6912, n=3, v=[1,2]"
    assert _event_text(Event(tick=0, time_s=0.0, kind="outcome", detail={})) == "outcome"
