# Default multirun launcher: joblib's settings (n_jobs) for museum_lab's pool of worker processes
# (museum_lab/jobs/batch.py), on both cores; any other Hydra launcher runs one Hydra job per setting.
# `hydra/launcher=basic` runs the same jobs one after another in this process.
defaults:
  - joblib
n_jobs: 2
