# @package search_policy
# A search ends only on a target no tracking robot senses; a searcher passes by the others.
ends_on: unwatched
