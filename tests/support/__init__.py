"""Helpers shared by the tests and the benches, not installed with the package.

The tests import them as ``support.<module>`` (pytest puts ``tests/`` on ``sys.path``); the benches,
run from the repository root as ``.venv/bin/python -m bench.NAME``, import them as
``tests.support.<module>``. Modules of this package import each other relatively, so both names work.
"""
