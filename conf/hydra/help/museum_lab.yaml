# `python -m museum_lab --help`. The template goes through OmegaConf (${...}) and then Python's
# string.Template, where $APP_CONFIG_GROUPS and $FLAGS_HELP are filled in and $$ is a plain $.
app_name: museum_lab
header: |
  python -m museum_lab [GROUP=OPTION ...] [KEY=VALUE ...] [-m]      (or: museum-lab ...)

  Simulates the multi-robot museum problem: robots search for and track targets in a museum, as
  the configuration says. One job = one configuration run for `episodes` episodes of `steps` steps;
  its results go to a job folder of its own, and a rerun of a complete job skips it (resume).
footer: |
  Results: ${ml_outputs:}/<name>/<overrides>/ holds .hydra/config.yaml, episodes.csv,
  arrays.npz and metrics.json (written last: without it the job is not complete). Set
  $$MUSEUM_LAB_OUTPUTS to put them elsewhere. Then:
    python -m museum_lab.figures        Fig. 3-6 and claims.md in ${ml_outputs:}/figures
    python -m museum_lab.aggregate      one table of every job (--out FILE.csv writes it)
    python -m museum_lab.animate ...    one episode as a GIF

  README.md has more; docs/model.md says which paper sentence each choice implements.
  --hydra-help shows Hydra's own options.
template: |
  ${hydra.help.header}
  == Examples ==
    python -m museum_lab tracker=conditional tracker.good_range=0.45      one job, paper scale
    python -m museum_lab +experiment=tracking_goodrange -m                a paper sweep (Fig. 5), both cores
    python -m museum_lab +experiment=search_memory episodes=4 steps=3000 -m    a quick, small version
    python -m museum_lab 'tracker=pure,conditional' seed=0,1 -m           a sweep: every combination
    python -m museum_lab +experiment=search_memory dry_run=true -m        list the jobs, run nothing
    python -m museum_lab +experiment=evaluate policy.impl=examples.my_policy:make -m
                                  your policy against the paper's controllers (README: Evaluate a policy)

  == Running ==
    -m                 multirun: one job per combination of the comma lists and the experiment's sweep
    +experiment=NAME   a paper sweep, one of the experiment options below (tune_goodrange searches
                       the good range with Optuna: pip install -e '.[tune]')
    force=true         recompute complete jobs (and replace another config's results in the folder)
    reuse=any          keep complete jobs computed by other code (edited rules, other numba): the
                       figures mark them; by default such a job is recomputed
    dry_run=true       validate every job and list which would be computed or skipped; nothing runs
    name=NAME          the first folder level under the outputs root (default: single)
    episodes=N steps=N seed=N       how much to simulate, and the seed episodes derive theirs from
    max_memory_gb=X    refuse a job whose arrays would need more (default 4)
    hydra/launcher=basic            run a sweep's jobs one after another in this process
    hydra.launcher.n_jobs=N         joblib worker processes for a sweep (default 2)

  Every value is checked before anything runs; a bad one stops with a message naming the key.
  --cfg job prints the composed config WITHOUT checking it: an invalid value shows there without
  a word. dry_run=true checks it.

  == Config groups (GROUP=OPTION; base_* are the schema defaults, not options) ==
  $APP_CONFIG_GROUPS

  ${hydra.help.footer}
