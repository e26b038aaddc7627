"""Typed configuration: frozen dataclasses whose fields carry their help text, unit and range.

The CLI flags are derived from these fields, and every value (from the CLI or from Python)
is checked against the field's range when the dataclass is built.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from typing import Any, TypeVar

from harl_aim.errors import UsageError

T = TypeVar("T")

_OPS = {"gt": (">", lambda v, b: v > b), "ge": (">=", lambda v, b: v >= b),
        "lt": ("<", lambda v, b: v < b), "le": ("<=", lambda v, b: v <= b)}


def param(default: Any, help: str, unit: str = "", allowed: str = "",
          choices: tuple[str, ...] = (), **bounds: float) -> Any:
    """A config field: default, one-line help, unit, and bounds given as gt/ge/lt/le;
    `choices` are the only values a text field takes (`check_fields` enforces them);
    `allowed` says in words what a field without bounds or choices takes."""
    unknown = set(bounds) - set(_OPS)
    if unknown:
        raise TypeError(f"unknown bound(s) {sorted(unknown)}")
    return dataclasses.field(default=default, metadata={
        "help": help, "unit": unit, "allowed": allowed or ", ".join(choices),
        "choices": tuple(choices), **bounds})


def flag_spec(unit: str, allowed: str, default: Any) -> str:
    """The end of every flag's help: unit (or none), range and default, in one form that
    `harl-aim CMD --help` shows and a test checks."""
    shown = "none" if default is None or default == "" else default
    return f"({'unit ' + unit if unit else 'no unit'}; range {allowed}; default {shown})"


def _number(x: float) -> str:
    """A bound or value as written: an integer in full (`2147483648`, not `2.14748e+09`), any
    other number in its shortest form."""
    return str(x) if isinstance(x, int) else f"{x:g}"


def allowed_range(f: dataclasses.Field) -> str:
    """A field's range in words: its bounds, its `allowed` text, or its type."""
    meta = f.metadata
    lo = next((k for k in ("ge", "gt") if k in meta), None)
    hi = next((k for k in ("le", "lt") if k in meta), None)
    if lo and hi:
        return (f"{'[' if lo == 'ge' else '('}{_number(meta[lo])}, {_number(meta[hi])}"
                f"{']' if hi == 'le' else ')'}")
    if lo or hi:
        key = lo or hi
        return f"{_OPS[key][0]} {_number(meta[key])}"
    if meta.get("allowed"):
        return meta["allowed"]
    return {float: "any number", int: "any integer"}.get(type(f.default), "text")


def flag_name(name: str) -> str:
    return "--" + name.replace("_", "-")


class FieldError(UsageError):
    """A config field out of its range: the message names the field as a flag (`--margin`),
    or as the key of `--set` (`aim.margin`) once `under` gives the prefix."""

    def __init__(self, field: str, problem: str) -> None:
        self.field, self.problem = field, problem
        super().__init__(f"{flag_name(field)} {problem}")

    def under(self, prefix: str) -> UsageError:
        return UsageError(f"--set {prefix}.{self.field} {self.problem}")


def check_fields(cfg: object) -> None:
    """Raise FieldError naming the field, its allowed range and the value of the first bad one."""
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if isinstance(value, float) and not math.isfinite(value):
            raise FieldError(f.name, f"must be a finite number (got {value})")
        choices = f.metadata.get("choices")
        if choices and value not in choices:
            raise FieldError(f.name, f"must be one of {', '.join(choices)} (got {value!r})")
        for key, (_, ok) in _OPS.items():
            if key in f.metadata and value is not None and not ok(value, f.metadata[key]):
                unit = f" {f.metadata['unit']}" if f.metadata.get("unit") else ""
                allowed = allowed_range(f)
                word = "in " if allowed[0] in "[(" else ""
                raise FieldError(f.name, f"must be {word}{allowed}{unit} (got {_number(value)})")


def override(cfg: T, **changes: Any) -> T:
    """`dataclasses.replace` that names an unknown key instead of merging it silently."""
    known = {f.name for f in dataclasses.fields(cfg)}
    unknown = sorted(set(changes) - known)
    if unknown:
        raise UsageError(f"unknown setting(s) {unknown} for {type(cfg).__name__}; "
                         f"known: {sorted(known)}")
    return dataclasses.replace(cfg, **changes)


def parse_settings(items: list[str]) -> dict[str, dict[str, str]]:
    """`--set PREFIX.KEY=VALUE` items as {prefix: {key: text}}; the values are typed and checked
    by `typed_settings` against the config they belong to."""
    out: dict[str, dict[str, str]] = {}
    for item in items:
        name, sep, value = item.partition("=")
        prefix, dot, key = name.strip().partition(".")
        if not sep or not dot or not prefix or not key or not value.strip():
            raise UsageError(f"--set must be PREFIX.KEY=VALUE, e.g. aim.margin=0.4 (got {item!r})")
        out.setdefault(prefix, {})[key] = value.strip()
    return out


def typed_settings(cls: type[T], prefix: str, given: dict[str, str]) -> T:
    """`cls` with the `--set` values of `prefix` applied: an unknown key, a value of the wrong
    type or out of range is one line naming `prefix.key`."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    values: dict[str, Any] = {}
    for key, text in given.items():
        if key not in fields:
            raise UsageError(f"--set {prefix}.{key}: unknown setting; known: "
                             + ", ".join(f"{prefix}.{k}" for k in fields))
        kind = type(fields[key].default)
        try:
            values[key] = kind(text)
        except ValueError:
            raise UsageError(f"--set {prefix}.{key} must be {_KIND_NAMES.get(kind, kind.__name__)}"
                             f" (got {text!r})") from None
    try:
        return cls(**values)
    except FieldError as exc:
        raise exc.under(prefix) from None


_KIND_NAMES = {float: "a number", int: "an integer", str: "text"}


def add_arguments(parser: argparse.ArgumentParser, cls: type, only: list[str]) -> None:
    """Add one flag per named field of `cls`, typed from its default, its help ending in its
    unit, range and default (`flag_spec`)."""
    by_name = {f.name: f for f in dataclasses.fields(cls)}
    for name in only:
        f = by_name[name]
        kind = type(f.default)
        spec = flag_spec(f.metadata.get("unit", ""), allowed_range(f), f.default)
        parser.add_argument(flag_name(name), dest=name, type=kind, default=None,
                            metavar=kind.__name__.upper(),
                            help=f"{f.metadata['help']} {spec}".replace("%", "%%"))


def from_args(cls: type[T], ns: argparse.Namespace, base: T | None = None) -> T:
    """Build `cls` from the flags that were given; the rest keep `base`'s or the defaults."""
    given = {f.name: getattr(ns, f.name) for f in dataclasses.fields(cls)
             if getattr(ns, f.name, None) is not None}
    return override(base if base is not None else cls(), **given)

