"""A run whose driver is killed (kill -9, the OOM killer) leaves no process behind: its workers notice the
driver's exit and end, and with them the fork server and the resource tracker."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import TINY

pytestmark = pytest.mark.slow


def _children() -> dict[int, list[int]]:
    """{ppid: [pid, ...]} of every live (not zombie) process."""
    out: dict[int, list[int]] = {}
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            stat = Path(f"/proc/{name}/stat").read_text()
        except OSError:
            continue
        state, ppid = stat.rsplit(")", 1)[1].split()[:2]
        if state != "Z":
            out.setdefault(int(ppid), []).append(int(name))
    return out


def _descendants(pid: int) -> set[int]:
    tree, found, todo = _children(), set(), [pid]
    while todo:
        for child in tree.get(todo.pop(), []):
            if child not in found:
                found.add(child)
                todo.append(child)
    return found


def _alive(pids: set[int]) -> set[int]:
    live = {p for ps in _children().values() for p in ps}
    return pids & live


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_killing_the_driver_ends_its_workers_fork_server_and_resource_tracker(tmp_path):
    proto = tmp_path / "p.toml"
    proto.write_text(TINY.replace('offset_mm = [0.0, 46.0]', 'offset_mm = [0.0, 11.5, 23.0, 34.5, 46.0]'))
    cmd = [sys.executable, "-m", "scooplab.cli", "run", str(proto), "-o", str(tmp_path / "run"), "-j", "2",
           "--reps", "40", "--no-report"]
    driver = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not list((tmp_path / "run" / "trials").glob("*.mcap")):  # the workers are running trials
            assert driver.poll() is None and time.monotonic() < deadline, "the run did not start"
            time.sleep(0.1)
        family = _descendants(driver.pid)
        assert len(family) >= 4, family  # 2 workers, the fork server, the resource tracker
        driver.send_signal(signal.SIGKILL)
        driver.wait()
        t0 = time.monotonic()
        while _alive(family) and time.monotonic() - t0 < 5:
            time.sleep(0.05)
        gone_s = time.monotonic() - t0
        left = _alive(family)
        assert not left, f"{len(left)} of {len(family)} processes still alive after 5 s (the goal: 1 s)"
        print(f"all {len(family)} processes gone {gone_s:.2f} s after the kill")
    finally:
        for pid in _alive(_descendants(driver.pid) | (locals().get("family") or set())):
            os.kill(pid, signal.SIGKILL)
