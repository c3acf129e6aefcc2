# A uniform random drive in [-1, 1]^2 per robot and step (a floor any policy should beat),
# reproducible: each episode's draws come from (seed, episode index).
defaults:
  - base_policy
name: random
impl: museum_lab.policies:random
