# @package _global_
# The tracking world of Fig. 4 (paper 3.3): 3 robots, 9 targets moving randomly, sensor 0.5 m, no
# memory, 40 episodes x 45000 steps. A scenario sets a whole setting at once, so an experiment can
# sweep settings (conf/experiment/evaluate.yaml: scenario=tracking,doors).
defaults:
  - override /world: tracking
  - override /targets: random
  - override /search_policy: none
episodes: 40
steps: 45000
