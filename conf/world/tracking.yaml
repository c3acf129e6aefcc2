# Tracking set-up (paper 3.3): 5.0 x 5.0 m museum of 10 x 10 grids, 3 robots, sensor radius 0.5 m.
# Everything else is the schema's default (museum_lab/config/schema.py: WorldConfig).
defaults:
  - base_world
robots: 3
sensor_range: 0.5    # m
