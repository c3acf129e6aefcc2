# Searching scenario (paper 3.2): 8 targets enter and leave through the doors in world.doors,
# staying ~1500 steps and away ~1200 (uniform +-50 %); `preference` is the Fig. 3 knob.
defaults:
  - base_targets
kind: doors
count: 8
