# Parker's A-CMOMMT weighting: reduced whenever another robot senses the target (extra baseline).
defaults:
  - base_tracker
name: parker
weighting: nearby
good_range: null
