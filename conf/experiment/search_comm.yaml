# @package _global_
# Fig. 7 (beyond the paper): shared memory over imperfect communication. The paper's robots "can
# share information through intercommunication. However, if intercommunication is not available,
# they still function" (1.1). The Fig. 3 door world at pf ~1 and ~4.3 (preference 0 and 0.7),
# sharing only within comm.range of the sender (0 m: nobody, which is local memory exactly; null:
# unlimited) and losing each message with probability comm.loss: where sharing stops paying.
defaults:
  - override /world: search
  - override /targets: doors
  - override /search_policy: shared
  - override /tracker: conditional
name: search_comm
metrics:
  headline: ss_new  # Fig. 7's y axis, as Fig. 3's
episodes: 50
steps: 30000
hydra:
  sweeper:
    params:
      comm.range: 0,0.8,1.6,3.2,null
      comm.loss: 0,0.5,0.9
      targets.preference: 0.0,0.7
