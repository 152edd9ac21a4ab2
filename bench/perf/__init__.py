"""Pieces of the performance suite (bench/perf_suite.py): worker processes, traced nodes, analysis."""
