"""One definition per setting: a stage's config dataclass holds each setting's type, default
and help, and the CLI and the YAML presets are built from it.

A field's help is its docstring, the string literal written right under the field (as in
CleanRL's `Args`). `option` turns a field into a typer option with that help and default;
`build` turns a mapping (a YAML preset, a stored config) into the dataclass, refusing unknown
keys and values of the wrong type with one line.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import math
import textwrap
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import typer

from hypcli.errors import HypError

T = TypeVar("T")


@functools.cache
def field_docs(cls: type) -> dict[str, str]:
    """Each field's docstring, cleaned, for `cls` and the dataclasses it derives from."""
    docs: dict[str, str] = {}
    for klass in reversed([k for k in cls.__mro__ if dataclasses.is_dataclass(k)]):
        body = ast.parse(textwrap.dedent(inspect.getsource(klass))).body[0].body
        for node, after in zip(body, body[1:]):
            if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and \
                    isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant) and \
                    isinstance(after.value.value, str):
                docs[node.target.id] = inspect.cleandoc(after.value.value)
    return docs


def help_text(cls: type, name: str) -> str:
    """The help of field `name`: the first paragraph of its docstring on one line (the rest of
    the docstring is for readers of the code)."""
    doc = field_docs(cls).get(name)
    if not doc:
        raise TypeError(f"{cls.__name__}.{name} has no docstring to serve as its help")
    return " ".join(doc.split("\n\n")[0].split())


def default(cls: type, name: str) -> Any:
    """Field `name`'s default; `...` (typer's "required") where it has none."""
    field = cls.__dataclass_fields__[name]
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return ...


@functools.cache
def type_hints(cls: type) -> dict[str, Any]:
    """`typing.get_type_hints(cls)`, resolved once per class (a sweep's plan asks for every
    cell); callers only read it."""
    return typing.get_type_hints(cls)


def field_type(cls: type, name: str) -> Any:
    """Field `name`'s annotation, resolved, with `X | None` reduced to X."""
    kind = type_hints(cls)[name]
    if _is_union(kind):
        kind = next(a for a in typing.get_args(kind) if a is not type(None))
    return kind


class FiniteFloat:
    """Parser of a float option that refuses nan and inf (they would train on NaN losses) and,
    with bounds, values outside [lo, hi]."""

    def __init__(self, lo: float | None = None, hi: float | None = None) -> None:
        self.lo, self.hi = lo, hi

    def __call__(self, text: Any) -> float:
        try:
            number = float(text)
        except (TypeError, ValueError):
            raise typer.BadParameter(f"{text!r} is not a number") from None
        if not math.isfinite(number):
            raise typer.BadParameter(f"{text} is not a finite number")
        if (self.lo is not None and number < self.lo) or (self.hi is not None and number > self.hi):
            raise typer.BadParameter(f"{text} is not in the range {self.lo}<=x<={self.hi}")
        return number


@dataclass(frozen=True)
class Setting:
    """Which config field a CLI option stands for; `omitted` says what leaving it out means
    where that is not the field's default (the CLI default is then None)."""

    config: type
    name: str
    omitted: str | None = None


def option(config: type, name: str, *decls: str, lo: float | None = None, hi: float | None = None,
           omitted: str | None = None) -> Any:
    """A typer option for field `name` of `config`: its docstring as help, its default as the
    default. Bounds [lo, hi] (int fields: typer's min/max; float fields: FiniteFloat) are for
    configs that do not check their own (`hypcli.validation`); a checked config refuses a bad
    value with the same line from the CLI as from a spec.

    With `omitted`, the option defaults to None and its help ends "(default: OMITTED)": for
    settings whose value, when not given, comes from elsewhere (a preset, a resumed run).
    A sequence default is shown as its comma-separated text, as the CLI reads it.
    """
    kind = field_type(config, name)
    bounds: dict[str, Any] = {}
    if kind is float and (lo is not None or hi is not None):
        bounds["parser"] = FiniteFloat(lo, hi)
    elif lo is not None or hi is not None:
        bounds.update(min=lo, max=hi)
    text = help_text(config, name)
    if omitted is None:
        value = default(config, name)
        if isinstance(value, (list, tuple)):
            value = ",".join(str(v) for v in value)
    else:
        value, text = None, f"{text} (default: {omitted})"
    info = typer.Option(value, *decls, help=text, **bounds)
    info.setting = Setting(config, name, omitted)
    return info


def given(config: type, **values: Any) -> dict[str, Any]:
    """The values that were given (not None), checked to be fields of `config`."""
    names = {f.name for f in dataclasses.fields(config)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise TypeError(f"{config.__name__} has no field {', '.join(unknown)}")
    return {k: v for k, v in values.items() if v is not None}


def build(config: type[T], values: Any, what: str, allowed: tuple[str, ...] | None = None,
          **fixed: Any) -> T:
    """`config` from a mapping (a YAML preset, a stored config), every value checked against its
    field's type; nested dataclasses come from nested mappings. Unknown keys (or, with
    `allowed`, keys outside it) and ill-typed values raise a one-line HypError naming `what`.
    `fixed` values are set as given, unchecked."""
    if not isinstance(values, Mapping):
        raise HypError(f"{what}: expected a mapping of settings")
    known = allowed or tuple(f.name for f in dataclasses.fields(config) if f.name not in fixed)
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise HypError(f"{what}: unknown keys {', '.join(map(str, unknown))} (known: {', '.join(known)})")
    hints = type_hints(config)
    checked = {k: _typed(hints[k], v, f"{what}: {k}") for k, v in values.items()}
    return config(**checked, **fixed)


def _is_union(kind: Any) -> bool:
    return typing.get_origin(kind) in (typing.Union, types.UnionType)


def _typed(kind: Any, value: Any, what: str) -> Any:
    """`value` as type `kind` (an int for a float, a list for a tuple, a str for a Path), or a
    HypError saying what `what` must be."""
    if _is_union(kind):
        options = typing.get_args(kind)
        if value is None and type(None) in options:
            return None
        kind = next(a for a in options if a is not type(None))
    origin = typing.get_origin(kind)
    if dataclasses.is_dataclass(kind):
        return build(kind, value, what)
    if origin in (tuple, list) and isinstance(value, (list, tuple)):
        item = typing.get_args(kind)[0]
        return origin(_typed(item, v, what) for v in value)
    if kind is float and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if kind is Path and isinstance(value, (str, Path)):
        return Path(value)
    if kind in (int, str, bool) and isinstance(value, kind) and \
            (kind is bool or not isinstance(value, bool)):
        return value
    raise HypError(f"{what} must be {'a list' if origin else _NAMES.get(kind, kind)}, not {value!r}")


_NAMES = {int: "an integer", float: "a number", str: "a string", bool: "true or false", Path: "a path"}
