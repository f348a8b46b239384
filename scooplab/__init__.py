"""scooplab: run, log, replay and report dynamic-grasping experiments.

Data flow: protocol -> runner -> (controller, plant) -> log -> report.
"""

__version__ = "0.1.0"


def load_trials(run_dir):
    """A run's trials as a pandas DataFrame: one row per finished trial (params, seed, outcome, timings)."""
    from scooplab.report.index import load_trials as _load

    return _load(run_dir)


def load_channels(trial_path):
    """One trial's channels as pandas DataFrames: {"obs", "cmd", "truth", "truth_poses", "events"}."""
    from scooplab.log.mcap_io import channel_frames

    return channel_frames(trial_path)
