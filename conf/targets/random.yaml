# Tracking scenario (paper 3.3): 9 targets move randomly within the museum.
kind: random
count: 9
speed: 0.1           # m/s, constant (calibrated, docs/model.md)
turn_rate: 0.1       # 1/s, Poisson heading changes (mean leg 3 m)
preference: 0.0      # no preferred area
