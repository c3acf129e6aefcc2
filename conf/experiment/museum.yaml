# @package _global_
# Fig. 6 (beyond the paper, which tests search and tracking apart, 3.1): the whole museum problem.
# The Fig. 3 door world (4 robots, 8 targets through 8 doors, sensor 0.8 m, 50 x 30000) with each
# search policy and each tracker together, at three preference levels: P, ss_new and the drift
# losses per combination.
defaults:
  - override /world: search
  - override /targets: doors
  - override /search_policy: none
  - override /tracker: conditional
name: museum
episodes: 50
steps: 30000
hydra:
  sweeper:
    params:
      search_policy: none,local,shared
      tracker: pure,weighted,conditional
      targets.preference: 0.0,0.35,0.7
