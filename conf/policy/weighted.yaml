# The weighted potential field (Eq. 2) as a policy: the rules job of tracker=weighted, bit for bit,
# when the observation lists every sensed target (env.max_targets null).
defaults:
  - base_policy
name: weighted
impl: museum_lab.policies:weighted
