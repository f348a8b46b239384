"""Logs scooplab did not write, brought into ordinary run directories: `scooplab import FORMAT SOURCE...`.

Data flow: a source file (untrusted bytes) -> a format's reader (`Reader`: bytes -> `Imported`, or `ImportProblem`
naming what was expected) -> `scooplab.importing.trials.imported_log` (the TrialLog with identity, declared
conditions and provenance) -> RUN_DIR/trials/<trial-id>.mcap, written atomically like a run's trial. Every
report, viewer, comparison and `replay` then works on it as on a run.

Formats are plugins like scenes: an experiment declares ``importers = {"name": "module:reader"}``
(`scooplab.registry.Experiment`); the core brings the format that is not any one rig's (``rosbag2``).
"""
