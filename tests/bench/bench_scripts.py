"""Loading a bench/ script as a module, for the tests of its parts (not a test module)."""

import importlib


def load(name: str):
    """bench/NAME.py as module NAME: bench/ is on pytest's pythonpath, as a script's own folder is."""
    return importlib.import_module(name)
