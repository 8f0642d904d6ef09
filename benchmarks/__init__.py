"""The speed and equivalence benchmarks, run from the repository's root as
``python -m benchmarks.<name>`` (``python -m benchmarks.bench_buffers``); the figures are in
``docs/benchmarks.md``."""
