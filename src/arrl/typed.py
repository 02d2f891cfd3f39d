"""Values from a file (JSON, TOML) checked against a dataclass's field types, before anything uses them.

A config file can say ``"kp": true``, ``"learning_rate": "fast"`` or ``"eval_every": NaN``; Python
would take the first as 1, fail deep inside a library on the second, and carry the third into every
log. :func:`conform` holds one value to a type hint (``float`` means a finite real number, never a
bool; ``int`` a whole number, never a bool; a ``tuple`` hint takes a JSON list of that shape), and
:func:`check_fields` holds a mapping to a dataclass: no unknown key, every given value of its
field's type. Each error is one line naming the field (``rl.learning_rate``, ``torque_limits[3]``).
Ranges are the dataclasses' own checks, run after these. :func:`field_docs` reads a dataclass's
field docstrings, from which the command line's help is made.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math
import textwrap
import types
import typing
from functools import lru_cache


def _describe(hint) -> str:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(a) for a in args)
    if hint is type(None):
        return "null"
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of ({_describe(args[0])})"
        return f"a list of {len(args)} ({', '.join(_describe(a) for a in args)})"
    return {bool: "true or false", int: "an integer", float: "a finite number", str: "a string",
            dict: "a table (JSON object)", list: "a list"}.get(origin or hint, getattr(hint, "__name__", str(hint)))


def conform(value, hint, name: str):
    """``value`` held to ``hint``: returned normalised (a list as a tuple, an integer as a float where
    the hint says float); ValueError ``"{name} must be ..., got ..."`` otherwise."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        for option in args:
            try:
                return conform(value, option, name)
            except ValueError:
                continue
        raise ValueError(f"{name} must be {_describe(hint)}, got {value!r}")
    if hint is typing.Any:
        return value
    ok = True
    if hint is type(None):
        ok = value is None
    elif hint is bool:
        ok = isinstance(value, bool)
    elif hint is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif hint is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        value = float(value) if ok else value
    elif hint is str:
        ok = isinstance(value, str)
    elif origin is tuple:
        if not isinstance(value, (list, tuple)):
            ok = False
        elif len(args) == 2 and args[1] is Ellipsis:
            return tuple(conform(v, args[0], f"{name}[{i}]") for i, v in enumerate(value))
        elif len(value) != len(args):
            raise ValueError(f"{name} must be {_describe(hint)}, got {len(value)} entries")
        else:
            return tuple(conform(v, a, f"{name}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    elif hint is dict or origin is dict:
        ok = isinstance(value, dict)
    elif hint is list or origin is list:
        ok = isinstance(value, list)
    elif dataclasses.is_dataclass(hint):
        ok = isinstance(value, (hint, dict))
    if not ok:
        raise ValueError(f"{name} must be {_describe(hint)}, got {value!r}")
    return value


@lru_cache(maxsize=None)
def field_types(cls) -> dict:
    """{field name: evaluated type hint} of a dataclass."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def check_fields(cls, values, where: str = "", skip: tuple[str, ...] = ()) -> dict:
    """``values`` (a mapping of some of ``cls``'s fields) with each held to its field's type, normalised.

    ``where`` prefixes every message (a file, a table: ``"sweep.toml: rl."``); ``skip``: fields left
    as they are (nested configs their own class checks). ValueError on a value that is no mapping,
    an unknown key or a value of the wrong type."""
    if not isinstance(values, dict):
        raise ValueError(f"{where.rstrip('.: ') or cls.__name__} must be a table (JSON object) of "
                         f"{cls.__name__} fields, got {values!r}")
    types_ = field_types(cls)
    unknown = sorted(map(str, set(values) - set(types_)))
    if unknown:
        raise ValueError(f"{where}{unknown[0]} is not a {cls.__name__} field"
                         + (f" (nor are {', '.join(unknown[1:])})" if len(unknown) > 1 else ""))
    return {name: value if name in skip else conform(value, types_[name], f"{where}{name}")
            for name, value in values.items()}


def conform_instance(obj, prefix: str = "", skip: tuple[str, ...] = ()) -> None:
    """Hold every field of a (possibly frozen) dataclass instance to its type, in place: for ``__post_init__``."""
    for name, hint in field_types(type(obj)).items():
        if name not in skip:
            object.__setattr__(obj, name, conform(getattr(obj, name), hint, f"{prefix}{name}"))


@lru_cache(maxsize=None)
def field_docs(cls) -> dict:
    """{field name: its docstring} of a dataclass written in the attribute-docstring style (a string
    literal right after the field), whitespace folded to single spaces; a field without one is absent."""
    body = ast.parse(textwrap.dedent(inspect.getsource(cls))).body[0].body
    docs = {}
    for field, after in zip(body, body[1:]):
        if (isinstance(field, ast.AnnAssign) and isinstance(field.target, ast.Name) and isinstance(after, ast.Expr)
                and isinstance(after.value, ast.Constant) and isinstance(after.value.value, str)):
            docs[field.target.id] = " ".join(after.value.value.split())
    return docs
