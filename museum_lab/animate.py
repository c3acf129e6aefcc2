"""`python -m museum_lab.animate`: the command line of museum_lab.report.animate."""

from museum_lab.exiting import end_process
from museum_lab.report.animate import main

if __name__ == "__main__":
    end_process(main())
