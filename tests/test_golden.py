"""Committed golden logs replay: re-judged, controller replay and re-simulation match bit for bit."""

from __future__ import annotations

from pathlib import Path

import pytest

from scooplab.replay import replay

GOLDEN = sorted((Path(__file__).parent / "golden").glob("*.mcap"))


def test_there_are_golden_logs():
    assert len(GOLDEN) == 5  # two of paper B (golden.toml), three of paper A (golden_scoop.toml)


@pytest.mark.parametrize("path", GOLDEN, ids=lambda p: p.stem)
def test_golden_log_replays(path):
    verdicts = replay(path, resim=True)
    assert all(v.ok for v in verdicts), [f"{v.check}: {v.detail}" for v in verdicts]
