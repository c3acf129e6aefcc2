# Local memory F (paper 1.2): each robot selects argmax p = f1 * f2 / t of its own table.
name: local
memory: local
preference_add: 0.1
preference_sub: 0.05
tie_break: nearest      # nearest grid centre, then lowest index | index
reselect_every: 25      # steps between selections while searching (also on arrival)
arrive_radius: null     # m; null = half a grid cell
