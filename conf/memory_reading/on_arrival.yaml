# @package search_policy
# "This selection is done when the robot needs to search": goals chosen only on entering search
# and on arrival (for every policy, the no-memory baselines' timeout included).
reselect_every: 0
