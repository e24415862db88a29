"""Benchmarks and code figures; each runs from the repository root as ``.venv/bin/python -m bench.NAME`` (see its docstring)."""
