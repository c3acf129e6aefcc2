# As default, plus positions/modes/memory of the first episode every 50 steps (for animations).
defaults:
  - default
trajectory_every: 50
