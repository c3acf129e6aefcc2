# @package _global_
# Robustness map, tracking (beyond the paper): claims 3 and 4 under each reading of "9 targets move
# randomly". The Fig. 4/5 set-up (3 robots, 9 targets, sensor 0.5 m, 40 x 45000) swept over target
# clustering (targets.preference: legs toward the preferred area), motion (random = always moving,
# stopgo = pausing at leg ends) and robot kinematics (holonomic, differential drive), for the pure,
# weighted and conditional fields, the conditional one at the five good ranges of Fig. 5 (0.45 m is
# `conditional` itself; the others are conf/tracker/conditional_0XX.yaml, so pure and weighted,
# which ignore the good range, run once per setting).
defaults:
  - override /world: tracking
  - override /targets: random
  - override /search_policy: none
  - override /tracker: conditional
name: robustness_tracking
episodes: 40
steps: 45000
hydra:
  sweeper:
    params:
      targets.preference: 0.0,0.1,0.2,0.3
      targets: random,stopgo
      world.kinematics: holonomic,differential
      tracker: pure,weighted,conditional_030,conditional_035,conditional_040,conditional,conditional_050
