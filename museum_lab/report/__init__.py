"""Stage 5, the report: aggregation of job directories, statistics, Fig. 3-5 tables and plots,
claims, pictures, animation and the tuning report. Reads jobs; never runs Hydra's app."""
