"""Benchmarks that compare worldgen with its peers side by side (not timed tests).

Each module prints its table: ``python bench/<name>.py`` for the single-file ones,
``python -m bench.httpbench`` for the HTTP service (a package).
"""
