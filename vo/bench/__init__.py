"""Benchmarks: functions returning lists of JSON-able dicts; ``tools/bench.py`` prints them."""
