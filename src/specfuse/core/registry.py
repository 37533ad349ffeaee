"""A named catalogue of interchangeable parts (deck predictors, landing systems), filled by decorators.

``REGISTRY.register("name")`` on a factory adds it; ``REGISTRY.get(name)`` returns it or raises a
``KeyError`` whose message lists the known names, so a typo is one clear line wherever it is caught.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

__all__ = ["Registry", "UnknownNameError"]

F = TypeVar("F", bound=Callable)


class UnknownNameError(KeyError):
    """A name that is not in the registry; ``str()`` is the one-line message."""

    def __str__(self) -> str:
        return str(self.args[0])


class Registry(Generic[F]):
    """Factories by name, in the order they were registered."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._items: dict[str, F] = {}

    def register(self, name: str) -> Callable[[F], F]:
        """Decorator: add the factory under ``name`` (names are unique)."""

        def add(factory: F) -> F:
            if name in self._items:
                raise ValueError(f"{self.kind} {name!r} is registered twice")
            self._items[name] = factory
            return factory

        return add

    def get(self, name: str) -> F:
        """The factory registered as ``name``; :class:`UnknownNameError` listing the known names otherwise."""
        try:
            return self._items[name]
        except KeyError:
            raise UnknownNameError(f"unknown {self.kind} {name!r} (known: {', '.join(self._items)})") from None

    def names(self) -> tuple[str, ...]:
        return tuple(self._items)

    def __contains__(self, name: object) -> bool:
        return name in self._items

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)
