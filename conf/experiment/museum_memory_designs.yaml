# @package _global_
# Fig. 8 (beyond the paper): designs of the shared memory for the whole museum problem, where the
# paper's G lowers P below no memory (Fig. 6). The door world of Fig. 6 with each tracker at three
# preference levels, shared memory under each design of conf/memory_design/ (none: the no-memory
# baseline; paper: the paper's rule; none_unwatched: the baseline of the designs that end a search
# only on an unwatched target), 50 x 30000. none and paper are Fig. 6's own jobs.
defaults:
  - override /world: search
  - override /targets: doors
  - override /search_policy: shared
  - override /tracker: conditional
name: museum_memory_designs
episodes: 50
steps: 30000
hydra:
  sweeper:
    params:
      memory_design: none,paper,searchers,avoid,spread,spread_avoid,none_unwatched,unwatched,spread_avoid_unwatched
      tracker: pure,weighted,conditional
      targets.preference: 0.0,0.35,0.7
