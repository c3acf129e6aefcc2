"""`python -m museum_lab.pictures`: the command line of museum_lab.report.pictures."""

if __name__ == "__main__":  # imported here: its episodes' re-run imports this module again (as __mp_main__)
    from museum_lab.exiting import end_process
    from museum_lab.report.pictures import main

    end_process(main())
