# Local memory F (paper 1.2): each robot selects argmax p = f1 * f2 / t of its own table.
# preference_add 0.1 / sub 0.05, re-selection every 25 steps: SearchPolicyConfig defaults.
defaults:
  - base_search_policy
name: local
memory: local
