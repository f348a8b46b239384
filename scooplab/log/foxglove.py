"""Foxglove 3D views of a trial: `/tf` (foxglove.FrameTransforms) and `/scene` (foxglove.SceneUpdate).

Both are JSON messages derived from `TrialLog.geometry` and the pose channel, written next to the
per-tick channels so that Foxglove's 3D panel shows the bodies moving with no extension installed.
They are views only: `read_trial` never reads them back.

* Frames: one root "world"; each posed body is a child frame named after the body.
* `/tf` is downsampled to at most `MAX_RATE_HZ` (a viewer interpolates between transforms; 500 Hz of
  JSON would multiply the file size for no visible gain).
* `/scene` holds one entity per body, a primitive in the body's own frame with `frame_locked` so it
  follows `/tf`, and one per piece of `TrialLog.scenery` (a floor), placed at its fixed pose in "world";
  lifetime 0 (= until replaced). It is re-sent every `SCENE_PERIOD_S` with the same ids (replacing, not
  adding) so a viewer that seeks into the middle still finds the scene close by.

Field layout: https://docs.foxglove.dev/docs/visualization/message-schemas (the jsonschema files of
github.com/foxglove/schemas); the schemas below are the subset of those definitions used here.
"""

from __future__ import annotations

import json
import math

import numpy as np

from .trial_log import POSE_SUFFIXES, Body, Channel, TrialLog

POSE_CHANNEL = "truth_poses"
WORLD_FRAME = "world"
MAX_RATE_HZ = 50.0
SCENE_PERIOD_S = 1.0
TF_SCHEMA_NAME = "foxglove.FrameTransforms"
SCENE_SCHEMA_NAME = "foxglove.SceneUpdate"

