# Unreliable links (beyond the paper): each message to each teammate is lost with probability 0.5;
# a later one that arrives carries the sender's whole table again.
defaults:
  - base_comm
name: lossy
loss: 0.5
