"""The real Rerun viewer renders a trial's recording (where the machine allows it: Xvfb and a Vulkan driver such
as Mesa's lavapipe; skipped otherwise). Looked at by a person in results/viewer/; here: the frame is not blank
and the 3D view, the plots and the events panel each show something."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

GOLDEN = Path(__file__).parent / "golden"


@pytest.mark.slow
def test_the_viewer_renders_a_paper_b_trial(tmp_path):
    if shutil.which("xvfb-run") is None or shutil.which("rerun") is None:
        pytest.skip("no xvfb-run or rerun viewer on this machine")
    from PIL import Image

    from scooplab.log.mcap_io import read_trial
    from scooplab.log.rerun_io import write_rrd

    rrd = tmp_path / "trial.rrd"
    write_rrd(rrd, read_trial(next(GOLDEN.glob("reactive*.mcap"))))
    png = tmp_path / "shot.png"
    try:
        r = subprocess.run(["xvfb-run", "-a", "-s", "-screen 0 1280x800x24", "rerun", "--window-size", "1280x800",
                            "--screenshot-to", str(png), str(rrd)], capture_output=True, text=True, timeout=150)
    except subprocess.TimeoutExpired:
        pytest.skip("the viewer did not render within 150 s (no usable GPU driver?)")
    if not png.is_file():
        pytest.skip(f"the viewer wrote no screenshot (status {r.returncode}): {r.stderr.strip()[-200:]}")
    img = np.asarray(Image.open(png).convert("L"), dtype=np.float64)
    h, w = img.shape
    assert w >= 1280 and h >= 800
    # regions of the default layout (fractions of the window): scene top left, plots top middle, events below
    regions = {"scene": img[int(0.1 * h):int(0.5 * h), int(0.15 * w):int(0.38 * w)],
               "plots": img[int(0.1 * h):int(0.5 * h), int(0.42 * w):int(0.78 * w)],
               "events": img[int(0.6 * h):int(0.72 * h), int(0.15 * w):int(0.6 * w)]}
    for name, part in regions.items():
        assert part.std() > 5.0, f"{name} looks blank"
