# @package _global_
# Robustness map, search (beyond the paper): claims 1 and 2 under each reading of the memory rule
# (conf/memory_reading/), one changed at a time from robustness_search's default row (held edge
# pull), against the random-waypoint and random-walk baselines at its four preference levels. A
# sweep of its own, not robustness_search's grid, so each reading runs once and not per edge pull.
# found/update/credit leave the baselines as they are (no memory); on_arrival changes them too.
defaults:
  - override /world: search
  - override /targets: doors
  - override /search_policy: none
  - override /tracker: conditional
name: robustness_readings
episodes: 50
steps: 30000
hydra:
  sweeper:
    params:
      memory_reading: found_any,update_searching,search_find,on_arrival
      search_policy: none,walk,local,shared
      targets.preference: 0.0,0.2,0.5,0.7
