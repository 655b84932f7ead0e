"""Benchmark harness of issue 4 (not part of the installed package): see benchmarks/README.md."""
