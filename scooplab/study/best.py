"""STUDY_DIR/best.toml: the base protocol with the study's best values, ready for `scooplab run`.

The selected condition blocks get the best values set in the block (with a split, one block per group, each
with its own group's values); the base's other blocks are kept unchanged, with the protocol's own
repetitions. A calibration against the paper without a split writes its values as the protocol's
[calibration] table instead (study, fit rows, values: `scooplab.protocol.Calibration`), which each trial logs
and the report reads to mark fit and held-out rows; the same table pasted into a protocol of the full Table I
runs the calibrated model there. Combinations of a block that the selection left out are not in the file (its
header says so). That full run, not the study's evaluations, is what a claim about held-out rows rests on.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from scooplab.derived import Selection, _digest, _narrow, parse, render, write_text
from scooplab.protocol import loads
from scooplab.study.spec import StudySpec


def best_text(spec: StudySpec, best: dict[Any, dict], header: list[str]) -> str:
    """TOML text: `best` maps each split group (None without a split) to its best values."""
    base = spec.protocol
    doc = parse(base)
    defaults = doc["defaults"]
    as_table = _as_calibration(spec)
    if as_table:
        import tomlkit

        (values,) = best.values()
        table = tomlkit.table()
        table["study"] = spec.name
        fit = tomlkit.array()
        for f in spec.reference.fit:  # inline, as a person writes them
            row = tomlkit.inline_table()
            row.update(f)
            fit.append(row)
        table["fit"] = fit
        table["values"] = dict(values)
        doc["calibration"] = table
        best = {None: {}}
    blocks, dropped = [], 0
    for block in doc["conditions"]:
        narrowed = []
        for group, values in best.items():
            where = dict(spec.select.where)
            if spec.split is not None:
                where[spec.split] = group
            kept = _narrow(block, Selection(where), base, defaults)
            if kept is None:
                continue
            if spec.split is not None and isinstance(kept.get(spec.split), list) and len(kept[spec.split]) == 1:
                kept[spec.split] = kept[spec.split][0]
            for k, v in values.items():
                kept[k] = v
            narrowed.append(kept)
        if not narrowed:
            blocks.append(block)
            continue
        blocks.extend(narrowed)
        dropped += _size(block) - sum(_size(b) for b in narrowed)
    lines = [f"scooplab {spec.kind} {spec.name}: the base protocol {Path(base.path).name} (sha256 {_digest(base)}) "
             "with the best values", *header]
    if dropped:
        lines.append(f"{dropped} combination(s) of the selected blocks that the study did not select are left out")
    return render(base, doc, blocks, f"{spec.name}-best"[:80], lines)


def _as_calibration(spec: StudySpec) -> bool:
    return (spec.kind == "calibrate" and spec.split is None and spec.reference is not None
            and spec.reference.source == "paper" and "calibration" not in parse(spec.protocol))


def _size(block: dict) -> int:
    n = 1
    for k, v in block.items():
        if k not in ("controller", "repetitions") and isinstance(v, list):
            n *= len(v)
    return n


def write_best(spec: StudySpec, study_dir: Path, best: dict[Any, dict], header: list[str]) -> Path:
    """Validate and write STUDY_DIR/best.toml; returns its path."""
    text = best_text(spec, best, header)
    path = Path(study_dir) / "best.toml"
    loads(text.encode("utf-8"), path)  # a bug here must not leave a file that `scooplab run` refuses
    write_text(path, text)
    return path
