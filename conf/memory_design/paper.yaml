# @package search_policy
# The paper's shared memory: one team goal, the argmax of G over every grid (docs/model.md).
# The other options are designs beyond the paper for the whole museum problem (Fig. 8).
