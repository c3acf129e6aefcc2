# @package _global_
# Fig. 5 (paper 3.3): P against the good range of the conditional weighted potential field.
defaults:
  - override /world: tracking
  - override /targets: random
  - override /search_policy: none
  - override /tracker: conditional
name: tracking_goodrange
episodes: 40
steps: 45000
hydra:
  sweeper:
    params:
      tracker.good_range: 0.30,0.35,0.40,0.45,0.50
