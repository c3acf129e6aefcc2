"""`python -m museum_lab [overrides] [-m]`, and the `museum-lab` console script."""

import sys


def main() -> None:
    try:
        if {"-m", "--multirun"} & set(sys.argv[1:]):
            # A sweep: its workers' fork server loads the kernel (~1.5 s) on the core this process's
            # imports and composing leave idle. The app stops it when no job will run.
            from museum_lab.jobs.forking import prestart

            prestart()
        from museum_lab.app import cli
        from museum_lab.exiting import end_process
    except ModuleNotFoundError as e:
        if (e.name or "").partition(".")[0] == "museum_lab":
            raise
        # A Python without the dependencies (not the project's .venv): what to do, not a traceback.
        print(f"museum_lab: {sys.executable} lacks the dependency {e.name!r}; run `make venv` and "
              f"`source .venv/bin/activate` (or use the make targets, which use .venv)", file=sys.stderr)
        raise SystemExit(2) from None
    end_process(cli())


if __name__ == "__main__":
    main()
