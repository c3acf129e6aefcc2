"""`python -m museum_lab.aggregate`: the command line of museum_lab.report.aggregate."""

import sys

from museum_lab.report.aggregate import main

if __name__ == "__main__":
    sys.exit(main())
