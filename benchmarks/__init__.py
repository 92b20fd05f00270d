"""The benchmark scripts, run as modules from the repository root (``python -m benchmarks.timings.workbench``).

Four kinds, one sub-package each, and one shared helper module:

* ``benchmarks.common``: writing a record (``benchmarks/results/<name>.json`` with the machine, the command and the
  date), reading a training log, timing a resumable training run, the Ravens tasks' names;
* ``benchmarks.timings``: speed and memory on a named machine (workbench, learner, precision, memory, scaling,
  compute);
* ``benchmarks.diagnostics``: tools that look into runs and evaluations (learning curves, where picks land, what
  the Table V cells' policies did, Ravens layouts drawn again, behaviour equivalence across commits);
* ``benchmarks.experiments``: the runs behind the results (the paper's Tables I-III and Fig. 4, Table V, the
  learning check, the oracles);
* ``benchmarks.reporting``: ``docs/results.md`` and its plots, generated from the records.

Imports run one way: reporting -> experiments -> diagnostics -> common, and timings -> common.
"""
