"""Errors that reach the user as one clear line (the CLI turns them into exit code 2)."""

__all__ = ["InputError"]


class InputError(ValueError):
    """A user-supplied value (scenario file, CLI option, log file) is wrong.

    The message names what was wrong and the offending value, on one line.
    """
