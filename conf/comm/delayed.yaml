# Slow links (beyond the paper): a message arrives 25 steps (0.8 s) after it is sent, so a
# teammate's table is that old and a due robot's call to re-select reaches the others late.
defaults:
  - base_comm
name: delayed
delay: 25      # steps
