# What each job records: every metric in config/schema.py METRIC_NAMES, P printed per job.
defaults:
  - base_metrics
