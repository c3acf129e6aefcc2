# Searching set-up (paper 3.2): 5.0 x 5.0 m museum of 10 x 10 grids, 4 robots, sensor range 0.8 m,
# two doors per wall (WorldConfig's default doors, used by targets=doors).
defaults:
  - base_world
robots: 4
sensor_range: 0.8    # m
