"""Screenshots of trials in the real Rerun viewer, at the start, at contact and after the lift (not a test).

Run under a display; on a machine without one, with Xvfb and Mesa's lavapipe Vulkan driver (apt: xvfb,
mesa-vulkan-drivers):

    xvfb-run -a -s "-screen 0 1600x1000x24" python bench/viewer_screenshots.py tests/golden/*.mcap -o results/viewer

For each TRIAL.mcap it builds the recording from the MCAP file (as `scooplab view` does), opens it in a viewer of
its own and saves <stem>_{start,contact,lifted}.png. The contact time is the first of the log's events
contact_detected / grasp_initiated / collision_detected; "lifted" is 0.1 s after the phase that holds the
object (hold), else the trial's end.
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import time
from pathlib import Path

CONTACT_EVENTS = ("contact_detected", "collision_detected", "grasp_initiated")


def moments(log) -> dict[str, float]:
    end = float(log.channels["obs"].time_s[-1])
    contact = next((e.time_s for e in log.events if e.kind in CONTACT_EVENTS), end / 2)
    hold = next((e.time_s for e in log.events if e.kind == "phase" and str((e.detail or {}).get("phase")) == "hold"),
                None)
    lifted = min(end, hold + 0.1) if hold is not None else end
    return {"start": 0.0, "contact": float(contact), "lifted": float(lifted)}


def main() -> None:
    from rerun.experimental import ViewerClient

    from scooplab.log.mcap_io import read_trial
    from scooplab.log.rerun_io import write_rrd
    from scooplab.view import TIMELINE, _free_port, _start_viewer

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trials", nargs="+", type=Path)
    ap.add_argument("-o", "--out", type=Path, default=Path("results/viewer"))
    ap.add_argument("--settle-s", type=float, default=4.0, help="wait after each time change before the shot")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for trial in args.trials:
        log = read_trial(trial)
        tmp = Path(tempfile.mkdtemp(prefix="scooplab-shots-"))
        rrd = tmp / f"{trial.stem}.rrd"
        write_rrd(rrd, log)
        port = _free_port()
        client = _start_viewer(ViewerClient, f"rerun+http://127.0.0.1:{port}/proxy", port, tmp)
        opened = client.open(str(rrd))
        recording = opened.store_ids[0] if opened.store_ids else None
        stem = trial.stem.split("__")[0]
        for name, t in moments(log).items():
            for _ in range(50):  # a recording still loading may not know its timelines yet
                try:
                    client.set_time(TIMELINE, duration=t, play_state="paused", recording=recording)
                    break
                except (RuntimeError, ConnectionError):
                    time.sleep(0.2)
            time.sleep(args.settle_s)
            path = args.out / f"{stem}_{name}.png"
            client.save_screenshot(str(path.resolve()))
            print(f"{path}  (t = {t:.3f} s)")
        subprocess.run(["pkill", "-f", f"rerun --port {port} "], check=False)  # our own viewer, by its port


if __name__ == "__main__":
    main()
