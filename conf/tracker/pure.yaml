# Pure potential field: all attractions weighted 1 (paper 2.3, algorithm 1).
defaults:
  - base_tracker
name: pure
weighting: none
good_range: null
