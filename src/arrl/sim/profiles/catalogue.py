"""The profiles file (``arrl/sim/profiles.toml``): its parsing and checks, and the names that
resolve to a :class:`~arrl.sim.profiles.profile.Profile`."""

from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from arrl.sim.profiles.axes import NOMINAL, Range
from arrl.sim.profiles.profile import AXES, Profile

DEFAULT_FILE = Path(__file__).parents[1] / "profiles.toml"


@dataclass(frozen=True)
class _TemplateAxis:
    range: Range
    scaled: tuple[bool, bool]
    about: float

    def at(self, R: float) -> Range:
        def scale(bounds, on):
            return tuple(self.about + R * (b - self.about) if on else b for b in bounds)
        return Range(scale(self.range.low, self.scaled[0]), scale(self.range.high, self.scaled[1]))


@dataclass(frozen=True)
class _Catalogue:
    path: Path
    fixed: dict[str, Profile]
    templates: dict[str, dict[str, _TemplateAxis]]
    names: tuple[str, ...]
    evaluation: tuple[str, ...]


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _parse_range(value, axis: str) -> Range:
    """A number, ``[low, high]``, or one number / pair per component."""
    if _is_number(value):
        return Range.exact(value)
    if isinstance(value, list) and len(value) == 2 and all(_is_number(v) for v in value):
        return Range((float(value[0]),), (float(value[1]),))
    if isinstance(value, list) and value:
        lows, highs = [], []
        for v in value:
            if _is_number(v):
                lows.append(float(v))
                highs.append(float(v))
            elif isinstance(v, list) and len(v) == 2 and all(_is_number(x) for x in v):
                lows.append(float(v[0]))
                highs.append(float(v[1]))
            else:
                raise ValueError(f"axis {axis}: bad component {v!r} (a number or [low, high])")
        size = AXES[axis].components
        if size is not None and len(lows) != size:
            raise ValueError(f"axis {axis}: {len(lows)} components given, the axis has {size}")
        return Range(tuple(lows), tuple(highs))
    raise ValueError(f"axis {axis}: bad value {value!r} (a number, [low, high], or one per component)")


def _check_range(r: Range, axis: str) -> None:
    refuses = AXES[axis].kind.refuses
    for lo, hi in zip(r.low, r.high):
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError(f"axis {axis}: non-finite bound")
        if lo > hi:
            raise ValueError(f"axis {axis}: low {lo} > high {hi}")
        if (problem := refuses(lo, hi)) is not None:
            raise ValueError(f"axis {axis}: {problem}")


def _parse_template_axis(value, axis: str) -> _TemplateAxis:
    scaled, about = True, 0.0
    if isinstance(value, dict):
        unknown = set(value) - {"range", "scaled", "about"}
        if unknown or "range" not in value:
            raise ValueError(f"axis {axis}: a table takes range (required), scaled, about; got {sorted(value)}")
        scaled = value.get("scaled", True)
        about = value.get("about", 0.0)
        if not _is_number(about):
            raise ValueError(f"axis {axis}: about must be a number, got {about!r}")
        value = value["range"]
    if isinstance(scaled, bool):
        scaled = (scaled, scaled)
    elif not (isinstance(scaled, list) and len(scaled) == 2 and all(isinstance(s, bool) for s in scaled)):
        raise ValueError(f"axis {axis}: scaled must be true, false or [low, high] booleans, got {scaled!r}")
    if AXES[axis].kind.integer and any(scaled):
        raise ValueError(f"axis {axis}: an integer axis cannot scale with R (write scaled = false)")
    r = _parse_range(value, axis)
    _check_range(r, axis)
    return _TemplateAxis(r, tuple(scaled), float(about))


