# Shared memory G (paper 1.3, Eq. 1): all searching robots go to the same argmax g grid.
defaults:
  - base_search_policy
name: shared
memory: shared
