# Range-limited sharing (beyond the paper): only teammates within 1.6 m of the sender, about a
# third of the 5 m museum, receive its table.
defaults:
  - base_comm
name: range
range: 1.6     # m
