# @package search_policy
# Searchers spread over the most promising grids: each takes the best grid no other searcher took.
goals: spread
