"""`python -m museum_lab.pictures`: the command line of museum_lab.report.pictures."""

import sys

from museum_lab.report.pictures import main

if __name__ == "__main__":
    sys.exit(main())
