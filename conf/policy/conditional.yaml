# The conditional weighted field (good range 0.45 m) as a policy: the rules job of
# tracker=conditional, bit for bit, when the observation lists every sensed target.
defaults:
  - base_policy
name: conditional
impl: museum_lab.policies:conditional
