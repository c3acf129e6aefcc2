# @package search_policy
# The memory rule as the toolkit reads it by default (docs/model.md, "Searching"): every robot
# updates F every step, a sensed target credits its own grid, every sighting credits, goals are
# re-selected every reselect_every steps. The other options change one of these readings each.
