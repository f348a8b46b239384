"""A small synthetic trial for the MCAP tests (a few hundred ticks, every channel kind, awkward values)."""

from __future__ import annotations

import numpy as np

from scooplab.log.trial_log import POSE_SUFFIXES, Body, Channel, Event, TrialLog

RATE_HZ = 1000.0
N = 400
BODIES = [
    Body("ball", "sphere", (0.02,), (1.0, 0.5, 0.0, 1.0)),
    Body("paddle", "box", (0.1, 0.2, 0.01)),
    Body("cup", "cylinder", (0.03, 0.08), (0.1, 0.2, 0.9, 0.5)),
]


def make_log(n: int = N) -> TrialLog:
    """Channels with different ticks, awkward field names, special floats; events, geometry, files."""
    rng = np.random.default_rng(7)
    tick = np.arange(n, dtype=np.int64)
    time_s = tick / RATE_HZ  # not exactly representable: checks that time_s itself round-trips
    obs_fields = ("ball.x", "ball.vx", "pad_force[3]", "Ball.X", "time_s", "3d")
    obs = rng.standard_normal((n, len(obs_fields)))
    obs[:6, 0] = [-0.0, np.inf, -np.inf, 5e-324, 1.7976931348623157e308, 0.0]
    cmd_tick = tick[5::3]  # another rate and start
    cmd = Channel(
        ("grip.width", "grip.force"), cmd_tick, cmd_tick / RATE_HZ, rng.random((len(cmd_tick), 2)), ("m", "N")
    )
    pose_fields, pose_cols = [], []
    for k, body in enumerate(BODIES):
        pose_fields += [f"{body.name}.{s}" for s in POSE_SUFFIXES]
        half = 0.5 * time_s * (k + 1)
        pos = np.stack([0.1 * k + 0.05 * np.sin(time_s), 0.05 * np.cos(time_s), 0.5 - 0.3 * time_s], axis=1)
        quat = np.stack([np.zeros(n), np.zeros(n), np.sin(half), np.cos(half)], axis=1)
        pose_cols += [pos, quat]
    poses = np.concatenate(pose_cols, axis=1)
    poses[:10, :7] = np.nan  # the ball appears late: /tf leaves it out until then
    channels = {
        "obs": Channel(obs_fields, tick, time_s, obs, ("m", "m/s", "N", "", "s", "")),
        "cmd": cmd,
        "truth_poses": Channel(tuple(pose_fields), tick, time_s, poses),
        "empty": Channel(("a", "b"), np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros((0, 2))),
        "bare": Channel((), tick[::50], time_s[::50], np.zeros((len(tick[::50]), 0))),
    }
    events = [
        Event(120, 0.12, "contact", {"force_N": 3.25, "pads": [1, 2]}),
        Event(0, 0.0, "start"),
        Event(300, 0.3, "outcome", {"outcome": "success", "note": "Griff geschlossen ✓"}),
        Event(120, 0.12, "contact", {"second": True}),
    ]
    meta = {
        "trial_id": "unit-0042",
        "protocol_name": "tactile/quick",
        "outcome": "success",
        "reason": "held 0.2 s — ok",
        "condition": {"controller": "predictive", "lead_time_s": 0.17, "offset_mm": [0.0, 46.0]},
        "seed": 12345678901,
        "rep": 0,
        "control_timestep_s": 1 / RATE_HZ,
        "none": None,
        "flag": True,
        "ünïcødé": "日本語",
    }
    attachments = {"protocol.toml": b"[protocol]\nname = 'quick'\n", "raw.bin": bytes(range(256)) * 3}
    return TrialLog(meta, channels, events, BODIES, attachments)




def assert_same_log(a: TrialLog, b: TrialLog) -> None:
    assert b.meta == a.meta
    assert list(b.channels) == list(a.channels)
    for name, ca in a.channels.items():
        cb = b.channels[name]
        assert cb.fields == ca.fields and cb.units == ca.units, name
        assert cb.tick.dtype == np.int64 and np.array_equal(cb.tick, ca.tick), name
        # Bit for bit: -0.0, inf, denormals and the float64 time stamps survive exactly.
        assert cb.time_s.tobytes() == np.asarray(ca.time_s, dtype=np.float64).tobytes(), name
        assert cb.values.shape == ca.values.shape, name
        assert cb.values.tobytes() == np.ascontiguousarray(ca.values).tobytes(), name
    assert b.events == a.events
    assert b.geometry == a.geometry
    assert b.attachments == a.attachments


