"""The parts of ``benchmarks/perf.py``, one module each, on the shared sizes and timer of ``common``."""
