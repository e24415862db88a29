"""Helpers shared by the tests and the benches, not installed with the package.

The tests import them as ``support.<module>`` (pytest puts ``tests/`` on ``sys.path``); a bench script
first puts ``tests/`` on ``sys.path`` itself.
"""
