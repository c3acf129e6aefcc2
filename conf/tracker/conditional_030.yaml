# The conditional field at good range 0.30 m: a tracker option of its own, so a sweep over trackers
# (conf/experiment/robustness_tracking.yaml) runs each good range once and pure/weighted once,
# where sweeping tracker.good_range would re-run the trackers that ignore it.
defaults:
  - conditional
name: conditional_030
good_range: 0.30   # m
