"""Benchmarks: ``python -m bench.rollout``, ``bench.plan``, ``bench.quality``, ``bench.compare``.

Each prints markdown tables (the measured ones are in docs/benchmarks.md). Benchmark-only
dependencies (PySwarms) are the ``bench`` extra: ``pip install -e .[bench]``; pycma is a
runtime dependency (the optimizer ``cma``).
"""
