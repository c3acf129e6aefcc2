# @package search_policy
# No memory, and a search ends only on a target no tracking robot senses: the baseline of the
# unwatched designs (the same switch rule without memory).
defaults:
  - /search_policy/none@_here_
ends_on: unwatched
