"""Bounds of config settings, written once in the field's type and checked when a config is made.

A field typed `Annotated[float, Range(0, 1)]`, or one of the aliases below (`Seed`, `Count`,
`Fraction`, ...), holds its bounds in its type. A config's `__post_init__` calls `check(self)`,
so every way of making a config (the CLI, a preset, a sweep cell's YAML, `dataclasses.replace`,
a Python caller) is refused with the same one line. Every number field is checked, bounded or
not: an int field takes an integer, a float field a finite number (NaN and inf would train on
NaN losses).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import types
import typing
from dataclasses import dataclass
from typing import Annotated, Any

from hypcli.errors import HypError

MAX_SEED = 2**31 - 1
"""The largest seed: task seeds are stored as int32, and every RNG hypcli seeds takes it."""


@dataclass(frozen=True)
class Range:
    """lo <= x <= hi; an open end (`open_lo`, `open_hi`) excludes its bound; None is unbounded."""

    lo: float | None = None
    hi: float | None = None
    open_lo: bool = False
    open_hi: bool = False

    def holds(self, value: float) -> bool:
        if self.lo is not None and (value <= self.lo if self.open_lo else value < self.lo):
            return False
        return self.hi is None or (value < self.hi if self.open_hi else value <= self.hi)

    def text(self) -> str:
        """The range as a reader writes it: '>= 1', '> 0', 'in [0, 1]', 'in (0, 1)'."""
        if self.lo is not None and self.hi is not None:
            return (f"in {'(' if self.open_lo else '['}{_number(self.lo)}, "
                    f"{_number(self.hi)}{')' if self.open_hi else ']'}")
        if self.lo is not None:
            return f"{'>' if self.open_lo else '>='} {_number(self.lo)}"
        if self.hi is not None:
            return f"{'<' if self.open_hi else '<='} {_number(self.hi)}"
        return ""


Seed = Annotated[int, Range(0, MAX_SEED)]
"""A seed of an RNG (or a task's layout)."""
Count = Annotated[int, Range(1)]
"""A positive integer: steps, epochs, sizes, intervals."""
Natural = Annotated[int, Range(0)]
"""A non-negative integer."""
Fraction = Annotated[float, Range(0.0, 1.0)]
"""A probability or fraction in [0, 1]."""
NonNegative = Annotated[float, Range(0.0)]
"""A finite number >= 0: a weight, a bonus."""
Positive = Annotated[float, Range(0.0, open_lo=True)]
"""A finite number > 0: a learning rate."""


def _number(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else str(x)


@dataclass(frozen=True)
class NumberField:
    name: str
    kind: type  # int or float
    range: Range | None
    sequence: bool  # a list or tuple of such numbers


@functools.cache
def number_fields(cls: type) -> tuple[NumberField, ...]:
    """The int and float fields of dataclass `cls` (and lists of them), with their bounds."""
    hints = typing.get_type_hints(cls, include_extras=True)
    found = []
    for f in dataclasses.fields(cls):
        kind, sequence = _strip_optional(hints[f.name]), False
        if typing.get_origin(kind) in (list, tuple):
            kind, sequence = _strip_optional(typing.get_args(kind)[0]), True
        bound = None
        if typing.get_origin(kind) is Annotated:
            kind, *extras = typing.get_args(kind)
            bound = next((e for e in extras if isinstance(e, Range)), None)
        if kind in (int, float):
            found.append(NumberField(f.name, kind, bound, sequence))
    return tuple(found)


def bounds(cls: type, name: str) -> Range | None:
    """The bounds of field `name` of `cls`, if it has any."""
    return next((f.range for f in number_fields(cls) if f.name == name), None)


def _strip_optional(kind: Any) -> Any:
    """`X | None` -> X; a union of several kinds (`int | tuple[int, ...]`) stays as it is, no
    number field, for its config to check."""
    if typing.get_origin(kind) in (typing.Union, types.UnionType):
        kinds = [a for a in typing.get_args(kind) if a is not type(None)]
        if len(kinds) == 1:
            return kinds[0]
    return kind


def check(config: Any) -> None:
    """Refuse (HypError) the first number field of `config` that breaks its type or bounds.
    None passes: an optional field left out."""
    for f in number_fields(type(config)):
        value = getattr(config, f.name)
        if value is None:
            continue
        for item in (value if f.sequence and isinstance(value, (list, tuple)) else [value]):
            check_number(f.name, item, f.kind, f.range)


def check_number(name: str, value: Any, kind: type, bound: Range | None = None) -> None:
    """One setting: an integer (`kind` int) or a finite number (float), within `bound`."""
    if kind is int:
        ok = isinstance(value, numbers.Integral) and not isinstance(value, bool)
        what = "an integer"
    else:
        ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)
        what = "a finite number"
    if ok and (bound is None or bound.holds(value)):
        return
    if bound is not None and bound.text():
        what = f"{what} {bound.text()}"
    number = isinstance(value, numbers.Real) and not isinstance(value, bool)
    shown = float(value) if kind is float and number else value  # 7 from YAML reads as --x 7
    raise HypError(f"{name} must be {what}, not {shown!r}")


def one_of(name: str, value: Any, choices: tuple[str, ...]) -> None:
    """Refuse a setting that is not one of `choices`, naming them."""
    if value not in choices:
        raise HypError(f"unknown {name} {value!r} (known: {', '.join(choices)})")
