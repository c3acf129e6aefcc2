"""`python -m museum_lab.figures`: the command line of museum_lab.report.figures."""

import sys

from museum_lab.report.figures import main

if __name__ == "__main__":
    sys.exit(main())
