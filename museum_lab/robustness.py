"""`python -m museum_lab.robustness`: the command line of museum_lab.report.robustness (report/commands.py)."""

from museum_lab.exiting import end_process
from museum_lab.report.commands import robustness as main

if __name__ == "__main__":
    end_process(main())
