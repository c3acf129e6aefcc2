# Who drives the robots: their configured rules (tracker, search_policy), in the episode kernel.
# Every other option names a policy over the robots' observations (museum_lab/policies/__init__.py:
# the protocol); `policy.impl=module:factory` names your own.
defaults:
  - base_policy
name: rules
impl: null
