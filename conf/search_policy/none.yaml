# No memory: random-waypoint search (the paper's baseline).
name: none
memory: none
reselect_every: 0       # 0 = a new random waypoint only on arrival
