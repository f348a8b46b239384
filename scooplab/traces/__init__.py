"""Logged trials side by side as time series: `scooplab traces RUN_DIR...`.

Data flow: trial files (simulated runs and imported rig logs alike) -> named series (`series`: each experiment
says which, e.g. a hand's link angles and fingertip heights, an arm's z) -> aligned at an event and compared over a
window (`compare`: a simulated run as its median and 10-90 % band, each real trial as a line, the error after
resampling to the coarser clock, peaks) -> PNGs and CSVs (`figures`). The study engine's trace objective uses
the same error (`compare.trace_error`).
"""
