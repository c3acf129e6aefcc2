"""`python -m museum_lab.pictures`: the command line of museum_lab.report.pictures."""

from museum_lab.exiting import end_process
from museum_lab.report.pictures import main

if __name__ == "__main__":
    end_process(main())
