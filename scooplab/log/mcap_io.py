"""The durable form of a `TrialLog`, public API: one indexed MCAP file per trial, written fast and read defensively.

File content
------------
* Per-tick channel `<name>` -> topic `/<name>`, `cdr` messages with a `ros2msg` schema
  `scooplab/msg/<Name>` (Foxglove plots it with no extension). Payload: CDR little-endian header,
  then float64 `time_s` and one float64 per field. `time_s` is in the payload, not only in the log
  time, because `round(time_s * 1e9) / 1e9` is not bit-exact. The schema keeps the field names readable:
  "ball.x" is field `x` of a nested message `ball`, "pad_force[3]" element 3 of a fixed array `float64[6]
  pad_force`, each part a ROS 2 name ("distalL0.px" -> `distal_l0.px`), so Foxglove's message path is
  `/truth_poses.distal_l0.px`; the payload bytes are the same flat float64s either way (`ros_paths` has the
  rule and its fallback). The exact names, their units, labels and the names of coded values live in the
  channel metadata ("scooplab.fields", "scooplab.units", "scooplab.labels", "scooplab.states"); a coded field
  (a controller's `phase`) is preceded in the schema by float64 constants naming its codes (`CLOSING=1`),
  which Foxglove shows beside the value. Files written before this (flat `pad_force_3` names, `[]` units)
  read the same: the reader takes the names from the metadata, never from the schema.
  log_time = publish_time = origin + round(time_s * 1e9) ns, origin = meta "log_time_origin_ns" (0 unless
  the run used `--log-time wall`: the trial's start in Unix ns); sequence = tick (so 0 <= tick < 2**32).
* Events -> `/events`, one `json` message each; sequence = index in `TrialLog.events`, so the list
  order survives even though messages are stored in time order.
* `/tf` (foxglove.FrameTransforms) and `/scene` (foxglove.SceneUpdate): 3D views, see
  `scooplab.log.foxglove`; never read back.
* Metadata "scooplab.trial" (each meta key -> json.dumps(value), plus "scooplab.crc32": CRC-32 of the
  other items), "scooplab.geometry" ({"bodies": JSON list} and, with scenery, {"scenery": JSON list of
  bodies with their fixed "pose"}); one Attachment per `TrialLog.attachments` entry. The Header's profile
  is "scooplab" (`mcap_format.PROFILE` says why not "ros2"). Chunks are time slices across all channels;
  the summary indexes every chunk, metadata record and attachment.

Modules: `mcap_format` (what writer and reader share), `mcap_messages` + `mcap_assembler` +
`mcap_write` (writing), `mcap_scan` + `mcap_read` (reading), `mcap_check` (integrity checks); this
module is the API and the untrusted-input boundary that turns every reading failure into `LogError`.

Speed (bench/bench_mcap.py: 3000 ticks x 4 channels x 30 fields, 2-core shared VM): the 12000
per-tick Message records are built in bulk in ~1.3 ms (the stock `mcap.writer.Writer.add_message`
loop costs 7-13 us per message, ~150 ms in all); the whole file without compression ~10 ms (CRCs
and the /tf JSON are most of it), with zstd level 1 ~25-35 ms (compression is most of it).
`read_meta` ~0.5 ms, `check_trial(deep=False)` ~1 ms, `read_trial` and `check_trial()` ~20 ms.
Safety: writes are atomic (temp file + fsync + os.replace).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from . import mcap_check, mcap_read
from .mcap_format import (
    GEOMETRY_METADATA,
    META_CRC_KEY,
    TIME_FIELD,
    TRIAL_METADATA,
    CorruptMcap,
    LogError,
    NotATrial,
    channel_layout,
    ros_paths,
    ros_schema,
    schema_name,
)
from .mcap_write import encode_trial, write_trial
from .trial_log import TrialLog
from .units import DIMENSIONLESS, label_of, unit_of

__all__ = [
    "GEOMETRY_METADATA",
    "META_CRC_KEY",
    "TRIAL_METADATA",
    "LogError",
    "channel_frames",
    "channel_layout",
    "check_trial",
    "encode_trial",
    "read_meta",
    "read_trial",
    "ros_paths",
    "ros_schema",
    "schema_name",
    "write_trial",
]


@contextmanager
def _reading(path: Path | str) -> Iterator[None]:
    """The untrusted-input boundary: anything that goes wrong inside becomes one `LogError`.

    Catching broadly is deliberate here: a corrupt file can make struct, json, zstd, numpy or the
    mcap record classes fail in many ways, and callers (CLI, report, notebooks) want one clean error.
    """
    try:
        yield
    except LogError:
        raise
    except FileNotFoundError as e:
        raise LogError(path, "no such file") from e
    except OSError as e:
        raise LogError(path, f"cannot read: {e.strerror or e}") from e
    except CorruptMcap as e:
        raise LogError(path, f"corrupt MCAP: {e}") from e
    except NotATrial as e:
        raise LogError(path, f"not a scooplab trial log ({e})") from e
    except Exception as e:
        detail = f"{type(e).__name__}: {e}" if str(e) else type(e).__name__
        raise LogError(path, f"unreadable MCAP ({detail})") from e


def read_trial(path: Path | str) -> TrialLog:
    """Read a whole trial back, bit-exact for every float; all CRCs are checked.

    Raises:
        LogError: the file is missing, truncated, corrupt, or not a scooplab trial log.
    """
    with _reading(path):
        scan, _ = mcap_read.load(path)
        return mcap_read.build_log(scan)


def read_meta(path: Path | str) -> dict[str, Any]:
    """Only the trial metadata, from the footer, summary and metadata index (~3 reads, no chunks).

    Raises:
        LogError: as `read_trial`.
    """
    with _reading(path):
        return mcap_read.read_meta_only(path)


def check_trial(path: Path | str, deep: bool = True) -> tuple[bool, str]:
    """Integrity check: (True, "") or (False, one-line reason). Never raises for a bad file.

    Args:
        path: the trial file.
        deep: True (default, ~15-20 ms for a 3000-tick trial): everything below, then the whole
            file is read, the data section CRC and every chunk CRC checked, every message decoded,
            and the statistics and chunk/metadata indexes compared with the data. False (~1 ms,
            independent of the trial length, for resuming large runs): magics, footer, summary and
            its CRC, the statistics against the indexes, every indexed chunk, message index,
            metadata and attachment record where the summary says (inside the file, right kind,
            right length), and the trial metadata with a valid "scooplab.crc32" and an "outcome".
            A file truncated at any point, or with a corrupt footer, summary or trial metadata,
            fails both; a bit flip inside a chunk (or an attachment payload, or the geometry
            metadata) is only caught by deep=True.
    """
    try:
        with _reading(path):
            problem = mcap_check.deep_problem(path) if deep else mcap_check.shallow_problem(path)
    except LogError as e:
        return False, str(e)
    return (False, f"{path}: {problem}") if problem else (True, "")


def channel_frames(path: Path | str) -> dict[str, Any]:
    """The trial as pandas DataFrames, for notebooks.

    Returns:
        {channel name: DataFrame with columns tick, time_s (s), <fields...>} plus "events":
        DataFrame with columns tick, time_s (s), kind, detail (dict). Each channel's frame carries its units
        in `df.attrs["units"]` ({column: unit}, "" where none was logged), its readable labels in
        `df.attrs["labels"]` and the names of coded values in `df.attrs["states"]` ({column: {code: name}}).

    Raises:
        LogError: as `read_trial`.
    """
    log = read_trial(path)
    with _reading(path):
        return frames_of(log)


def frames_of(log: TrialLog) -> dict[str, Any]:
    """A read trial's channels and events as DataFrames, laid out as `channel_frames` returns them."""
    import pandas as pd  # heavy import, only needed here

    frames: dict[str, Any] = {}
    for name, ch in log.channels.items():
        df = pd.DataFrame(ch.values, columns=list(ch.fields))
        # allow_duplicates: a field may itself be called "tick" or "time_s"; keep both.
        df.insert(0, TIME_FIELD, ch.time_s, allow_duplicates=True)
        df.insert(0, "tick", ch.tick, allow_duplicates=True)
        # In attrs, not in the columns: the frames keep their shape, and pandas carries attrs through copies,
        # selections and arithmetic on one frame (a concat of frames with different attrs drops them).
        df.attrs["units"] = {"tick": DIMENSIONLESS, TIME_FIELD: "s", **{f: unit_of(ch, f) for f in ch.fields}}
        df.attrs["labels"] = {f: label_of(ch, f) for f in ch.fields}
        df.attrs["states"] = {f: dict(codes) for f, codes in ch.states.items()}
        frames[name] = df
    frames["events"] = pd.DataFrame(
        {
            "tick": np.array([e.tick for e in log.events], dtype=np.int64),
            "time_s": np.array([e.time_s for e in log.events], dtype=np.float64),
            "kind": [e.kind for e in log.events],
            "detail": [e.detail for e in log.events],
        }
    )
    return frames
