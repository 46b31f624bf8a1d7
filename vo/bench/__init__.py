"""Benchmarks: functions returning lists of JSON-able records; ``tools/bench.py`` prints them.

``harness`` (run options, timing, machine, configs), ``model`` (training step and its
stages), ``data`` (loaders against the model's consumption), ``streaming`` (per-frame cost
and memory of a long stream), ``metrics`` (metric timings beside evo), ``synthetic`` (the
data generator) and ``runner`` (the sections in order).
"""
