# Shared memory without intercommunication: "they still function" (paper 1.1) — each robot
# falls back to its own F. A variant is just data.
defaults:
  - shared
name: shared_nocomm
communication: false
