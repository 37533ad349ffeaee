"""Errors that reach the user as one clear line (the CLI turns them into exit code 2)."""

import math


class InputError(ValueError):
    """A user-supplied value (scenario file, CLI option, log file) is wrong.

    The message names what was wrong and the offending value, on one line.
    """


def require_positive_fields(config: object, what: str, names: tuple[str, ...] | None = None) -> None:
    """Raise :class:`InputError` naming the first field of a (data)class instance that is not finite and > 0.

    ``names`` limits the check to those fields (default: all of them).
    """
    for name in vars(config) if names is None else names:
        value = getattr(config, name)
        if not (math.isfinite(value) and value > 0):
            raise InputError(f"{what}: {name}={value!r} is invalid; it must be finite and > 0")
