"""`python -m museum_lab.aggregate`: the command line of museum_lab.report.aggregate (report/commands.py)."""

from museum_lab.exiting import end_process
from museum_lab.report.commands import aggregate as main

if __name__ == "__main__":
    end_process(main())
