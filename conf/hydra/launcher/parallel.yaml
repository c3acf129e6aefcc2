# Default multirun launcher: joblib (loky processes) on both cores, one Hydra job per setting.
# `hydra/launcher=basic` runs the same jobs one after another in this process.
defaults:
  - joblib
n_jobs: 2
