"""The exact tests' results a report computed, kept beside it, so that a report re-run over the same counts
imports no scipy (scipy.stats ~1 s, scipy.special ~0.4 s of a warm report over 15,600 trials).

A result is a pure function of its arguments (integer counts, or one float) and of scipy's version, so the
memo is keyed by both: `scooplab.report.stats` asks :func:`value` for ``(kind, args)`` and computes it with
scipy only when neither this process nor the report directory's ``.stats-cache.json`` (loaded by
:func:`kept_in`, for the same scipy version) has it. Results are stored as JSON numbers, which give the same
float back bit for bit; a missing, unreadable or other-version file is simply recomputed.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["MEMO_NAME", "kept_in", "value"]

MEMO_NAME = ".stats-cache.json"  # in the report directory
_MEMO: dict[str, list[float]] = {}  # "kind:arg,arg,..." -> the result's floats, this process's
_used: set[str] = set()  # keys asked for since the report directory's file was loaded


def _scipy_version() -> str:
    from importlib.metadata import PackageNotFoundError, version  # without importing scipy

    try:
        return version("scipy")
    except PackageNotFoundError:
        return "-"


def value(kind: str, args: tuple, compute: Callable[[], tuple[float, ...]]) -> tuple[float, ...]:
    """``compute()`` (a tuple of floats, computed with scipy), or the result kept for ``(kind, args)``."""
    key = f"{kind}:{','.join(map(repr, args))}"
    _used.add(key)
    got = _MEMO.get(key)
    if got is None:
        got = _MEMO[key] = [float(x) for x in compute()]
    return tuple(got)


@contextmanager
def kept_in(out_dir: Path | str | None) -> Iterator[None]:
    """Within: the results kept in `out_dir` are used; after: every result asked for that its file lacks is added
    to it, computed here or already known to this process (none when `out_dir` is None or unwritable: they are
    then computed again next time)."""
    if out_dir is None:
        yield
        return
    path = Path(out_dir) / MEMO_NAME
    version = _scipy_version()
    in_file: set[str] = set()
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if isinstance(data, dict) and data.get("scipy") == version and isinstance(data.get("results"), dict):
            for k, v in data["results"].items():
                if isinstance(v, list) and all(isinstance(x, (int, float)) for x in v):
                    _MEMO.setdefault(k, [float(x) for x in v])
                    in_file.add(k)
    except (OSError, ValueError):
        pass
    _used.clear()
    yield
    if _used <= in_file:
        return
    tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps({"scipy": version, "results": dict(sorted(_MEMO.items()))}), encoding="utf-8")
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)
