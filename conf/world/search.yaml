# Searching set-up (paper 3.2): 5.0 x 5.0 m museum, 4 robots, sensor range 0.8 m.
size: 5.0            # m
grid: 10             # 10 x 10 grids of 0.5 m
dt: 0.032            # s per step
robots: 4
sensor_range: 0.8    # m
robot_speed: 0.3     # m/s (calibrated, docs/model.md)
robot_radius: 0.035  # m (only for the close-encounter count)
doors:               # [x, y] m, two per wall (used by targets=doors)
  - [1.6666666666666667, 0.0]
  - [3.3333333333333335, 0.0]
  - [5.0, 1.6666666666666667]
  - [5.0, 3.3333333333333335]
  - [3.3333333333333335, 5.0]
  - [1.6666666666666667, 5.0]
  - [0.0, 3.3333333333333335]
  - [0.0, 1.6666666666666667]
obstacles: []        # [x, y, radius] m
robot_starts: []     # [x, y] m per robot; empty = uniform random
