"""`python -m museum_lab.figures`: the command line of museum_lab.report.figures (report/commands.py)."""

from museum_lab.exiting import end_process
from museum_lab.report.commands import figures as main

if __name__ == "__main__":
    end_process(main())
