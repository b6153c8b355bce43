"""Benchmarks that print figures (never timed tests): ``python -m skelfix.bench.cost``."""
