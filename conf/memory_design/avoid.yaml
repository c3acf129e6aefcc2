# @package search_policy
# A grid a tracking teammate observes is occupied, not promising: never the team's goal.
occupied: avoid
