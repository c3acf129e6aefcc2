# @package _global_
# Beyond Fig. 5: Optuna (TPE) searches the conditional field's good range continuously, in
# (0, sensor range], for the largest mean P. Needs `pip install -e .[tune]`. The study is kept in
# outputs/tune_goodrange/optuna.db: every re-run adds n_trials trials to the same study, and trial
# settings that already have complete results are skipped as in any sweep.
# Report: `python -m museum_lab.tune`. To also search the reduction ratio, add
# `'tracker.reduction_ratio=interval(0.01,1.0)'` to the command line.
defaults:
  - override /world: tracking
  - override /targets: random
  - override /search_policy: none
  - override /tracker: conditional
  - override /hydra/sweeper: optuna
name: tune_goodrange
episodes: 40
steps: 45000
hydra:
  sweeper:
    direction: maximize
    study_name: ${name}
    storage: sqlite:///${ml_outputs:}/${name}/optuna.db
    n_trials: 40
    n_jobs: 2            # trials per batch; the launcher runs them in parallel
    sampler:
      seed: 0
    params:
      tracker.good_range: interval(0.05, 0.5)   # world.sensor_range of the tracking set-up is 0.5 m
