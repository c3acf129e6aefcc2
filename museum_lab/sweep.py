"""`python -m museum_lab.sweep +experiment=A +experiment=B ... [overrides]`: the command line of
museum_lab.app.sweeps_main (several sweeps on one pool of workers)."""

import sys

from museum_lab.app import sweeps_main

if __name__ == "__main__":
    sys.exit(sweeps_main(sys.argv[1:], exiting=True))
