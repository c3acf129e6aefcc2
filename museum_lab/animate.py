"""`python -m museum_lab.animate`: the command line of museum_lab.report.animate."""

import sys

from museum_lab.report.animate import main

if __name__ == "__main__":
    sys.exit(main())
