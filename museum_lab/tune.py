"""`python -m museum_lab.tune`: the command line of museum_lab.report.tune."""

from museum_lab.exiting import end_process
from museum_lab.report.tune import main

if __name__ == "__main__":
    end_process(main())
