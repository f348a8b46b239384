"""A report's figures are drawn again only when what they show may have changed.

Rendering a PNG costs ~1 s of matplotlib (the generic report's four took ~4.7 s of a warm report over a
4,680-trial run), and a report re-run over an unchanged run would draw the same pixels again. So every
figure set is drawn through :func:`cached`, which keys it on

* its inputs: the data it is drawn from (DataFrames value by value, with their columns, dtypes, index and
  attrs), and the size and change stamps of any file it reads itself (a trial's channels);
* its code: the source of the report modules that draw it (scooplab/report/ and the experiment's report
  package with its reference tables, plus any module named), the versions of matplotlib, numpy and pandas,
  and matplotlib's configuration (its environment variables, the matplotlibrc files it would read);

and skips drawing when the report directory's ``.figure-cache.json`` holds that key for that figure set
and every PNG it wrote is still there with the size and modification time it had when written (a PNG
deleted, replaced or edited is drawn again). Anything unusual (no cache, an unreadable one, another key)
draws. The report's other files (tables, findings) are always written: they cost milliseconds.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import sys
from collections.abc import Callable, Iterable
from functools import cache
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["CACHE_NAME", "cached", "digest"]

CACHE_NAME = ".figure-cache.json"  # in the report directory: figure set -> key and the PNGs it wrote
_VERSION = 1  # of the key's recipe
_REPORT_DIR = Path(__file__).resolve().parent


def _feed(h, obj: object) -> None:
    """Feed `obj` to the hash `h` by value: exact (floats by their bytes, objects by repr, which tells 1
    from "1"), and the same for equal data however it was built (a cold or a warm index)."""
    if isinstance(obj, pd.DataFrame):
        h.update(b"F%d:" % len(obj.columns))
        h.update(repr((list(obj.columns), [str(t) for t in obj.dtypes], obj.attrs)).encode())
        _feed(h, obj.index)
        for i in range(obj.shape[1]):
            _feed(h, obj.iloc[:, i].to_numpy())
    elif isinstance(obj, (pd.Series, pd.Index)):
        h.update(repr((obj.name, str(obj.dtype))).encode())
        _feed(h, obj.to_numpy())
    elif isinstance(obj, np.ndarray):
        h.update(f"A{obj.dtype.str}{obj.shape}".encode())
        if obj.dtype.kind in "biufcmM":
            h.update(np.ascontiguousarray(obj).tobytes())
        else:
            h.update(repr(obj.tolist()).encode())
    elif isinstance(obj, (list, tuple)):
        h.update(b"L%d:" % len(obj))
        for x in obj:
            _feed(h, x)
    else:
        h.update(repr(obj).encode())
    h.update(b";")


def digest(*inputs: object) -> str:
    """A hex digest of `inputs` by value (see :func:`_feed`)."""
    h = hashlib.sha256()
    _feed(h, list(inputs))
    return h.hexdigest()


def _version(dist: str) -> str:
    mod = sys.modules.get(dist)
    if mod is not None and getattr(mod, "__version__", None):
        return mod.__version__
    from importlib.metadata import PackageNotFoundError, version  # matplotlib's, without importing it

    try:
        return version(dist)
    except PackageNotFoundError:
        return "-"


@cache
def _code_key(dirs: tuple[str, ...], modules: tuple[str, ...]) -> str:
    """Digest of the source of every .py file in `dirs` (and of their data/: the papers' reference tables) and of
    `modules`, and of the plotting stack's versions."""
    h = hashlib.sha256(repr([_version(d) for d in ("matplotlib", "numpy", "pandas")]).encode())
    files = sorted({p for d in dirs for p in [*Path(d).glob("*.py"), *Path(d).glob("data/*")] if p.is_file()})
    for m in modules:
        spec = importlib.util.find_spec(m)
        if spec is not None and spec.origin:
            files.append(Path(spec.origin))
    for p in files:
        h.update(str(p.name).encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def _rc_stamp() -> list:
    """What of matplotlib's configuration can restyle a figure, without importing it: its environment
    variables and the stamps of the matplotlibrc files it would read (matplotlib.matplotlib_fname's order)."""
    env = {k: os.environ.get(k) for k in ("MATPLOTLIBRC", "MPLCONFIGDIR", "MPLBACKEND")}
    config = env["MPLCONFIGDIR"] or os.path.join(os.environ.get("XDG_CONFIG_HOME") or "~/.config", "matplotlib")
    candidates = ["matplotlibrc", os.path.join(os.path.expanduser(config), "matplotlibrc")]
    if env["MATPLOTLIBRC"]:
        candidates.insert(0, env["MATPLOTLIBRC"])
        candidates.insert(1, os.path.join(env["MATPLOTLIBRC"], "matplotlibrc"))
    return [env, [[os.path.abspath(c), _stat(Path(c))] for c in candidates]]


def _stat(path: Path) -> list[int] | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return [st.st_size, st.st_mtime_ns]


def _load(path: Path) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return data if isinstance(data, dict) and data.get("version") == _VERSION else {}
    except (OSError, ValueError):
        return {}


def _save(path: Path, entry_name: str, entry: dict | None) -> None:
    data = _load(path) or {"version": _VERSION}
    figs = data.setdefault("figures", {})
    if not isinstance(figs, dict):
        figs = data["figures"] = {}
    if entry is None:
        figs.pop(entry_name, None)
    else:
        figs[entry_name] = entry
    tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
    try:
        tmp.write_text(json.dumps(data, indent=1, sort_keys=True), encoding="utf-8")
        os.replace(tmp, path)
    except OSError:  # an unwritable directory: the figures are simply drawn again next time
        tmp.unlink(missing_ok=True)


def cached(out_dir: Path | str, name: str, inputs: tuple, draw: Callable[[], list[Path]], *,
           code_of: Callable | None = None, modules: Iterable[str] = (), files: Iterable[Path | str] = ()
           ) -> list[Path]:
    """``draw()`` (which writes PNGs into `out_dir` and returns their paths), unless the figure set `name`
    is up to date there; then the paths it wrote last time, untouched.

    Args:
        out_dir: the report directory (holds the PNGs and ``.figure-cache.json``).
        name: the figure set's name, unique within a report directory (e.g. "generic").
        inputs: everything the figures are drawn from (DataFrames, values), digested by value.
        draw: draws and writes the figures; returns the PNG paths written (all under `out_dir`).
        code_of: the drawing function (its package's .py files are part of the key; default `draw`).
        modules: further modules whose source the drawing depends on (dotted names).
        files: files the drawing reads itself; their size and times are part of the key.
    """
    out = Path(out_dir)
    fn = code_of or draw
    pkg = Path(sys.modules[fn.__module__].__file__).resolve().parent
    code = _code_key(tuple(sorted({str(_REPORT_DIR), str(pkg)})), tuple(sorted(modules)))
    stamps = []
    for f in files:
        try:
            st = os.stat(f)
            stamps.append([str(f), st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino])
        except OSError:
            stamps.append([str(f), None])
    key = digest(name, code, _rc_stamp(), stamps, *inputs)
    cache_path = out / CACHE_NAME
    entry = _load(cache_path).get("figures", {}).get(name)
    if isinstance(entry, dict) and entry.get("key") == key and isinstance(entry.get("files"), dict):
        paths = [out / n for n in entry["files"]]
        if all(_stat(p) == s for p, s in zip(paths, entry["files"].values(), strict=True)):
            return paths
    _save(cache_path, name, None)  # drawing: a crash half way must not leave the old key trusted
    written = [Path(p) for p in draw()]
    _save(cache_path, name, {"key": key, "files": {p.name: _stat(p) for p in written}})
    return written
