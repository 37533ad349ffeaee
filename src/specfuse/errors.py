"""Errors that reach the user as one clear line (the CLI turns them into exit code 2)."""

import math


class InputError(ValueError):
    """A user-supplied value (scenario file, CLI option, log file) is wrong.

    The message names what was wrong and the offending value, on one line.
    """


def require_positive_fields(config: object, what: str) -> None:
    """Raise :class:`InputError` naming the first field of a (data)class instance that is not finite and > 0."""
    for name, value in vars(config).items():
        if not (math.isfinite(value) and value > 0):
            raise InputError(f"{what}: {name}={value!r} is invalid; it must be finite and > 0")
