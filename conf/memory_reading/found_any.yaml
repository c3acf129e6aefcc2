# @package search_policy
# "If target is found": any sensed target credits every grid the robot observes.
found: any
