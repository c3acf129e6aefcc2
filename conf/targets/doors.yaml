# Searching scenario (paper 3.2): 8 targets enter and leave through the doors in world.doors.
kind: doors
count: 8
speed: 0.1                 # m/s (same as targets=random)
turn_rate: 0.1             # 1/s, Poisson heading changes of non-preferred legs
preference: 0.0            # P(a leg heads to a waypoint in the preferred area); the Fig. 3 knob
preferred_area: [5, 7, 5, 7]  # rows 5-7 x cols 5-7 = the 9 grids centred on grid66
stay_mean: 1500            # steps inside, then walk to a door
absence_mean: 1200         # steps outside, then re-enter
time_distribution: uniform # fixed | uniform | exponential
time_spread: 0.5           # uniform: mean * U[0.5, 1.5]
