# No memory: random-waypoint search (the paper's baseline).
name: none
memory: none
reselect_every: 25      # steps; a new random waypoint also on arrival
