"""The trace objective (fit logs) at each of several blade frictions, on the trace fit's dynamics (not a test).

    python bench/friction_from_traces.py MU [MU ...] [--logs runs/authors-scoops] [-o /tmp/friction-runs]

For each MU: `scooplab run scooplab/protocols/scooping/domino-logged.toml --reps 4 -j 2` with the shipped
scooping-traces calibration's values and `digit_friction = MU`, then the trace study's objective
(`scooplab.study.trace_reference.objective`: summed squared RMS error over the declared spreads, fit logs only) and
each channel's median RMS error. The logs are the authors' imported scoops (`python bench/authors_logs.py`), in the
working directory as the study names them. Used to choose among the count study's tied frictions
(results/studies/scooping-calibrate/friction_choice.md).
"""

from __future__ import annotations

import argparse
import subprocess
from pathlib import Path

from scooplab.calibrations import load as load_calibration
from scooplab.study.spec import load
from scooplab.study.trace_reference import logs, objective

STUDY = Path(__file__).resolve().parents[1] / "scooplab" / "protocols" / "studies" / "scooping-traces.toml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("frictions", nargs="+", type=float)
    ap.add_argument("-o", "--out", type=Path, default=Path("/tmp/friction-runs"))
    args = ap.parse_args()
    ref = load(STUDY).reference.traces
    fit, _held = logs(ref)  # the held-out logs are not scored here
    traced = load_calibration("scooping-traces").values
    sets = [a for k, v in traced.items() for a in ("--set", f"{k}={v!r}")]
    for mu in args.frictions:
        out = args.out / f"mu{mu:g}"
        if not out.exists():
            base = STUDY.parent.parent / "scooping" / "domino-logged.toml"
            subprocess.run(["scooplab", "run", str(base), "-o", str(out), "-j", "2", "--reps", "4", "--no-report",
                            *sets, "--set", f"digit_friction={mu!r}"], check=True, capture_output=True)
        value, detail = objective(ref, fit, out)
        rms = ", ".join(f"{k[4:-1]} {v:.3g}" for k, v in detail.items() if k.startswith("rms["))
        print(f"digit_friction {mu:g}: trace objective {value:.1f} ({detail['fit_trace_error']:.2f} spreads); {rms}")


if __name__ == "__main__":
    main()
