# Pure potential field: all attractions weighted 1 (paper 2.3, algorithm 1).
name: pure
weighting: none
reduction_ratio: 0.1
good_range: null
ro1: 0.1   # m
ro2: 0.3
ro3: 0.4
rr1: 0.2
rr2: 0.5
