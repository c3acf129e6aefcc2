"""`python -m museum_lab.robustness`: the command line of museum_lab.report.robustness (report/commands.py)."""

import sys

from museum_lab.report.commands import robustness as main

if __name__ == "__main__":
    sys.exit(main())
