# The paper's intercommunication (1.1, "robots can share information"): every message arrives at
# once, whatever the distance. Shared memory then reads G over every robot's current F (Eq. 1).
defaults:
  - base_comm
name: perfect
