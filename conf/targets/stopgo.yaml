# Stop-and-go visitors (beyond the paper, which says only "9 targets move randomly"): random
# targets that pause at the end of every leg for an exponential time of mean 800 steps (~26 s),
# as museum visitors stop at exhibits; with 0.1 m/s and 0.1 /s turns they pause ~72 % of the time.
defaults:
  - random
pause_prob: 1.0
pause_mean: 800      # steps
