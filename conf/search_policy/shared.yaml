# Shared memory G (paper 1.3, Eq. 1): all searching robots go to the same argmax g grid.
name: shared
memory: shared
preference_add: 0.1
preference_sub: 0.05
tie_break: nearest      # nearest grid centre, then lowest index | index
reselect_every: 25      # steps between selections while searching (also on arrival)
arrive_radius: null     # m; null = half a grid cell
communication: true     # false = no intercommunication: falls back to each robot's F
