"""`python -m museum_lab.figures`: the command line of museum_lab.report.figures (report/commands.py)."""

import sys

from museum_lab.report.commands import figures as main

if __name__ == "__main__":
    sys.exit(main())
