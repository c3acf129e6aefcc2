# museum_lab primary config. One group per paper noun; `+experiment=NAME` selects a paper sweep.
# Every group option is merged into the dataclass schema (museum_lab/config/schema.py): unknown keys and
# wrong types are rejected, values are range-checked before any simulation.
defaults:
  - museum_schema
  - world: tracking
  - targets: random
  - search_policy: none
  - memory_reading: paper  # after search_policy: a reading of the memory rule sets its keys (docs/model.md)
  - memory_design: paper   # beyond the paper: designs of the shared memory for the whole museum problem
  - comm: perfect          # the intercommunication shared memory uses (beyond the paper: range, loss, delay)
  - tracker: conditional
  - metrics: default
  - policy: rules
  - override hydra/launcher: parallel
  - override hydra/help: museum_lab
  - _self_

name: single          # first directory level under outputs/
episodes: 40
episode_offset: 0     # episodes [offset, offset + episodes); seeds depend on (seed, index) only
steps: 45000
seed: 0
force: false          # true = recompute even if complete results exist (also those of another config)
reuse: same_code      # same_code = a job computed by other code is recomputed; any = kept (marked in the figures)
dry_run: false        # true = validate and list the jobs (computed or skipped), run nothing
progress: true        # progress bar over episodes on a terminal
max_memory_gb: 4.0    # a job whose arrays would need more is refused before it starts

hydra:
  job:
    name: museum_lab
    chdir: false
    config:
      override_dirname:
        exclude_keys: [experiment, force, reuse, dry_run, progress, max_memory_gb, name, hydra.launcher.n_jobs]
  # ml_dirname: the job's overrides as its folder name, shortened past 255 bytes (museum_lab/jobs/tree.py)
  run:
    dir: ${ml_outputs:}/${name}/${ml_dirname:${hydra.job.override_dirname}}
  sweep:
    dir: ${ml_outputs:}/${name}
    subdir: ${ml_dirname:${hydra.job.override_dirname}}
  callbacks:
    preflight:
      _target_: museum_lab.app.Preflight
