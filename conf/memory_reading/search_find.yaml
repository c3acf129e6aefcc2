# @package search_policy
# Only a search's own find credits F; every other sighting (tracking) counts as no target found.
credit: search_find
