"""Mutation fuzzing of every registered log reader and of the bench CSV reader.

Plain seeded random mutations (``random.Random``; no hypothesis/atheris):
bit flips, interesting bytes, truncations, splices, duplicated and removed
records and lying length fields, applied to seeds from ``../shared/real_logs``,
``../shared/bench_csv`` and the simulated logs in ``sample_data/``. Every case
runs in a worker subprocess under a memory limit (``RLIMIT_AS``) and a time
limit; many cases share one worker to amortise the imports. ``python -m
tests.fuzz --cases N`` runs longer campaigns and minimises what it finds into
``tests/data/regressions/``.
"""
