"""`python -m museum_lab [overrides] [-m]`"""

import sys

if __name__ == "__main__":
    if {"-m", "--multirun"} & set(sys.argv[1:]):
        # A sweep: its workers' fork server loads the kernel (~1.5 s) on the core this process's
        # imports and composing leave idle. The app stops it when no job will run.
        from museum_lab.jobs.forking import prestart

        prestart()
    from museum_lab.app import cli
    from museum_lab.exiting import end_process

    end_process(cli())
