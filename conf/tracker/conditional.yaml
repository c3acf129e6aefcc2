# Conditional weighted potential field (paper 2.3): weighted sum if a target is within good range, else follow the nearest.
name: conditional
weighting: farther
reduction_ratio: 0.1
good_range: 0.45   # m (Fig. 4 setting; Fig. 5 sweeps it)
ro1: 0.1   # m
ro2: 0.3
ro3: 0.4
rr1: 0.2
rr2: 0.5
