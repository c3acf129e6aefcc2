"""Stage 5, the report: reads job directories, never runs Hydra's app.

aggregate (job directories -> job and episode tables), select (the jobs a figure uses), stats
(intervals, paired by episode seed), tables, plots and claims (Fig. 3-6 and claims.md, driven by
figures), verdicts (the claims' rules), robustness (the claims under each interpretation), paper
(its reference numbers and variant order), trajectory (an episode's frames), animate and pictures
(drawing them), tune (the good-range search)."""
