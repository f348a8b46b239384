"""What every bench does first: print the machine's load average and refuse to time above 0.5 (not a bench).

A figure timed beside a study, a full run or a helper's work is not a figure of the code (the last performance
figures were, and were wrong by up to 4x). `check_idle(force)` prints the 1-minute load average; above `LIMIT` it
exits with one line unless `force`, and then every figure the bench prints is marked loaded.
"""

from __future__ import annotations

import os
import sys

LIMIT = 0.5  # 1-minute load average: above it something else is running on a 2-core machine


def check_idle(force: bool = False, limit: float = LIMIT) -> str:
    """'' on an idle machine, else (with `force`) the mark to put beside every figure; exits 2 otherwise."""
    load = os.getloadavg()[0]
    print(f"load average {load:.2f} (1 min) on {os.cpu_count()} cores at the start")
    if load <= limit:
        return ""
    if not force:
        print(f"Error: load average {load:.2f} > {limit}: something else is running; a figure timed beside it is "
              "not the code's. Wait for an idle machine, or give --force (every figure is then marked loaded)",
              file=sys.stderr)
        raise SystemExit(2)
    return f" [LOADED: load {load:.2f} at the start]"


def add_force_option(ap) -> None:
    """--force on an argparse parser: time even above the load limit, every figure marked loaded."""
    ap.add_argument("--force", action="store_true",
                    help=f"time even if the load average is above {LIMIT} (every figure is then marked loaded)")
