"""Where a log came from: scooplab version, git revision, package versions (computed once per process)."""

from __future__ import annotations

import functools
import subprocess
from importlib import metadata
from pathlib import Path

import scooplab

PACKAGES = ("numpy", "pybullet", "mcap", "rerun-sdk", "scipy", "pandas")


@functools.cache
def provenance() -> dict:
    """{"scooplab_version", "git_revision", "packages": {name: version}}."""
    try:
        rev = (
            subprocess.run(
                ["git", "rev-parse", "HEAD"],
                cwd=Path(scooplab.__file__).parent,
                capture_output=True,
                text=True,
                timeout=5,
            ).stdout.strip()
            or "unknown"
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=Path(scooplab.__file__).parent,
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
        if dirty and rev != "unknown":
            rev += "-dirty"
    except (OSError, subprocess.SubprocessError):
        rev = "unknown"
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "absent"
    return {"scooplab_version": scooplab.__version__, "git_revision": rev, "packages": versions}
