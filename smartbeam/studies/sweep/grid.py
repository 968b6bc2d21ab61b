"""A sweep's grid (:class:`Grid`, ``GRID.toml``) and its cases, in case order or in submission order.

A grid (TOML) lists, under ``[beam]`` and ``[controller]``, the values to take for any beam FMU parameter
and any controller setting; the sweep is their full factorial (or the explicit ``[[case]]`` list). Every value
is checked when the grid is read (:func:`load_grid`), before anything runs.
"""
from __future__ import annotations

import functools
import itertools
import json
import math
from dataclasses import dataclass, fields, replace
from pathlib import Path

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib

from smartbeam.runtime.config import (CONTROL_LAWS, REDUCTION_METHODS, ControllerSettings, SmartBeamConfig,
                                      flat_names, pair_parameter, reference_config)
from smartbeam.runtime.controller import DIRECT_GAIN_MAX
from smartbeam.runtime.interface import Variable, by_name, variables

__all__ = ["Grid", "Case", "load_grid", "known_names", "n_cases", "iter_cases", "expand", "submission_order",
           "MAX_SAMPLES", "RUNTIME_CONTROLLER"]

#: Controller parameters the controller FMU takes at run time (the others are design settings: a build).
RUNTIME_CONTROLLER = tuple(v.name for v in variables("AvcController", "parameter") if not v.design)


@dataclass(frozen=True)
class Grid:
    """A sweep's definition: the values per parameter (or explicit cases) and the run settings.

    Parameters
    ----------
    beam : dict
        Beam parameter name -> the list of its values.
    controller : dict
        Controller parameter name (design setting or run-time parameter) -> the list of its values.
    cases : tuple of dict, optional
        Explicit cases (dicts of name = value); when given, ``beam`` and ``controller`` are not expanded.
    stop_time : float, optional
        Every case's stop time [s].
    step_size : float, optional
        Every case's communication step [s].
    """

    beam: dict
    controller: dict
    cases: tuple = ()  # explicit cases (dicts of name = value); when given, beam/controller are not expanded
    stop_time: float = 10.0
    step_size: float = 1e-3

    @property
    def varied(self) -> list[str]:
        if self.cases:
            names = []
            for c in self.cases:
                names += [n for n in c if n not in names]
            return names
        return [*self.beam, *self.controller]


@dataclass(frozen=True)
class Case:
    """One case of a grid.

    Parameters
    ----------
    index : int
        Its place in the case order.
    params : dict
        Name -> value, as the grid gives them.
    """

    index: int
    params: dict  # name -> value, as the grid gives them


