"""`python -m museum_lab.robustness`: the command line of museum_lab.report.robustness."""

import sys

from museum_lab.report.robustness import main

if __name__ == "__main__":
    sys.exit(main())
