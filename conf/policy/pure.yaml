# The pure potential field as a policy (museum_lab/policies): the rules job of tracker=pure, bit
# for bit, when the observation lists every sensed target (env.max_targets null).
defaults:
  - base_policy
name: pure
impl: museum_lab.policies:pure
