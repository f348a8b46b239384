"""Studies: `scooplab tune` (the best controller settings) and `scooplab calibrate` (the simulation's
assumed constants fitted to a reference table on declared rows), one engine on Optuna.

spec.py (study file -> StudySpec), engine.py (the Optuna loop; each evaluation an ordinary run),
storage.py (the storage, who runs what, resume),
objective.py (success rate, binomial deviance), reference.py (Table I rows), best.py (best.toml),
report.py (`scooplab report STUDY_DIR`), commands.py (the CLI).
"""
