# @package _global_
# Robustness map, search (beyond the paper): claims 1 and 2 under each reading of what the paper
# leaves unstated. The Fig. 3 set-up (door world, 4 robots, sensor 0.8 m, 50 x 30000) swept over
# Fig. 1a's tail (tracker.edge_pull: 0 = Parker's taper to the sensor edge, 1 = held) and the
# no-memory baseline (none = random waypoint, walk = random walk), against local and shared memory
# at four preference levels. Map: `python -m museum_lab.robustness` (or `make robustness`).
defaults:
  - override /world: search
  - override /targets: doors
  - override /search_policy: none
  - override /tracker: conditional
name: robustness_search
episodes: 50
steps: 30000
hydra:
  sweeper:
    params:
      tracker.edge_pull: 0,1
      search_policy: none,walk,local,shared
      targets.preference: 0.0,0.2,0.5,0.7
