# Tracking scenario (paper 3.3): 9 targets move randomly within the museum (constant speed,
# Poisson heading changes, reflecting walls; speeds calibrated, docs/model.md).
defaults:
  - base_targets
kind: random
count: 9
