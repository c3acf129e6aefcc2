# Weighted potential field (Eq. 2): only the robot farther than another sensing robot is reduced.
defaults:
  - base_tracker
name: weighted
weighting: farther
good_range: null
