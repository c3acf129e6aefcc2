"""Stage 3, the engine: the numba kernel that compiles the model's rules into one allocation-free
call per episode (`kernel.run_episode`), its cache guard and plug-in variants."""
