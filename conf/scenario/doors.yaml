# @package _global_
# The door world of Fig. 6 (beyond the paper: search and tracking together): 4 robots, 8 targets
# through 8 doors, sensor 0.8 m, shared memory (G) choosing the search goals, preference 0.35 (the
# middle of Fig. 6's three levels), 50 episodes x 30000 steps.
defaults:
  - override /world: search
  - override /targets: doors
  - override /search_policy: shared
episodes: 50
steps: 30000
targets:
  preference: 0.35
