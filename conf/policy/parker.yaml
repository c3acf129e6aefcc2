# Parker's weighting as a policy: the rules job of tracker=parker, bit for bit, when the
# observation lists every sensed target.
defaults:
  - base_policy
name: parker
impl: museum_lab.policies:parker
