"""The developer benchmark, `python -m museum_lab.bench [--json] [--quick] [--full] [--no-compile]`
(also `make bench`), one module per section:

- `kernel`: the kernel against the plain-Python reference per tracker and search policy, and its
  scaling over swarm sizes (median ns/step over repeats of one episode);
- `compile`: cold compile into a fresh cache, and import + cache load, each in a new interpreter;
- `reproduction` (`--full`): `make figures` at paper scale and one sweep, with the CPU account of
  every process they start;
- `peers`: the anchors of the environment benchmark, the env-steps/s of VMAS (on the museum of
  `vmas_museum`) and of MPE2's simple_spread, from the optional extra `peers`;
- `goals`: the goals each result is judged against; `table`: the printed table;
- `__main__`: the command line, every section measured in one process and one run.

No timing is asserted anywhere: speed is judged from this table (docs/performance.md).
"""
