# @package search_policy
# G built only from searching robots' observations: a tracking robot's sightings, where its
# teammates would then crowd in, never make a grid promising.
update: searching
