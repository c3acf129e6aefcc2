# @package search_policy
# Both: spread over the most promising grids that no tracking teammate observes.
goals: spread
occupied: avoid
