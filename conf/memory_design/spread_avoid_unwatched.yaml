# @package search_policy
# spread_avoid, and a search ends only on a target no tracking robot senses.
goals: spread
occupied: avoid
ends_on: unwatched
