# @package _global_
# Evaluate a policy (beyond the paper): the paper's controllers (pure, weighted and conditional
# fields, as policies: museum_lab/policies, the rules jobs' numbers bit for bit) and any policy of
# yours in the tracking world of Fig. 4 and the door world of Fig. 6 (conf/scenario/), all on the
# same seeds, so facing the same targets: the report pairs them episode by episode.
#
#   python -m museum_lab +experiment=evaluate -m                                       the controllers
#   python -m museum_lab +experiment=evaluate policy.impl=examples.my_policy:make -m   your policy
#   python -m museum_lab.figures --evaluate      the table, paired differences: outputs/figures/evaluate.md
#
# A policy.impl on the command line replaces the sweep of policy.impl below (Hydra's rule for a key
# given twice: the command line's value wins), so the second command runs your policy alone, in
# both scenarios; the table pairs it with the controllers' jobs of the first (run once: resume
# keeps them). Any number of policies can be evaluated so, each by its own command.
defaults:
  - /scenario: tracking
  - override /policy: conditional   # a single run without -m
name: evaluate
policy:
  name: ${.impl}   # a policy is named by its factory
hydra:
  sweeper:
    params:
      scenario: tracking,doors
      policy.impl: museum_lab.policies:pure,museum_lab.policies:weighted,museum_lab.policies:conditional
