# @package search_policy
# "The matrix F is updated in each simulation step": only by robots in search mode.
update: searching
