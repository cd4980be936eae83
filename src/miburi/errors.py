"""User-facing errors.

Anything a user can cause (a missing file, a bad flag, a corrupt dataset) raises
:class:`MiburiError` with a one-line message naming the file or value; the CLI prints it and
exits with status 2 instead of showing a traceback from deep inside.
"""


class MiburiError(Exception):
    """An error caused by input, reported to the user as one line."""

    exit_code = 2


class DataError(MiburiError, ValueError):
    """A file or dataset that cannot be read as what it claims to be."""
