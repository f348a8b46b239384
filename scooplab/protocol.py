"""Experiment protocols: TOML file -> validated `Protocol` -> list of `TrialSpec`.

A protocol is data, never code: it is parsed with tomllib and every key is checked against what the scene,
the controllers and the outcome criterion declare (`scooplab.params.Param`). Any problem raises
`ProtocolError`, whose message is one line naming the file, the line where known, the key and what was
expected.

Tables:
    [protocol]   name, paper ("A", "B" or ""), scene, seed, description
    [physics]    timestep_s, control_timestep_s, solver_iterations, gravity_m_s2, friction
    [defaults]   any declared parameter, for every trial
    [noise]      parameter = { normal = [mean, sd] } | { uniform = [low, high] }, drawn per trial from the
                 trial's own seed and clipped to the parameter's declared range
    [[conditions]] controller = "..." (or a list of controllers: a factor like any other), repetitions = N,
                 and parameters: a list value is a factor; each block expands to the product of its lists x
                 repetitions
    [outcome]    criterion = "..." (default: the scene's), and its parameters
    [calibration] use = "<name>": a shipped calibration (`scooplab.calibrations`) of the protocol's scene; or,
                 inline, study = "<name>", fit = [{ <Table I key> = value | [values] }, ...], values = { ... }:
                 assumed constants fitted by a declared study on declared Table I rows (every other row is held
                 out); the values apply like [defaults], which may not set them again; each trial logs the record

Seeds: a trial's seed derives from the protocol seed and the trial's identity (its id) through numpy's
SeedSequence, never from its position in the run, so worker count and order change nothing.
"""

from __future__ import annotations

from pathlib import Path

from scooplab.protocol_checks import _Validator, check_calibration
from scooplab.protocol_model import (
    BLOCK_KEYS,
    CALIBRATION_KEYS,
    MAX_COMBINATIONS,
    MAX_DOTS,
    MAX_FILE_BYTES,
    MAX_TRIALS,
    NAME_RE,
    PROTOCOL_KEYS,
    TABLES,
    Calibration,
    Condition,
    Noise,
    Protocol,
    ProtocolError,
    TrialSpec,
    all_params,
    declared_defaults,
    parse_toml,
    read_limited,
    trial_seed,
)
from scooplab.text import show as _show

__all__ = ["BLOCK_KEYS", "CALIBRATION_KEYS", "MAX_COMBINATIONS", "MAX_DOTS", "MAX_FILE_BYTES", "MAX_TRIALS",
           "NAME_RE", "PROTOCOL_KEYS", "TABLES", "Calibration", "Condition", "Noise", "Protocol", "ProtocolError",
           "TrialSpec", "_Validator", "_show", "all_params", "check_calibration", "declared_defaults", "load", "loads",
           "parse_toml", "read_limited", "trial_seed"]


def load(path: str | Path) -> Protocol:
    """Read and validate a protocol file. Raises ProtocolError with a one-line message."""
    path = Path(path)
    return loads(read_limited(path), path)


def loads(raw: bytes, path: str | Path = "<protocol>", pinned: dict | None = None) -> Protocol:
    """Validate protocol text (bytes of a TOML file).

    `pinned`: the calibration record a logged trial ran with (its metadata ``calibration``); `[calibration]
    use = ...` then takes its study, fit and values instead of today's shipped file, so that a replay runs
    the model the trial ran even after the shipped calibration was refitted.
    """
    text, doc = parse_toml(raw, path)
    return _Validator(path, text, pinned).protocol(doc, raw)
