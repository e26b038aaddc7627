"""Registries by name: a dict of classes that a class decorator fills, so users add their own
controllers or learned methods without editing ours."""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

C = TypeVar("C", bound=type)


def register(table: dict[str, C], name: str, kind: str, attribute: str) -> Callable[[C], C]:
    """A class decorator that adds the class to `table` as `name` and sets its `attribute` to
    `name`; a name registered twice is an error naming the `kind` of thing."""

    def add(cls: C) -> C:
        if name in table:
            raise ValueError(f"{kind} {name!r} is already registered")
        setattr(cls, attribute, name)
        table[name] = cls
        return cls

    return add
