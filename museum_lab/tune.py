"""`python -m museum_lab.tune`: the command line of museum_lab.report.tune."""

import sys

from museum_lab.report.tune import main

if __name__ == "__main__":
    sys.exit(main())
