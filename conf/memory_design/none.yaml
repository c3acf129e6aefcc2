# @package search_policy
# No memory (search_policy=none, random waypoint): the baseline the designs are measured against.
defaults:
  - /search_policy/none@_here_
