"""`python -m museum_lab.reproduce [--episodes N] [--steps N] [--force] [--no-pictures]
[--equivalence-margin F] [--verbose]`: what `make figures` runs. The sweeps of every experiment a
figure is made from, on one pool (resuming), then the figures, in one process. That is `python -m
museum_lab.sweep +experiment=... [episodes=N steps=N]` followed by `python -m museum_lab.figures
[--episodes N --steps N]`, the same files, but one interpreter start instead of two, and the
figures' libraries are imported while the workers run instead of after them. The outputs root is
$MUSEUM_LAB_OUTPUTS or <repo>/outputs, as for both."""

from __future__ import annotations

import argparse
from typing import Optional, Sequence


def main(argv: Optional[Sequence[str]] = None, exiting: bool = False) -> int:
    """The command line (`exiting`: its own process, see `app.guarded`)."""
    # Imported here: every pool worker runs this module again (as multiprocessing's __mp_main__)
    from museum_lab.app import guarded, sweeps_main
    from museum_lab.jobs.forking import stop_server
    from museum_lab.report import commands

    ap = argparse.ArgumentParser(prog="python -m museum_lab.reproduce", description=__doc__.split("\n\n")[0])
    commands.scale_options(ap, "run and draw")
    ap.add_argument("--force", action="store_true", help="recompute every job, replacing the results of another "
                    "config in its folder (say, after an edit of a conf/ default): force=true for each sweep")
    ap.add_argument("--no-pictures", action="store_true", help="skip the animation and memory pictures")
    commands.margin_option(ap)
    commands.verbose_option(ap)
    args = ap.parse_args(argv)
    given = commands.scale(ap, args)
    figure_args = ["--equivalence-margin", str(commands.margin(ap, args))]  # refused before the sweeps run
    overrides = [f"{key}={value}" for key, value in given.items()] + ["force=true"] * args.force
    figure_args += [arg for key, value in given.items() for arg in (f"--{key}", str(value))]
    try:
        code = sweeps_main([*(f"+experiment={e}" for e in commands.FIGURE_EXPERIMENTS), *overrides],
                           meanwhile=commands.load_figure_libraries, exiting=exiting,
                           keep_server=not args.no_pictures,  # the pictures re-run episodes there
                           taken="pass --force to replace them (make figures FORCE=1)")
        if code:
            return code
        # Ctrl-C or an error while drawing: one line, as during the sweeps (the figures stay as they were)
        flags = [flag for flag, given in (("--no-pictures", args.no_pictures), ("--verbose", args.verbose)) if given]
        return guarded(lambda: commands.figures([*figure_args, *flags]), exiting)
    finally:
        stop_server()  # the one the sweeps kept, or started early


if __name__ == "__main__":
    # As `python -m museum_lab ... -m` does: the workers' fork server loads the kernel on the core
    # this process's imports leave idle (`main` stops it at its end).
    from museum_lab.jobs.forking import prestart

    prestart()
    from museum_lab.exiting import end_process

    end_process(main(exiting=True))
