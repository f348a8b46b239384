"""scooplab: run, log, replay and report dynamic-grasping experiments.

Data flow: protocol -> runner -> (controller, plant) -> log -> report.
"""

__version__ = "0.1.0"
