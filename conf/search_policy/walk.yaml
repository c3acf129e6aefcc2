# No memory, searching by a random walk like the targets' motion ("scattering around randomly and
# aimlessly", paper 1.1): a uniform heading changed at Poisson times (rate walk_turn_rate), walls
# reflect it. The alternative reading of the paper's no-memory baseline (none.yaml: random waypoint).
defaults:
  - none
name: walk
baseline: walk
walk_turn_rate: 0.1     # 1/s, as targets.turn_rate
