# Weighted potential field (Eq. 2): only the robot farther than another sensing robot is reduced.
name: weighted
weighting: farther
reduction_ratio: 0.1
good_range: null
ro1: 0.1   # m
ro2: 0.3
ro3: 0.4
rr1: 0.2
rr2: 0.5