def _parse_file(path: Path) -> _Catalogue:
    def fail(problem: str):
        raise ValueError(f"reality-gap profiles file {path}: {problem}")

    try:
        with open(path, "rb") as f:
            raw = tomllib.load(f)
    except FileNotFoundError:
        fail("no such file")
    except OSError as err:
        fail(f"cannot read it ({err})")
    except tomllib.TOMLDecodeError as err:
        fail(f"bad TOML ({err})")

    evaluation = raw.pop("evaluation", [])
    if not (isinstance(evaluation, list) and all(isinstance(e, str) for e in evaluation)):
        fail("evaluation must be a list of profile names")
    fixed, templates, names = {}, {}, []
    for name, table in raw.items():
        if not isinstance(table, dict):
            fail(f"top-level key {name!r} is neither a profile table nor 'evaluation'")
        if not name or ":" in name:
            fail(f"bad profile name {name!r} (non-empty, no ':')")
        table = dict(table)
        is_template = table.pop("template", False)
        if not isinstance(is_template, bool):
            fail(f"profile [{name}]: template must be true or false")
        unknown = sorted(set(table) - set(AXES))
        if unknown:
            fail(f"profile [{name}]: unknown axis {', '.join(map(repr, unknown))}; axes are {', '.join(AXES)}")
        try:
            if is_template:
                templates[name] = {axis: _parse_template_axis(v, axis) for axis, v in table.items()}
                names.append(f"{name}:R")
                continue
            axes = {}
            for axis, v in table.items():
                if isinstance(v, dict):
                    raise ValueError(f"axis {axis}: range tables (scaled, about) belong to templates only")
                axes[axis] = _parse_range(v, axis)
                _check_range(axes[axis], axis)
        except ValueError as err:
            fail(f"profile [{name}]: {err}")
        fixed[name] = Profile(name, **axes)
        names.append(name)
    if NOMINAL not in fixed:
        fail("no [nominal] profile")
    if not fixed[NOMINAL].is_nominal:
        fail("[nominal] must perturb nothing")
    for e in evaluation:
        if e not in fixed or e == NOMINAL:
            fail(f"evaluation names {e!r}, which is not a fixed profile of the file")
    return _Catalogue(path, fixed, templates, tuple(names), tuple(evaluation))


@functools.lru_cache(maxsize=1)
def _default_catalogue() -> _Catalogue:
    return _parse_file(DEFAULT_FILE)


def _catalogue(file: str | Path | None) -> _Catalogue:
    if file is None or Path(file).resolve() == DEFAULT_FILE.resolve():
        return _default_catalogue()
    return _parse_file(Path(file))


def profile_names(file: str | Path | None = None) -> list[str]:
    """The file's profile names in file order; a template family is written ``"name:R"``."""
    return list(_catalogue(file).names)


def evaluation_profiles(file: str | Path | None = None) -> tuple[str, ...]:
    """The fixed profiles kept for evaluation (never drawn in training)."""
    return _catalogue(file).evaluation


def get_profile(name: str, file: str | Path | None = None) -> Profile:
    """The profile called ``name``: ``"nominal"``, a fixed name, or ``"<template>:R"``, 0 < R <= 1."""
    cat = _catalogue(file)
    valid = ", ".join(cat.names)
    if not isinstance(name, str):
        raise ValueError(f"profile name must be a string, got {name!r}; valid: {valid}")
    base, sep, level = name.partition(":")
    if base in cat.templates:
        if not sep:
            raise ValueError(f"profile {name!r} needs a level: '{base}:R' with 0 < R <= 1, e.g. '{base}:0.1'")
        try:
            R = float(level)
        except ValueError:
            raise ValueError(f"profile {name!r}: R must be a number in (0, 1], got {level!r}") from None
        if not (0.0 < R <= 1.0):  # also refuses nan
            raise ValueError(f"profile {name!r}: R must be in (0, 1], got {R}")
        axes = {}
        for axis, t in cat.templates[base].items():
            axes[axis] = t.at(R)
            try:
                _check_range(axes[axis], axis)
            except ValueError as err:
                raise ValueError(f"profile {name!r} ({cat.path}): {err}") from None
        return Profile(f"{base}:{level}", R=R, **axes)
    if not sep and name in cat.fixed:
        return cat.fixed[name]
    raise ValueError(f"unknown reality-gap profile {name!r}; valid names: {valid} (R in (0, 1])")


