# @package _global_
# Fig. 4 (paper 3.3): P under the pure, weighted and conditional weighted potential fields, plus
# Parker's weighting as an extra baseline. 9 targets, 3 robots, sensor 0.5 m, 45000 steps x 40.
defaults:
  - override /world: tracking
  - override /targets: random
  - override /search_policy: none
  - override /tracker: conditional   # good range 0.45 m
name: tracking_algorithms
episodes: 40
steps: 45000
hydra:
  sweeper:
    params:
      tracker: pure,weighted,conditional,parker
