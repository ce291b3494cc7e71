"""
The parts of ``benchmarks/perf.py``: run sizes and machine info (``settings``), training, replay buffer and
evaluation throughput (``training``, ``buffers``, ``evaluation``), the project's speed targets as a table
(``targets``) and the markdown report (``report``).
"""