_NUM = {"type": "number"}
_TIME = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}
_DURATION = {
    "type": "object",
    "title": "duration",
    "properties": {
        "sec": {"type": "integer"},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}


def _obj(title: str, **properties: object) -> dict:
    return {"title": title, "type": "object", "properties": properties}


def _array(items: object) -> dict:
    return {"type": "array", "items": items}


_VEC3 = _obj("foxglove.Vector3", x=_NUM, y=_NUM, z=_NUM)
_QUAT = _obj("foxglove.Quaternion", x=_NUM, y=_NUM, z=_NUM, w=_NUM)
_POSE = _obj("foxglove.Pose", position=_VEC3, orientation=_QUAT)
_COLOR = _obj("foxglove.Color", r=_NUM, g=_NUM, b=_NUM, a=_NUM)

FRAME_TRANSFORMS_SCHEMA = json.dumps(
    _obj(
        TF_SCHEMA_NAME,
        transforms=_array(
            _obj(
                "foxglove.FrameTransform",
                timestamp=_TIME,
                parent_frame_id={"type": "string"},
                child_frame_id={"type": "string"},
                translation=_VEC3,
                rotation=_QUAT,
            )
        ),
    )
).encode()

_ANY_OBJECTS = _array({"type": "object"})  # primitive kinds this module never emits
SCENE_UPDATE_SCHEMA = json.dumps(
    _obj(
        SCENE_SCHEMA_NAME,
        deletions=_array(
            _obj(
                "foxglove.SceneEntityDeletion",
                timestamp=_TIME,
                type={"type": "integer", "description": "0 = MATCHING_ID, 1 = ALL"},
                id={"type": "string"},
            )
        ),
        entities=_array(
            _obj(
                "foxglove.SceneEntity",
                timestamp=_TIME,
                frame_id={"type": "string"},
                id={"type": "string"},
                lifetime=_DURATION,
                frame_locked={"type": "boolean"},
                metadata=_array(_obj("foxglove.KeyValuePair", key={"type": "string"}, value={"type": "string"})),
                arrows=_ANY_OBJECTS,
                cubes=_array(_obj("foxglove.CubePrimitive", pose=_POSE, size=_VEC3, color=_COLOR)),
                spheres=_array(_obj("foxglove.SpherePrimitive", pose=_POSE, size=_VEC3, color=_COLOR)),
                cylinders=_array(
                    _obj(
                        "foxglove.CylinderPrimitive",
                        pose=_POSE,
                        size=_VEC3,
                        bottom_scale=_NUM,
                        top_scale=_NUM,
                        color=_COLOR,
                    )
                ),
                lines=_ANY_OBJECTS,
                triangles=_ANY_OBJECTS,
                texts=_ANY_OBJECTS,
                models=_ANY_OBJECTS,
            )
        ),
    )
).encode()


def pose_source(log: TrialLog) -> tuple[Channel, list[tuple[Body, list[int]]]] | None:
    """The channel that poses the bodies, and for each posed body its 7 pose column indices.

    Uses `POSE_CHANNEL` if present, else the first channel holding `<body>.px` for some body. Bodies
    without all seven pose fields there are not drawn: there is nothing to place them with.

    Returns:
        (channel, [(body, [px, py, pz, qx, qy, qz, qw column indices]), ...]) or None if no body
        can be posed.
    """
    if not log.geometry:
        return None
    channel = log.channels.get(POSE_CHANNEL)
    if channel is None:
        channel = next(
            (c for c in log.channels.values() if any(f"{b.name}.px" in c.fields for b in log.geometry)),
            None,
        )
    if channel is None or len(channel) == 0:
        return None
    index = {name: j for j, name in enumerate(channel.fields)}
    posed = []
    for body in log.geometry:
        cols = [index.get(f"{body.name}.{s}") for s in POSE_SUFFIXES]
        if all(c is not None for c in cols):
            posed.append((body, [int(c) for c in cols]))
    return (channel, posed) if posed else None


def downsample(time_s: np.ndarray, max_rate_hz: float = MAX_RATE_HZ) -> np.ndarray:
    """Indices of the first sample in each 1/max_rate_hz bin of `time_s` (non-decreasing, s)."""
    if time_s.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    bins = np.floor((time_s - time_s[0]) * max_rate_hz).astype(np.int64)
    return np.flatnonzero(np.diff(bins, prepend=bins[0] - 1) != 0)


# Fixed-point JSON numbers: translation in units of 1e-7 m, rotation in 1e-9 ("1234567e-7" is a valid
# JSON number, 0.1234567). Formatting integers with %d is ~15x cheaper than repr() of doubles, which
# dominated the cost of /tf; 0.1 um and 1e-9 are far below anything a viewer can show.
_POS_SCALE, _POS_EXP = 1e7, "e-7"
_ROT_SCALE, _ROT_EXP = 1e9, "e-9"


def _transform_template(name: str) -> str:
    # %-template with the body name baked in (JSON-escaped, and % doubled for the formatting).
    child = json.dumps(name).replace("%", "%%")
    p, r = "%d" + _POS_EXP, "%d" + _ROT_EXP
    return (
        '{"timestamp":{"sec":%d,"nsec":%d},"parent_frame_id":"'
        + WORLD_FRAME
        + '","child_frame_id":'
        + child
        + f',"translation":{{"x":{p},"y":{p},"z":{p}}},"rotation":{{"x":{r},"y":{r},"z":{r},"w":{r}}}}}'
    )


def tf_payloads(
    channel: Channel, posed: list[tuple[Body, list[int]]], rows: np.ndarray, log_time_ns: np.ndarray
) -> list[bytes]:
    """One foxglove.FrameTransforms JSON payload per selected row of the pose channel.

    One `%` formatting of integers per message over a prebuilt template (rather than dicts and
    `json.dumps`) keeps this cheap; see `_POS_SCALE`. Bodies whose pose is not finite at a row (not
    yet spawned, say) are left out of that message, so the viewer holds their last transform
    instead of jumping to NaN.

    Args:
        channel: the pose channel.
        posed: from `pose_source`.
        rows: indices into the channel of the samples to send.
        log_time_ns: (len(rows),) uint64 message times in ns.
    """
    values = channel.values[rows]
    m = rows.shape[0]
    sec, nsec = np.divmod(log_time_ns.astype(np.int64), 1_000_000_000)
    templates = [_transform_template(b.name) for b, _ in posed]
    ok = np.empty((m, len(posed)), dtype=bool)
    mat = np.zeros((m, 9 * len(posed)), dtype=np.int64)
    for k, (_, cols) in enumerate(posed):
        block = values[:, cols]
        ok[:, k] = np.isfinite(block).all(axis=1) & (np.abs(block[:, :3]) < 1e11).all(axis=1)
        block = np.where(ok[:, k : k + 1], block, 0.0)
        mat[:, 9 * k] = sec
        mat[:, 9 * k + 1] = nsec
        mat[:, 9 * k + 2 : 9 * k + 5] = np.round(block[:, :3] * _POS_SCALE)
        mat[:, 9 * k + 5 : 9 * k + 9] = np.round(np.clip(block[:, 3:], -1.0, 1.0) * _ROT_SCALE)
    full = '{"transforms":[' + ",".join(templates) + "]}"
    all_ok = ok.all(axis=1)
    out = []
    for i, row in enumerate(mat.tolist()):
        if all_ok[i]:
            out.append((full % tuple(row)).encode())
        else:
            parts = [templates[k] % tuple(row[9 * k : 9 * k + 9]) for k in range(len(posed)) if ok[i, k]]
            out.append(('{"transforms":[' + ",".join(parts) + "]}").encode())
    return out


def _entity(body: Body) -> dict | None:
    """The SceneEntity (without timestamp) drawing `body` in its own frame (scenery: at its pose in the world
    frame), or None if its shape or pose is unusable."""
    px, py, pz, qx, qy, qz, qw = body.pose if body.pose is not None else (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    pose = {
        "position": {"x": float(px), "y": float(py), "z": float(pz)},
        "orientation": {"x": float(qx), "y": float(qy), "z": float(qz), "w": float(qw)},
    }
    r, g, b, a = (float(c) for c in body.rgba)
    color = {"r": r, "g": g, "b": b, "a": a}
    size = [float(s) for s in body.size]
    prims: dict[str, list] = {"cubes": [], "spheres": [], "cylinders": []}
    if body.shape == "sphere" and len(size) >= 1:
        d = 2.0 * size[0]
        prims["spheres"].append({"pose": pose, "size": {"x": d, "y": d, "z": d}, "color": color})
    elif body.shape == "box" and len(size) >= 3:
        prims["cubes"].append({"pose": pose, "size": {"x": size[0], "y": size[1], "z": size[2]}, "color": color})
    elif body.shape == "cylinder" and len(size) >= 2:
        d = 2.0 * size[0]
        prims["cylinders"].append(
            {
                "pose": pose,
                "size": {"x": d, "y": d, "z": size[1]},
                "bottom_scale": 1.0,
                "top_scale": 1.0,
                "color": color,
            }
        )
    else:
        return None
    if not all(math.isfinite(v) for v in [*size, r, g, b, a, px, py, pz, qx, qy, qz, qw]):
        return None
    return {
        "frame_id": body.name if body.pose is None else WORLD_FRAME,
        "id": body.name,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": True,
        "metadata": [{"key": "shape", "value": body.shape}],
        "arrows": [],
        **prims,
        "lines": [],
        "triangles": [],
        "texts": [],
        "models": [],
    }


def scene_payloads(posed: list[tuple[Body, list[int]]], log_time_ns: np.ndarray,
                   scenery: list[Body] = ()) -> tuple[np.ndarray, list[bytes]]:
    """SceneUpdate payloads, one every `SCENE_PERIOD_S` at the given candidate times.

    Args:
        posed: from `pose_source`.
        log_time_ns: sorted uint64 candidate times in ns (the `/tf` message times).
        scenery: fixed bodies (`TrialLog.scenery`), drawn in the world frame at their poses.

    Returns:
        (the chosen log times in ns, their JSON payloads).
    """
    drawn = [b for b, _ in posed] + [b for b in scenery if b.pose is not None and len(b.pose) == 7]
    entities = [e for e in (_entity(b) for b in drawn) if e is not None]
    if not entities or log_time_ns.shape[0] == 0:
        return np.zeros(0, dtype=np.uint64), []
    t = log_time_ns.astype(np.int64)
    periods = (t - t[0]) // int(SCENE_PERIOD_S * 1e9)
    chosen = log_time_ns[np.flatnonzero(np.diff(periods, prepend=periods[0] - 1) != 0)]
    # Serialise once with a sentinel stamp, then substitute per message (json.dumps per message
    # would cost ~100 us each for many bodies).
    sentinel = '{"sec":-1,"nsec":-1}'
    msg = {"deletions": [], "entities": [{"timestamp": {"sec": -1, "nsec": -1}, **e} for e in entities]}
    template = json.dumps(msg, separators=(",", ":")).replace("%", "%%").replace(sentinel, '{"sec":%d,"nsec":%d}')
    n = len(entities)
    out = [(template % ((ns // 1_000_000_000, ns % 1_000_000_000) * n)).encode() for ns in chosen.tolist()]
    return chosen, out
