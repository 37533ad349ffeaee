"""The one parameter mechanism: every config is a frozen pydantic dataclass, validated once when built.

A config class is declared with :func:`config` and typed fields; the constraints live in the
types (:data:`Positive`, :data:`NonNegative`, :data:`Fraction`, ...), cross-field rules in a
``__post_init__`` that raises ``ValueError``. Building one with bad values raises pydantic's
``ValidationError`` (a ``ValueError``): an internal error. At the edges (YAML files, CLI options)
:func:`parse` builds the same class and turns the first error into a one-line
:class:`~specfuse.core.errors.InputError` naming the field and the value, which the CLI shows
with exit code 2. ``dataclasses.replace`` re-validates, so a changed copy is as safe as the original.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Annotated, Any, TypeVar

from pydantic import ConfigDict, Field, TypeAdapter, ValidationError
from pydantic.dataclasses import dataclass as _pydantic_dataclass

from specfuse.core.errors import InputError

__all__ = [
    "PositiveOrInf", "CONFIG_RULES", "Fraction", "NonNegative", "Positive", "PositiveInt", "NonNegativeInt", "Unit", "config",
    "describe_error", "parse", "to_dict",
]  # fmt: skip

CONFIG_RULES = ConfigDict(extra="forbid", allow_inf_nan=False, arbitrary_types_allowed=True)
"""What every config and scenario model shares: unknown fields and NaN/inf are errors."""

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Fraction = Annotated[float, Field(ge=0, le=1)]
Unit = Annotated[float, Field(gt=0, le=1)]
PositiveInt = Annotated[int, Field(gt=0)]
PositiveOrInf = Annotated[float, Field(gt=0, allow_inf_nan=True)]
"""A positive value, ``inf`` for none (a budget without limit, the noise of a channel not measured)."""
NonNegativeInt = Annotated[int, Field(ge=0)]

T = TypeVar("T")


def config(cls: type[T] | None = None, *, allow_inf: bool = False) -> Any:
    """Make ``cls`` a frozen, validated config dataclass (``allow_inf``: fields may be +-inf, e.g. budgets)."""
    rules = ConfigDict(**{**CONFIG_RULES, "allow_inf_nan": True}) if allow_inf else CONFIG_RULES

    def wrap(c: type[T]) -> type[T]:
        return _pydantic_dataclass(c, frozen=True, config=rules)

    return wrap if cls is None else wrap(cls)


def describe_error(exc: ValidationError) -> str:
    """The first error of a validation as ``field = value: message`` (one line), with a count of the rest."""
    errors = exc.errors()
    err = errors[0]
    loc = ".".join(str(p) for p in err["loc"] if not _is_union_tag(p))
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    if err["type"] in ("extra_forbidden", "unexpected_keyword_argument"):
        return f"unknown field {loc!r}{more}"
    if err["type"] in ("missing", "missing_argument"):
        return f"missing field {loc!r}{more}"
    message = err["msg"]
    if err["type"] == "value_error":  # a __post_init__ rule: its message already names the field
        return f"{message.removeprefix('Value error, ')}{more}"
    value = err.get("input")
    return f"{loc} = {value!r}: {message[:1].lower() + message[1:]}{more}"


def _is_union_tag(part: object) -> bool:
    """pydantic inserts a union member's type name into error locations; leave it out."""
    return isinstance(part, str) and ("[" in part or part in ("float", "int", "tuple", "none", "constrained-float"))


def parse(cls: type[T] | Callable[..., T], raw: Mapping[str, Any] | None = None, *, source: str, **values: Any) -> T:
    """Build the config ``cls`` from user input (a mapping and/or keywords); a bad value is one InputError line.

    ``source`` names where the input came from (a file, ``--option``), as the message's prefix.
    """
    merged = {**(raw or {}), **values}
    try:
        if dataclasses.is_dataclass(cls):
            return TypeAdapter(cls).validate_python(merged)
        return cls(**merged)
    except ValidationError as exc:
        raise InputError(f"{source}: {describe_error(exc)}") from None
    except ValueError as exc:
        raise InputError(f"{source}: {exc}") from None


def to_dict(value: Any) -> dict:
    """A config as plain JSON-ready data (nested configs as mappings, tuples as lists)."""
    return TypeAdapter(type(value)).dump_python(value, mode="json")
