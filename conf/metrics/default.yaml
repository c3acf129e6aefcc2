# What each job records (all metrics are computed in the kernel; see schema.METRIC_NAMES).
headline: P             # printed per job
record: [P, A, inside_mean, per_robot_mean, track_fraction, min_robot_dist, close_steps,
         ss_mean, n_searches, n_censored, censored_steps_mean, pf]
ci_level: 0.95
trajectory_every: 0     # record positions every k steps (0 = off)
