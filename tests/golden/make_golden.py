"""Regenerate the golden logs from golden*.toml (run from the repository root)."""

from pathlib import Path

from scooplab.log.mcap_io import write_trial
from scooplab.protocol import load
from scooplab.runner.trial import run_trial

HERE = Path(__file__).parent

if __name__ == "__main__":
    for toml in sorted(HERE.glob("golden*.toml")):
        protocol = load(toml)
        for spec in protocol.trials():
            log = run_trial(protocol, spec)
            n = write_trial(HERE / f"{spec.trial_id}.mcap", log)
            print(f"{toml.name} {spec.trial_id}: {log.meta['outcome']} ({log.meta['reason']}), {n} bytes")
