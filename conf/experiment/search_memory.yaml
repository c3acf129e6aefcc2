# @package _global_
# Fig. 3 (paper 3.2): search steps of no / local (F) / shared (G) memory against the preference
# level. 8 targets through 8 doors, 4 robots, sensor 0.8 m, 30000 steps x 50 episodes.
# preference is the knob; the measured pf (x axis of Fig. 3) spans about 1 to well above 3.
defaults:
  - override /world: search
  - override /targets: doors
  - override /search_policy: none
  - override /tracker: conditional
name: search_memory
metrics:
  headline: ss_new  # Fig. 3's y axis, printed per job
episodes: 50
steps: 30000
hydra:
  sweeper:
    params:
      search_policy: none,local,shared
      targets.preference: 0.0,0.1,0.2,0.35,0.5,0.7
