# Conditional weighted potential field (paper 2.3): weighted sum if a target is within good range,
# else follow the nearest. Breakpoints ro1-3, rr1-2 and the 0.1 reduction: TrackerConfig defaults.
defaults:
  - base_tracker
name: conditional
weighting: farther
good_range: 0.45   # m (Fig. 4 setting; Fig. 5 sweeps it)
