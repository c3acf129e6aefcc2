# No memory: random-waypoint search (the paper's baseline).
# A new uniform random waypoint on arrival. Arrival within 0.5 m: wall repulsion holds a robot
# ~0.41 m from a corner goal, so half a cell would park it there forever. The 1000-step timeout
# (> the 736 steps needed to cross the diagonal at 0.3 m/s) frees goals inside obstacles.
defaults:
  - base_search_policy
name: none
memory: none
arrive_radius: 0.5      # m
reselect_every: 1000    # steps