def load_grid(path: str | Path) -> Grid:
    """Read ``GRID.toml`` (or ``.json``): ``[beam]`` and ``[controller]`` tables of lists, or ``[[case]]`` tables;
    ``stop_time`` and ``step_size`` at the top level.

    Parameters
    ----------
    path : path-like
        The grid file (``.json`` read as JSON, any other as TOML).

    Returns
    -------
    Grid
        The grid, every value checked and of the type the engines take.

    Raises
    ------
    ValueError
        For an unknown name, a value that is not a list, or a table that is neither.
    """
    path = Path(path)
    text = path.read_text()
    if path.suffix.lower() == ".json":
        data = json.loads(text)
    else:
        data = tomllib.loads(text)
    if not isinstance(data, dict):
        raise ValueError(f"grid {path}: the top level must be a table (an object), not a {type(data).__name__}")
    data = dict(data)
    beam, ctrl, cases = data.pop("beam", {}), data.pop("controller", {}), data.pop("case", [])
    stop, step = data.pop("stop_time", 10.0), data.pop("step_size", 1e-3)
    if data:
        raise ValueError(f"grid {path}: unknown key(s) {', '.join(sorted(data))}: allowed are [beam], [controller], "
                         "[[case]], stop_time, step_size")
    known = known_names()
    for table, values in (("beam", beam), ("controller", ctrl)):
        if not isinstance(values, dict):
            raise ValueError(f"grid {path}: [{table}] must be a table of name = [values]")
        for name, v in values.items():
            if name not in known[table] and not (table == "beam" and pair_parameter(name)):
                raise ValueError(f"grid {path}: unknown {table} parameter {name!r}: allowed are "
                                 f"{', '.join(known[table])}")
            if not isinstance(v, list) or not v:
                raise ValueError(f"grid {path}: {table}.{name} must be a non-empty list of values, not {v!r}")
    if not isinstance(cases, list) or not all(isinstance(c, dict) for c in cases):
        raise ValueError(f"grid {path}: [[case]] must be tables of name = value")
    for c in cases:
        for name in c:
            if name not in known["beam"] and name not in known["controller"] and not pair_parameter(name):
                raise ValueError(f"grid {path}: unknown parameter {name!r} in a [[case]]")
    if cases and (beam or ctrl):
        raise ValueError(f"grid {path}: give either [[case]] tables or [beam]/[controller] lists, not both")
    for name, v in (("stop_time", stop), ("step_size", step)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v <= 1e6:
            raise ValueError(f"grid {path}: {name} = {v!r} must be a number of seconds in (0, 1e6]")
    if step > stop or stop / step > MAX_SAMPLES:
        raise ValueError(f"grid {path}: stop_time = {stop!r} s with step_size = {step!r} s is {stop / step:.3g} "
                         f"steps: a case may have 1 to {MAX_SAMPLES:.0e} (each is a row of its result in memory)")
    # every value checked before anything runs, and made the one type both engines take
    beam = {n: [_checked_value("beam", n, v, path) for v in vs] for n, vs in beam.items()}
    ctrl = {n: [_checked_value("controller", n, v, path) for v in vs] for n, vs in ctrl.items()}
    cases = [{n: _checked_value("beam" if n in known["beam"] or pair_parameter(n) else "controller", n, v, path)
              for n, v in c.items()} for c in cases]
    return Grid(beam, ctrl, tuple(cases), float(stop), float(step))


#: Most communication steps of one case (its result is held in memory: 5 floats a step).
MAX_SAMPLES = 10_000_000
#: Beam parameters whose valid values depend on the others (node alignment, the patch within the beam):
#: checked for type and sign here, in combination per case (an invalid combination is a row saying why).
_COMBINED = ("n_elements", "beam_length", "piezo_start", "piezo_length")


def _checked_value(table: str, name: str, value, path):
    """``value`` of grid parameter ``name`` as the engines take it; ValueError naming it if it is invalid."""
    where = f"grid {path}: {table}.{name} = {value!r}"
    var: Variable | None
    kind: str | None
    if table == "beam":
        indexed = pair_parameter(name)  # a patch parameter of one of several pairs: checked as the parameter
        name = indexed[0] if indexed else name
        var = by_name("SmartBeam")[name]
        kind = var.type
    else:
        var = by_name("AvcController").get(name)
        kind = var.type if var is not None else None
        if kind is None:  # a design setting without an FMU variable (weights, orders, ...)
            default = getattr(ControllerSettings(), name)
            kind = "Integer" if isinstance(default, int) and not isinstance(default, bool) else \
                "Boolean" if isinstance(default, bool) else "Real" if isinstance(default, float) else "Enumeration"
    if kind == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{where} is invalid: must be a finite number")
        value = float(value)
    elif kind == "Integer":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{where} is invalid: must be an integer")
    elif kind == "Boolean":
        if not isinstance(value, bool):
            raise ValueError(f"{where} is invalid: must be true or false")
    else:
        items = {"control_law": CONTROL_LAWS, "reduction_method": REDUCTION_METHODS}.get(name) or \
            (var.items if var is not None and var.items else None)
        if not isinstance(value, str) or (items and value not in items):
            raise ValueError(f"{where} is invalid: must be one of {', '.join(items or ())}")
    try:
        if table == "beam":
            if name in _COMBINED:
                if value < 0 or (name != "piezo_start" and value == 0):
                    raise ValueError(f"must be {'>= 0' if name == 'piezo_start' else '> 0'}")
            else:
                SmartBeamConfig.from_parameters({name: value}, reference_config(2))
        elif name == "direct_gain":
            if abs(value) > DIRECT_GAIN_MAX:
                raise ValueError(f"|direct_gain| must be at most {DIRECT_GAIN_MAX:g}")
        elif name != "enabled":
            replace(ControllerSettings(), **{name: value})
    except ValueError as exc:
        reason = flat_names(" ".join(str(exc).split())).replace("ControllerSettings.", "")
        raise ValueError(f"{where} is invalid: {reason}") from None
    return value


@functools.cache
def known_names() -> dict[str, list[str]]:
    """The parameters a grid may vary: ``{"beam": [...], "controller": [...]}`` (the beam FMU's parameters; the
    controller's design settings and its run-time parameters)."""
    beam = [v.name for v in variables("SmartBeam", "parameter")]
    ctrl = [f.name for f in fields(ControllerSettings)] + [n for n in RUNTIME_CONTROLLER
                                                         if n not in {f.name for f in fields(ControllerSettings)}]
    return {"beam": beam, "controller": ctrl}


def n_cases(grid: Grid) -> int:
    """The number of cases of ``grid`` (without making them).

    Parameters
    ----------
    grid : Grid
        The grid.

    Returns
    -------
    int
        Its explicit cases' number, or the product of its value lists' lengths.
    """
    if grid.cases:
        return len(grid.cases)
    return math.prod(len(v) for v in (*grid.beam.values(), *grid.controller.values()))


def iter_cases(grid: Grid):
    """The cases of ``grid`` one at a time, in case order (what :func:`expand` lists; none held).

    Parameters
    ----------
    grid : Grid
        The grid.

    Yields
    ------
    Case
        Each case, by increasing index.
    """
    if grid.cases:
        for i, c in enumerate(grid.cases):
            yield Case(i, dict(c))
        return
    names = grid.varied
    lists = [*grid.beam.values(), *grid.controller.values()]
    for i, combo in enumerate(itertools.product(*lists)):
        yield Case(i, dict(zip(names, combo)))


def expand(grid: Grid) -> list[Case]:
    """The cases of ``grid``: its explicit list, or the full factorial in the grid's order (last name fastest).

    Parameters
    ----------
    grid : Grid
        The grid.

    Returns
    -------
    list of Case
        The cases, in case order.
    """
    return list(iter_cases(grid))


def submission_order(grid: Grid, configuration_major: bool):
    """``(index, params)`` of every case, lazily. ``configuration_major``: a factorial's run-time controller
    parameters vary fastest (whatever their place in the grid), so the cases of one configuration follow each
    other (its build is needed by one run of consecutive cases); the index stays the case order's.

    Parameters
    ----------
    grid : Grid
        The grid.
    configuration_major : bool
        Order a factorial's cases by configuration (else: the case order).

    Yields
    ------
    tuple of int and dict
        A case's index and its parameters.
    """
    if grid.cases or not configuration_major:
        for case in iter_cases(grid):
            yield case.index, case.params
        return
    names = grid.varied
    lists = [*grid.beam.values(), *grid.controller.values()]
    strides = [1] * len(names)
    for k in range(len(names) - 2, -1, -1):
        strides[k] = strides[k + 1] * len(lists[k + 1])
    runtime = [k >= len(grid.beam) and names[k] in RUNTIME_CONTROLLER for k in range(len(names))]
    order = [k for k in range(len(names)) if not runtime[k]] + [k for k in range(len(names)) if runtime[k]]
    pos = [0] * len(names)
    for combo in itertools.product(*(range(len(lists[k])) for k in order)):
        for k, p in zip(order, combo):
            pos[k] = p
        yield sum(p * s for p, s in zip(pos, strides)), {n: lists[k][pos[k]] for k, n in enumerate(names)}


