"""The one registry of orientation filters: everything handbench knows about a filter, in one place.

A filter is a :class:`FilterSpec`: its name (the CLI's and the API's), label, colour, a frozen
params dataclass whose defaults are the published values, the batch function, optionally a
streamed joint-angle kernel, whether it is one of the paper's three, and its cost relative to
Madgwick (to schedule work).  Each tunable gain is a field of the params dataclass declared with
:func:`gain`, which carries its label, unit, slider range and scale, how the optimiser refines it
and its optimisation grid.  The API's enums and ``/api/filters``, the dashboard's gain panels and
colours, the reports' labels, the 3D view, the optimiser's grids and the CLI's choices all read
this registry.

Built-in filters register in :mod:`handbench.filters` (one line each).  Other packages add
filters through the ``handbench.filters`` entry-point group: an entry point names a
:class:`FilterSpec` (or a function returning one), loaded once, at the first use of the registry.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

__all__ = ["Gain", "gain", "check_gains", "FilterSpec", "register", "registry", "spec", "labels", "colors", "OPTICAL",
           "ENTRY_POINT_GROUP"]

ENTRY_POINT_GROUP = "handbench.filters"

#: the optical reference, drawn beside the filters: (label, colour)
OPTICAL = ("optical (VICON)", "#000000")


@dataclass(frozen=True)
class Gain:
    """A tunable gain: ``label`` and ``unit`` for people, ``[lo, hi]`` the slider's range,
    ``scale`` the slider's, ``refine`` how the optimiser steps around an optimum (``"log"`` for
    gains spanning decades) and ``grid`` its coarse grid (None: the gain is not optimised by
    default).  ``accepts`` is the range of values the filter takes at all (``open_low``: the low
    end excluded) — wider than the slider's, so that a typed-in value may leave it; the params'
    check (:func:`check_gains`), the API and the dashboard's typed-in values all use this one
    range."""

    label: str
    unit: str
    lo: float
    hi: float
    scale: Literal["linear", "log"] = "linear"
    refine: Literal["linear", "log"] = "linear"
    grid: tuple[float, ...] | None = None
    accepts: tuple[float, float] = (0.0, math.inf)
    open_low: bool = False


def gain(default: float, *, label: str, unit: str, lo: float, hi: float, scale: Literal["linear", "log"] = "linear",
         refine: Literal["linear", "log"] | None = None, grid: tuple[float, ...] | None = None,
         accepts: tuple[float, float] = (0.0, math.inf), open_low: bool = False) -> Any:
    """A params-dataclass field that is a tunable gain (see :class:`Gain`); ``refine`` defaults to
    ``scale``; the params' ``__post_init__`` checks it with :func:`check_gains`."""
    return field(default=default, metadata={"gain": Gain(label=label, unit=unit, lo=float(lo), hi=float(hi),
                                                         scale=scale, refine=refine or scale,
                                                         grid=None if grid is None else tuple(map(float, grid)),
                                                         accepts=(float(accepts[0]), float(accepts[1])),
                                                         open_low=bool(open_low))})


def check_gains(params: Any) -> None:
    """Raise ``ValueError`` naming the gain if a gain field of the params dataclass instance
    ``params`` is not a finite number in its accepted range (:class:`Gain`); for ``__post_init__``."""
    from handbench.filters._common import check_gain

    for f in dataclasses.fields(params):
        g = f.metadata.get("gain")
        if g is not None:
            check_gain(f.name, getattr(params, f.name), low=g.accepts[0], high=g.accepts[1], low_open=g.open_low)


@dataclass(frozen=True)
class FilterSpec:
    """Everything about one filter (module docstring).  ``run(gyr, acc, mag, *, rate_hz,
    acc_rate_hz, params, q0) -> FilterResult``; ``streamed``, if given, is
    ``"module:function"`` of a kernel ``(Prepared, params, JointPairs) -> angles`` that gives the
    joint angles without the orientations (:mod:`handbench.fused.madgwick_angles`), and
    ``streamed_part`` of its two-thread form's first half ``(Prepared, params, Part, q) -> None``,
    the orientations of half the lanes (:func:`handbench.fused.two_threads`).  ``whole_hand``: the
    filter estimates every sensor of a recording at once (from the hand's joint constraints): its
    ``run`` also takes ``sensors=`` (the glove's sensor names, in the inputs' order), it is never
    split across threads by sensor, and single-sensor data (BROAD) cannot run it."""

    name: str
    label: str
    color: str
    params: type
    run: Callable[..., Any]
    beyond_paper: bool = False
    cost: float = 1.0
    streamed: str | None = None
    streamed_part: str | None = None
    description: str = ""
    whole_hand: bool = False

    def gains(self) -> list[tuple[str, Gain, float]]:
        """``(field name, Gain, default)`` of every tunable gain, in field order."""
        d = self.params()
        return [(f.name, f.metadata["gain"], getattr(d, f.name)) for f in dataclasses.fields(self.params)
                if "gain" in f.metadata]

    def grid(self) -> dict[str, list[float]]:
        """The optimiser's default grid: every gain that has one."""
        return {name: list(g.grid) for name, g, _ in self.gains() if g.grid is not None}

    def streamed_kernel(self) -> Callable[..., Any] | None:
        return _resolve(self.streamed)

    def streamed_part_kernel(self) -> Callable[..., Any] | None:
        return _resolve(self.streamed_part)


