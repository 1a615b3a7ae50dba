"""Benchmarks: planners run many times on the same problems, fairly, and every run kept.

Two front ends share one run machinery (:mod:`mrcr_ompl.bench.runner`: a fresh
process per run, a wall-clock guard, a memory limit, a journal that makes a
rerun resume):

* :mod:`mrcr_ompl.bench.compare` (``mrcr compare``): coupled motion planners on
  motion queries, into OMPL benchmark logs and a Planner Arena database
  (:mod:`mrcr_ompl.bench.ompl_log`);
* :mod:`mrcr_ompl.bench.task_planners` (``mrcr bench``): task planners on scenes,
  into a SQLite database.

Importing this package imports nothing else, so the command line stays fast.
"""
