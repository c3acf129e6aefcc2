"""`python -m museum_lab.sweep +experiment=A +experiment=B ... [overrides]`: the command line of
museum_lab.app.sweeps_main (several sweeps on one pool of workers)."""

import sys

if __name__ == "__main__":  # the import here: each pool worker runs this module again (as __mp_main__)
    from museum_lab.app import sweeps_main
    from museum_lab.exiting import end_process

    end_process(sweeps_main(sys.argv[1:], exiting=True))