def _resolve(ref: str | None) -> Callable[..., Any] | None:
    """The function a ``"module:function"`` reference names (None for None)."""
    if ref is None:
        return None
    import importlib

    module, _, fn = ref.partition(":")
    return getattr(importlib.import_module(module), fn)


_REGISTRY: dict[str, FilterSpec] = {}
_PLUGINS_LOADED = False
_LOADED_EPS: set[str] = set()
_NAME = re.compile(r"^[a-z][a-z0-9_]{0,31}$")
_COLOR = re.compile(r"^#[0-9a-fA-F]{6}$")


def _check(s: FilterSpec) -> None:
    where = f"filter {s.name!r}"
    if not isinstance(s, FilterSpec):
        raise TypeError(f"a filter registers a FilterSpec, got {type(s).__name__}")
    if not _NAME.match(s.name) or s.name == "optical":
        raise ValueError(f"{where}: a name is 1–32 lowercase letters, digits or _, starting with a letter (not 'optical')")
    if not _COLOR.match(s.color):
        raise ValueError(f"{where}: colour must be #rrggbb, got {s.color!r}")
    if not (dataclasses.is_dataclass(s.params) and s.params.__dataclass_params__.frozen):
        raise ValueError(f"{where}: params must be a frozen dataclass")
    if not callable(s.run):
        raise ValueError(f"{where}: run must be callable")
    if not (math.isfinite(s.cost) and s.cost > 0):
        raise ValueError(f"{where}: cost must be a positive number")
    for name, g, default in s.gains():
        if not (g.lo < g.hi) or g.scale == "log" and g.lo <= 0:
            raise ValueError(f"{where}, gain {name}: range [{g.lo}, {g.hi}] is empty or not positive for a log scale")
        if g.refine == "log" and any(v <= 0 for v in g.grid or ()):
            raise ValueError(f"{where}, gain {name}: a gain refined in log steps needs a positive grid")
        if not g.lo <= default <= g.hi:
            raise ValueError(f"{where}, gain {name}: default {default} outside its range [{g.lo}, {g.hi}]")
        low, high = g.accepts
        if not (low <= g.lo and g.hi <= high and (g.lo > low or not g.open_low)):
            raise ValueError(f"{where}, gain {name}: the slider's range [{g.lo}, {g.hi}] is not within the accepted "
                             f"{'(' if g.open_low else '['}{low}, {high}]")
        for v in g.grid or ():
            s.params(**{name: v})  # a grid value the filter refuses fails here, not in a sweep


def register(s: FilterSpec) -> FilterSpec:
    """Add a filter (checked: name, colour, params, gains, grid); a name taken is an error."""
    _check(s)
    if s.name in _REGISTRY and _REGISTRY[s.name] is not s:
        raise ValueError(f"a filter named {s.name!r} is registered already")
    _REGISTRY[s.name] = s
    return s


def _load_plugins() -> None:
    """Register every ``handbench.filters`` entry point once.  One whose module is being imported
    right now (a plug-in importing handbench first) is left for the next call."""
    global _PLUGINS_LOADED
    if _PLUGINS_LOADED:
        return
    import sys
    from importlib.metadata import entry_points

    pending = False
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in _LOADED_EPS:
            continue
        importing = sys.modules.get(ep.module)
        if importing is not None and getattr(getattr(importing, "__spec__", None), "_initializing", False):
            pending = True
            continue
        obj = ep.load()
        register(obj() if callable(obj) and not isinstance(obj, FilterSpec) else obj)
        _LOADED_EPS.add(ep.name)
    _PLUGINS_LOADED = not pending


def registry() -> dict[str, FilterSpec]:
    """Every filter: the built-ins (in :mod:`handbench.filters`' order), then the plug-ins."""
    import handbench.filters  # noqa: F401 - registers the built-ins

    _load_plugins()
    return _REGISTRY


def labels(optical: bool = True) -> dict[str, str]:
    """Every filter's label (and the optical reference's)."""
    out = {n: s.label for n, s in registry().items()}
    return out | {"optical": OPTICAL[0]} if optical else out


def colors() -> dict[str, str]:
    """Every filter's colour and the optical reference's."""
    return {n: s.color for n, s in registry().items()} | {"optical": OPTICAL[1]}


def spec(name: str) -> FilterSpec:
    found = registry().get(name)
    if found is None:
        raise ValueError(f"unknown filter {name!r}; choose one of {', '.join(registry())}")
    return found
