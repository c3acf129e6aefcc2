"""`python -m museum_lab.aggregate`: the command line of museum_lab.report.aggregate (report/commands.py)."""

import sys

from museum_lab.report.commands import aggregate as main

if __name__ == "__main__":
    sys.exit(main())
