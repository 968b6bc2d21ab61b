"""Design studies at scale: sweeps of co-simulations on Dask (``smartbeam sweep``).

A grid (TOML) lists, under ``[beam]`` and ``[controller]``, the values to take for any beam FMU parameter
and any controller setting; the sweep is their full factorial (or the explicit ``[[case]]`` list). Each
case gives one row of ``sweep.csv``: the varied parameters, the first three natural frequencies, the
retained modes, the closed loop's stability with the full plant and its largest pole modulus, the
release's 2 % settling time, ``∫w² dt``, the peak voltage, the actuator energy ``∫u² dt``, a status,
and a placement measure of the first three modes (:func:`placement_measures`, Hać & Liu 1993).

**Engines.** ``fmu``: the case runs as a co-simulation of the standalone C FMUs built for its
configuration (:mod:`.standalone`: the build is a Dask task whose FMU files travel to the workers that
need them; each worker keeps one :class:`~.cosim.CoSimulation` per build and reuses its instances,
``fmi2Reset``, across cases). ``monolithic``: the same design and the same exact plant stepping in one
process (:func:`smartbeam.design.compensator.simulate`). The two agree to round-off (tested to 1e-9).

A case's *configuration* is everything that needs its own build: the beam parameters and the design
settings; ``control_law``, ``reduction_method``, ``direct_gain`` and ``enabled`` are chosen on the
controller FMU at run time.

**Execution.** Without a scheduler address a local Dask cluster of processes (one single-threaded worker
per core); with one, an existing cluster. Rows are sorted by case index: results do not depend on the
number of workers or their order. Finished cases are cached in ``DIR/cache`` under a hash of their
parameters, the engine, the run settings and the code that builds and runs them (which fixes every build
stamp): an interrupted sweep resumes without repeating them.
"""
from __future__ import annotations

import atexit
import csv
import functools
import hashlib
import itertools
import json
import math
import os
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

__all__ = ["Grid", "Case", "load_grid", "expand", "run_case", "run_sweep", "placement_measures", "plot_sweep",
           "COLUMNS", "RUNTIME_CONTROLLER", "SweepResult"]

#: Controller parameters the controller FMU takes at run time (the others are design settings: a build).
RUNTIME_CONTROLLER = ("control_law", "reduction_method", "direct_gain", "enabled")
#: Controller FMU start values of the run-time parameters not in ControllerSettings.
_RUNTIME_DEFAULTS = {"direct_gain": 1.0e7, "enabled": True}
#: The result columns after the varied parameters.
COLUMNS = ("f1_hz", "f2_hz", "f3_hz", "retained_modes", "stable", "max_pole_radius", "settling_time_s",
           "integral_w2", "peak_voltage", "actuator_energy",
           *(f"{m}_mode{i}" for i in (1, 2, 3) for m in ("ctrb", "obsv", "hsv")), "status")


@dataclass(frozen=True)
class Grid:
    """A sweep's definition: the values per parameter (or explicit cases) and the run settings."""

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
    index: int
    params: dict  # name -> value, as the grid gives them


def load_grid(path: str | Path) -> Grid:
    """Read ``GRID.toml`` (or ``.json``): ``[beam]`` and ``[controller]`` tables of lists, or ``[[case]]`` tables;
    ``stop_time`` and ``step_size`` at the top level.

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
        try:
            import tomllib
        except ImportError:  # Python 3.10
            import tomli as tomllib
        data = tomllib.loads(text)
    if not isinstance(data, dict):
        raise ValueError(f"grid {path}: the top level must be a table (an object), not a {type(data).__name__}")
    data = dict(data)
    beam, ctrl, cases = data.pop("beam", {}), data.pop("controller", {}), data.pop("case", [])
    stop, step = data.pop("stop_time", 10.0), data.pop("step_size", 1e-3)
    if data:
        raise ValueError(f"grid {path}: unknown key(s) {', '.join(sorted(data))}: allowed are [beam], [controller], "
                         "[[case]], stop_time, step_size")
    known = _known_names()
    for table, values in (("beam", beam), ("controller", ctrl)):
        if not isinstance(values, dict):
            raise ValueError(f"grid {path}: [{table}] must be a table of name = [values]")
        for name, v in values.items():
            if name not in known[table]:
                raise ValueError(f"grid {path}: unknown {table} parameter {name!r}: allowed are "
                                 f"{', '.join(known[table])}")
            if not isinstance(v, list) or not v:
                raise ValueError(f"grid {path}: {table}.{name} must be a non-empty list of values, not {v!r}")
    if not isinstance(cases, list) or not all(isinstance(c, dict) for c in cases):
        raise ValueError(f"grid {path}: [[case]] must be tables of name = value")
    for c in cases:
        for name in c:
            if name not in known["beam"] and name not in known["controller"]:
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
    cases = [{n: _checked_value("beam" if n in known["beam"] else "controller", n, v, path) for n, v in c.items()}
             for c in cases]
    return Grid(beam, ctrl, tuple(cases), float(stop), float(step))


#: Most communication steps of one case (its result is held in memory: 5 floats a step).
MAX_SAMPLES = 10_000_000
#: Beam parameters whose valid values depend on the others (node alignment, the patch within the beam):
#: checked for type and sign here, in combination per case (an invalid combination is a row saying why).
_COMBINED = ("n_elements", "beam_length", "piezo_start", "piezo_length")


def _checked_value(table: str, name: str, value, path):
    """``value`` of grid parameter ``name`` as the engines take it; ValueError naming it if it is invalid."""
    from smartbeam.runtime.config import CONTROL_LAWS, REDUCTION_METHODS, ControllerSettings, SmartBeamConfig, reference_config
    from smartbeam.runtime.interface import by_name

    where = f"grid {path}: {table}.{name} = {value!r}"
    if table == "beam":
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
            from smartbeam.runtime.controller import DIRECT_GAIN_MAX

            if abs(value) > DIRECT_GAIN_MAX:
                raise ValueError(f"|direct_gain| must be at most {DIRECT_GAIN_MAX:g}")
        elif name != "enabled":
            replace(ControllerSettings(), **{name: value})
    except ValueError as exc:
        from smartbeam.runtime.config import flat_names

        reason = flat_names(" ".join(str(exc).split())).replace("ControllerSettings.", "")
        raise ValueError(f"{where} is invalid: {reason}") from None
    return value


@functools.lru_cache(maxsize=None)
def _known_names() -> dict[str, list[str]]:
    from smartbeam.runtime.config import ControllerSettings
    from smartbeam.runtime.interface import variables

    beam = [v.name for v in variables("SmartBeam", "parameter")]
    ctrl = [f.name for f in fields(ControllerSettings)] + [n for n in RUNTIME_CONTROLLER
                                                         if n not in {f.name for f in fields(ControllerSettings)}]
    return {"beam": beam, "controller": ctrl}


def n_cases(grid: Grid) -> int:
    """The number of cases of ``grid`` (without making them)."""
    if grid.cases:
        return len(grid.cases)
    return math.prod(len(v) for v in (*grid.beam.values(), *grid.controller.values()))


def iter_cases(grid: Grid):
    """The cases of ``grid`` one at a time, in case order (what :func:`expand` lists; none held)."""
    if grid.cases:
        for i, c in enumerate(grid.cases):
            yield Case(i, dict(c))
        return
    names = grid.varied
    lists = [*grid.beam.values(), *grid.controller.values()]
    for i, combo in enumerate(itertools.product(*lists)):
        yield Case(i, dict(zip(names, combo)))


def expand(grid: Grid) -> list[Case]:
    """The cases of ``grid``: its explicit list, or the full factorial in the grid's order (last name fastest)."""
    return list(iter_cases(grid))


def _submission_order(grid: Grid, configuration_major: bool):
    """``(index, params)`` of every case, lazily. ``configuration_major``: a factorial's run-time controller
    parameters vary fastest (whatever their place in the grid), so the cases of one configuration follow each
    other (its build is needed by one run of consecutive cases); the index stays the case order's."""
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


# --- one case -------------------------------------------------------------------------------------------

def _split_design(params: dict):
    """``(config, settings)`` of a case: what its build depends on. Raises ValueError for an invalid one."""
    from smartbeam.runtime.config import ControllerSettings, SmartBeamConfig, reference_config

    known = _known_names()
    beam = {k: v for k, v in params.items() if k in known["beam"]}
    config = SmartBeamConfig.from_parameters(beam, reference_config(2))
    design = {k: v for k, v in params.items() if k in _design_names()}
    return config, replace(ControllerSettings(), **design)


def _split_runtime(params: dict, settings) -> dict:
    """The run-time controller parameters of a case with design ``settings``; ValueError if invalid."""
    runtime = {"control_law": params.get("control_law", settings.control_law),
               "reduction_method": params.get("reduction_method", settings.reduction_method),
               "direct_gain": params.get("direct_gain", _RUNTIME_DEFAULTS["direct_gain"]),
               "enabled": params.get("enabled", _RUNTIME_DEFAULTS["enabled"])}
    replace(settings, control_law=runtime["control_law"], reduction_method=runtime["reduction_method"])  # validate
    g = runtime["direct_gain"]
    if isinstance(g, bool) or not isinstance(g, (int, float)) or not math.isfinite(g):
        raise ValueError(f"direct_gain = {g!r} is invalid: must be a finite number")
    return runtime


def _split(params: dict):
    """``(config, settings, runtime controller parameters)`` of a case (base: the reference beam, patch on
    element 2, and the default settings). Raises ValueError for an invalid case."""
    config, settings = _split_design(params)
    return config, settings, _split_runtime(params, settings)


@functools.lru_cache(maxsize=None)
def _design_names() -> frozenset:
    """Controller parameters that are design settings (a build), not chosen at run time."""
    from smartbeam.runtime.config import ControllerSettings

    return frozenset(f.name for f in fields(ControllerSettings)) - set(RUNTIME_CONTROLLER)


class _Configurations:
    """The configuration key (:func:`configuration_key`) of each case, or None for an invalid case: computed
    when the case is submitted, from a bounded memo of the designs seen (the beam and the design settings of
    a case; its run-time parameters are checked per case, which is cheap)."""

    MAX = 4096

    def __init__(self, code: str):
        self.code = code
        self.memo: dict = {}

    def __call__(self, params: dict) -> str | None:
        design = {k: v for k, v in params.items() if k not in RUNTIME_CONTROLLER}
        memo_key = json.dumps(design, sort_keys=True, default=repr)
        hit = self.memo.get(memo_key)
        if hit is None:
            try:
                config, settings = _split_design(params)
                hit = (settings, configuration_key(config, settings, self.code))
            except (ValueError, TypeError):
                hit = (None, None)
            if len(self.memo) >= self.MAX:
                self.memo.clear()
            self.memo[memo_key] = hit
        settings, conf = hit
        if settings is None:
            return None
        try:
            _split_runtime(params, settings)
        except (ValueError, TypeError):
            return None
        return conf


def code_hash() -> str:
    """What a row depends on besides its parameters: the package version, the sources of the runtime, the
    design, the tools and the C, and the versions of the libraries that make the designs and run the cases
    (python-control, numpy, scipy, FMPy). Computed once per sweep."""
    import control
    import fmpy
    import numpy
    import scipy

    from smartbeam import __version__

    from smartbeam.export.pythonfmus import sources_digest

    h = hashlib.sha256(json.dumps([__version__, control.__version__, numpy.__version__, scipy.__version__,
                                   fmpy.__version__]).encode())
    root = Path(__file__).resolve().parents[1]
    files = sorted(f for f in root.rglob("*") if f.is_file() and f.suffix in (".py", ".c", ".h"))
    sources_digest(files, h, label=lambda f: f.relative_to(root).as_posix())
    return h.hexdigest()[:16]


def configuration_key(config, settings, code: str) -> str:
    """A hash of what a build depends on: the beam, the design settings and the code (:func:`code_hash`)."""
    text = json.dumps({"beam": config.to_parameters(), "settings": asdict(settings), "code": code},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def case_key(case: Case, grid: Grid, engine: str, code: str) -> str:
    """The cache key of a case: its parameters, the engine, the run settings and the code."""
    text = json.dumps({"params": case.params, "engine": engine, "stop": grid.stop_time, "step": grid.step_size,
                       "code": code}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def placement_measures(config, n_modes: int = 3) -> dict:
    """Modal controllability and observability of the patch for the first ``n_modes`` modes (Hać & Liu 1993).

    For mode ``i`` (``η̈ + 2ζω η̇ + ω² η = bᵢ V_a``, sensor ``cᵢ η̇``) the Gramians of its 2×2 state in
    energy coordinates ``(ω η, η̇)`` (mass-normalised ``η``): ``ctrb_mode{i}`` the largest eigenvalue of the
    controllability Gramian (≈ ``bᵢ² / (4ζω)``), ``obsv_mode{i}`` of the observability Gramian
    (≈ ``cᵢ² / (4ζω)``), ``hsv_mode{i}`` the mode's Hankel singular value ``√λ_max(W_c W_o)`` (≈ ``|bᵢ cᵢ| /
    (4 ζ ω)``, coordinate-free): the input-output strength that balanced truncation ranks.
    """
    import numpy as np
    import scipy.linalg as sl

    from smartbeam.runtime.model import modal_model

    mm = modal_model(config)
    n = mm.w2.shape[0]
    out = {}
    for i in range(min(n_modes, n)):
        w2, c, b, cs = mm.w2[i], mm.c[i], mm.b[i, 0], mm.C[0, n + i]
        w = np.sqrt(w2)
        # in the mode's energy coordinates (ω η, η̇), where both Gramians are nearly ∝ I for light damping
        A = np.array([[0.0, w], [-w, -c]])
        B, C = np.array([[0.0], [b]]), np.array([[0.0, cs]])
        Wc = sl.solve_continuous_lyapunov(A, -B @ B.T)
        Wo = sl.solve_continuous_lyapunov(A.T, -C.T @ C)
        out[f"ctrb_mode{i + 1}"] = float(np.linalg.eigvalsh(Wc).max())
        out[f"obsv_mode{i + 1}"] = float(np.linalg.eigvalsh(Wo).max())
        out[f"hsv_mode{i + 1}"] = float(np.sqrt(max(np.linalg.eigvals(Wc @ Wo).real.max(), 0.0)))
    return out


def _metrics(config, r, w0: float) -> dict:
    import numpy as np

    from smartbeam.design.analysis import integrated_squared, settling_time

    ts = settling_time(r["time"], r["tip_displacement"], w0)
    return {"settling_time_s": ts if np.isfinite(ts) else None,
            "integral_w2": integrated_squared(r["time"], r["tip_displacement"]),
            "peak_voltage": float(np.abs(r["actuator_voltage"]).max()),
            "actuator_energy": integrated_squared(r["time"], r["actuator_voltage"])}


def _base_row(config) -> dict:
    from smartbeam.runtime.fem import natural_frequencies

    f = natural_frequencies(config, 3)
    row = {"f1_hz": float(f[0]), "f2_hz": float(f[1]) if len(f) > 1 else None,
           "f3_hz": float(f[2]) if len(f) > 2 else None}
    row.update(placement_measures(config))
    return row


def _stability(config, settings, runtime, designs: dict | None):
    """``(retained modes, stable, max pole radius, compensator)`` of the case's law: from the build record when
    ``designs`` is given (compensator None), else designed here."""
    import numpy as np

    from smartbeam.design.compensator import DirectFeedback, closed_loop_poles
    from smartbeam.design.laws import design_law
    from smartbeam.design.reduction import reduce_model

    law, method = runtime["control_law"], runtime["reduction_method"]
    if law == "direct":
        g = runtime["direct_gain"]
        radius = float(np.abs(closed_loop_poles(config, DirectFeedback(g, settings.sample_period,
                                                                       settings.voltage_limit))).max())
        return "", radius < 1, radius, None
    if designs is not None:
        d = designs[method]
        rec = d["laws"][law]
        return " ".join(map(str, d["retained_modes"])), rec["stable"], rec["max_closed_loop_pole"], None
    import warnings

    from smartbeam.design.reduction import DroppedModeWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DroppedModeWarning)
        red = reduce_model(config, settings.reduction_order, method)
    comp = design_law(law, config, replace(settings, reduction_method=method), red)
    radius = float(np.abs(closed_loop_poles(config, comp)).max())
    return " ".join(map(str, red.retained_modes)), radius < 1, radius, comp


def _refused(runtime: dict, radius: float) -> str:
    """The status of a case whose loop with the full plant is unstable (the controller FMU refuses it)."""
    what = f"direct_gain = {runtime['direct_gain']:g}" if runtime["control_law"] == "direct" else \
        f"control_law = {runtime['control_law']} with reduction_method = {runtime['reduction_method']}"
    return f"refused: {what} is unstable with the full plant (largest pole modulus {radius:.6f})"


def run_case_monolithic(params: dict, stop_time: float, step_size: float) -> dict:
    """One case with the monolithic engine (the design and the plant of the FMUs, in one process)."""
    from smartbeam.design.compensator import DirectFeedback, simulate

    from smartbeam.export.pythonfmus import check_design_size

    config, settings, runtime = _split(params)
    try:
        check_design_size(config)  # the FMU engine's build refuses it too: the same row
        row = _base_row(config)
        retained, stable, radius, comp = _stability(config, settings, runtime, None)
    except ValueError as exc:  # a configuration the design refuses (e.g. a mesh too coarse for the order)
        return {"status": "invalid: " + " ".join(str(exc).split())}
    row.update(retained_modes=retained, stable=stable, max_pole_radius=radius)
    if not stable:
        row["status"] = _refused(runtime, radius)
        return row
    if runtime["control_law"] == "direct":
        comp = DirectFeedback(runtime["direct_gain"], settings.sample_period, settings.voltage_limit)
    if not runtime["enabled"]:
        comp = None
    r = simulate(config, comp, stop_time=stop_time, step_size=step_size)
    row.update(_metrics(config, r, config.experiment.initial_tip_displacement))
    row["status"] = "ok"
    return row


# --- the FMU engine (on workers) ----------------------------------------------------------------------------

def build_configuration(params: dict) -> dict:
    """Build the standalone pair for a case's configuration; return the FMU files' bytes and the records."""
    from smartbeam.export.pythonfmus import build_records
    from smartbeam.export.standalone import build_standalone

    config, settings, _ = _split(params)
    try:
        records = build_records(config, settings)
    except ValueError as exc:  # a configuration the design refuses: its cases become invalid rows
        return {"invalid": " ".join(str(exc).split())}
    with tempfile.TemporaryDirectory(prefix="smartbeam_sweep_build_") as tmp:
        built = build_standalone(tmp, records, check=False, verbose=False)
        files = {m: Path(p).read_bytes() for m, p in built.items()}
    return {"files": files, "designs": records["AvcController"]["designs"],
            "stamp": records["AvcController"]["stamp"] + records["SmartBeam"]["stamp"]}


#: Each thread's own FMU instances: build stamp -> (folder, CoSimulation), in LRU order. A multi-threaded
#: Dask worker runs cases at the same time; a thread evicts only its own entries (never an instance another
#: thread is running) and keeps at most WORKER_SIMS_MAX.
_THREAD = threading.local()
#: Every thread's cache, for the exit handler.
_ALL_CACHES: "list[dict]" = []
_CACHES_LOCK = threading.Lock()
WORKER_SIMS_MAX = 8


def _close(entry) -> None:
    import shutil

    folder, cs = entry
    try:
        cs.close()
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _close_simulations() -> None:
    """Free every instance this process holds and remove its FMU folders (at exit)."""
    with _CACHES_LOCK:
        caches = list(_ALL_CACHES)
    for cache in caches:
        while cache:
            _close(cache.popitem()[1])


atexit.register(_close_simulations)


def _thread_cache() -> dict:
    cache = getattr(_THREAD, "sims", None)
    if cache is None:
        cache = _THREAD.sims = {}
        with _CACHES_LOCK:
            _ALL_CACHES.append(cache)
    return cache


def _simulation(build: dict):
    """This thread's CoSimulation of ``build`` (loaded once, reused with fmi2Reset across cases)."""
    from smartbeam.cosim.master import CoSimulation

    cache = _thread_cache()
    key = build["stamp"]
    entry = cache.pop(key, None)  # re-inserted last: the dict's order is the LRU order
    if entry is None:
        while len(cache) >= WORKER_SIMS_MAX:
            _close(cache.pop(next(iter(cache))))
        folder = Path(tempfile.mkdtemp(prefix=f"smartbeam_sweep_{build['stamp'][:8]}_"))
        paths = {}
        for model, data in build["files"].items():
            paths[model] = folder / f"{model}.fmu"
            paths[model].write_bytes(data)
        entry = (folder, CoSimulation(paths["SmartBeam"], paths["AvcController"]))
    cache[key] = entry
    return entry[1]


def run_case_fmu(params: dict, build: dict, stop_time: float, step_size: float) -> dict:
    """One case through the standalone FMUs of its configuration (instances reused across cases)."""
    from smartbeam.cosim.master import CosimError

    config, settings, runtime = _split(params)
    if "invalid" in build:
        return {"status": "invalid: " + build["invalid"]}
    row = _base_row(config)
    retained, stable, radius, _ = _stability(config, settings, runtime, build["designs"])
    row.update(retained_modes=retained, stable=stable, max_pole_radius=radius)
    if not stable:  # the controller FMU refuses it (tested in tests/test_standalone.py); the same row as monolithic
        row["status"] = _refused(runtime, radius)
        return row
    cs = _simulation(build)
    ctrl = {"control_law": runtime["control_law"], "reduction_method": runtime["reduction_method"],
            "direct_gain": runtime["direct_gain"], "enabled": runtime["enabled"]}
    try:
        r = cs.run(stop_time, step_size, controller_parameters=ctrl)
    except CosimError as exc:  # not expected for a stable design: reported, and not cached
        row["status"] = "error: " + " ".join(str(exc).split("FMU log:")[-1].split())[:300]
        return row
    row.update(_metrics(config, r, config.experiment.initial_tip_displacement))
    row["status"] = "ok"
    return row


def run_case(case: Case, grid: Grid, engine: str = "fmu", build: dict | None = None) -> dict:
    """The row of one case (an invalid case gives a row whose status says why)."""
    try:
        _split(case.params)
    except (ValueError, TypeError) as exc:
        from smartbeam.runtime.config import flat_names

        return {"status": "invalid: " + flat_names(" ".join(str(exc).split())).replace("ControllerSettings.", "")}
    if engine == "monolithic":
        return run_case_monolithic(case.params, grid.stop_time, grid.step_size)
    if build is None:
        build = build_configuration(case.params)
    return run_case_fmu(case.params, build, grid.stop_time, grid.step_size)


# --- the sweep --------------------------------------------------------------------------------------------

@dataclass
class SweepResult:
    rows: list  # one dict per case, in case order (a sequence of dicts, stored compactly)
    computed: int  # cases run by this call
    cached: int  # cases taken from the cache
    builds: int  # configurations built by this call
    csv: Path | None = None


def _worker_case(index: int, params: dict, grid_dict: dict, engine: str, build: dict | None) -> tuple[int, dict]:
    grid = Grid(**grid_dict)
    try:
        return index, run_case(Case(index, params), grid, engine, build)
    except Exception as exc:  # noqa: BLE001 - a failed case is a row, not the end of the sweep
        return index, {"status": f"error: {type(exc).__name__}: {' '.join(str(exc).split())[:300]}"}


def _atomic_bytes(path: Path, data: bytes) -> None:
    """Write ``path`` whole or not at all (:func:`.cosim.atomic_write`, the tools' one atomic writer)."""
    from smartbeam.cosim.master import atomic_write

    with atomic_write(path, "wb") as f:
        f.write(data)


def _cache_write(path: Path, row: dict) -> None:
    """Write a finished row atomically (a kill mid-write leaves no half-written file)."""
    _atomic_bytes(path, json.dumps(row).encode())


def _cache_read(path: Path) -> dict | None:
    try:
        row = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return row if isinstance(row, dict) and "status" in row else None


#: Longest a sweep waits for the cluster to report progress before it checks every pending case itself [s].
POLL_S = 2.0
#: A case (or a build) not finished this long after its submission becomes an ``error`` row [s] (not cached).
CASE_TIMEOUT_S = 3600.0


def run_sweep(grid: Grid, out: str | Path, scheduler: str | None = None, engine: str = "fmu",
              workers: int | None = None, progress: bool = False, client=None, window: int | None = None,
              case_timeout: float = CASE_TIMEOUT_S) -> SweepResult:
    """Run every case of ``grid`` on Dask; write ``out/sweep.csv`` (and ``sweep.parquet`` with pyarrow).

    ``scheduler``: the address of an existing Dask scheduler; else a local cluster of ``workers`` processes
    (default: one per core), closed at the end. ``client``: an existing ``distributed.Client`` instead.

    The grid is walked lazily, one case at a time, and submission is bounded: at most ``window`` cases
    (default 64 per worker thread, at least 256) are on the cluster at a time, so the client holds nothing per
    case beyond its row (no list of cases, keys or configurations; the CSV is written as a stream), the first
    case is submitted as soon as the cluster is up, and each finished case is cached the moment it completes
    (rows with status ``error`` are not), so a killed sweep resumes where it was. Every wait is bounded
    (:data:`POLL_S`): a completion the client was not told of is found by asking each pending future its
    status, and a case running longer than ``case_timeout`` seconds becomes an ``error`` row. Cases with
    identical parameters run once. A sweep whose every case is cached starts no cluster.
    """
    from smartbeam.cosim.master import _Progress

    if engine not in ("fmu", "monolithic"):
        raise ValueError(f"engine = {engine!r} is invalid: must be fmu or monolithic")
    run = _Run(grid, Path(out), engine, window, case_timeout, _Progress if progress else None)
    own = cluster = None

    def connect():
        nonlocal client, own, cluster
        from dask.distributed import Client, LocalCluster

        if client is None:
            if scheduler:
                client = own = Client(scheduler, timeout="10s")
            else:
                import logging

                # the HTTP server on a free loopback port (not 8787, which another cluster may hold); the
                # workers' warnings silenced (cancelled tasks after Ctrl-C), their errors not
                cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                                       processes=True, dashboard_address="127.0.0.1:0", host="127.0.0.1",
                                       silence_logs=logging.ERROR)
                client = own = Client(cluster)
        run.cache.mkdir(parents=True, exist_ok=True)  # only now: a sweep that cannot start writes nothing
        return client

    try:
        run.execute(connect)
    finally:
        if own is not None:
            own.close()
        if cluster is not None:
            cluster.close()
    path = _write(run.out, grid, run.rows)
    return SweepResult(run.rows, run.computed, run.cached, run.built, path)


class _Rows:
    """The rows of a sweep in case order, compactly: each a tuple of :data:`COLUMNS` values (a column a row
    lacks is a marker), read back as a dict; cases with identical parameters share one tuple. A sequence of
    dicts to the caller (indexing, iteration, ``==`` with a list of dicts)."""

    _NONE = object()  # a column the row does not have

    def __init__(self, n: int):
        self._rows: list = [None] * n

    def pack(self, row: dict):
        if not set(row) <= _COLUMN_SET:
            return dict(row)  # not a row of this module's: kept as it is
        status = row.get("status")
        return tuple(sys.intern(status) if c == "status" and isinstance(status, str) and len(status) < 64
                     else row.get(c, self._NONE) for c in COLUMNS)

    def set(self, index: int, packed) -> None:
        self._rows[index] = packed

    def _dict(self, packed) -> dict:
        if packed is None or isinstance(packed, dict):
            return packed
        return {c: v for c, v in zip(COLUMNS, packed) if v is not self._NONE}

    def __len__(self) -> int:
        return len(self._rows)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self._dict(p) for p in self._rows[i]]
        return self._dict(self._rows[i])

    def __iter__(self):
        return (self._dict(p) for p in self._rows)

    def __eq__(self, other):
        try:
            return len(self) == len(other) and all(a == b for a, b in zip(self, other))
        except TypeError:
            return NotImplemented

    def __repr__(self) -> str:
        return f"<{len(self)} sweep rows>"


_COLUMN_SET = frozenset(COLUMNS)


class _Run:
    """One call of :func:`run_sweep`: the lazy walk of the grid, the window of submitted cases, the cache."""

    SCAN_MAX = 2000  # cases looked up in the cache between two looks at the cluster

    def __init__(self, grid: Grid, out: Path, engine: str, window: int | None, case_timeout: float, progress):
        import uuid

        self.grid, self.out, self.cache, self.engine = grid, out, out / "cache", engine
        self.window, self.case_timeout = window, case_timeout
        self.code = code_hash()
        self.total = n_cases(grid)
        self.rows = _Rows(self.total)
        self.cached = self.computed = self.built = 0
        self.bar = progress(self.total, "sweep") if progress else None
        self.token = uuid.uuid4().hex[:8]  # Dask keys unique to this call (one client may run many sweeps)
        # the constant part of every case key (:func:`case_key` gives the same keys)
        self._key_head = {"engine": engine, "stop": grid.stop_time, "step": grid.step_size, "code": self.code}
        # cases with identical parameters: only possible with explicit cases or a value listed twice; then the
        # row of each key run by this call is kept by key (what the cache has, and error rows it has not)
        lists = [*grid.beam.values(), *grid.controller.values()]
        self.ran: dict | None = {} if grid.cases or any(
            len({json.dumps(v, default=repr) for v in vs}) < len(vs) for vs in lists) else None

    def key(self, params: dict) -> str:
        text = json.dumps({"params": params, **self._key_head}, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:20]

    def _progress(self) -> None:
        if self.bar is not None:
            self.bar.update(self.done)

    def execute(self, connect) -> None:
        """Walk the grid; ``connect()`` gives the client, called at the first case not in the cache."""
        import queue

        self.done = 0
        cases = _submission_order(self.grid, self.engine == "fmu")
        exhausted = False
        client = None
        conf_of = _Configurations(self.code) if self.engine == "fmu" else None
        grid_dict = asdict(self.grid)
        waiting: dict[str, list[int]] = {}  # key of a submitted case -> indices of the cases with its parameters
        pending: dict = {}  # future -> (key, configuration key, submitted at)
        builds: dict[str, list] = {}  # configuration -> [build future, submitted cases not finished]
        idle: dict[str, object] = {}  # configurations no pending case needs: LRU, at most BUILDS_IDLE kept
        completed: "queue.Queue" = queue.Queue()  # futures, put by their done callbacks (run by the client)
        window = self.window
        try:
            while True:
                scanned = 0
                while not exhausted and (window is None or len(pending) < window) and \
                        (not pending or scanned < self.SCAN_MAX):
                    try:
                        index, params = next(cases)
                    except StopIteration:
                        exhausted = True
                        break
                    scanned += 1
                    key = self.key(params)
                    if key in waiting:  # the same parameters as a submitted case
                        waiting[key].append(index)
                        self.computed += 1
                        continue
                    if self.ran is not None and key in self.ran:  # ... as a case this call ran
                        self.rows.set(index, self.ran[key])
                        self.computed += 1
                        self.done += 1
                        self._progress()
                        continue
                    row = _cache_read(self.cache / f"{key}.json")
                    if row is not None:
                        self.rows.set(index, self.rows.pack(row))
                        self.cached += 1
                        self.done += 1
                        self._progress()
                        continue
                    if client is None:
                        client = connect()
                        if window is None:
                            threads = sum((client.nthreads() or {}).values()) or 1
                            window = max(256, 64 * threads)
                    build = None
                    conf = conf_of(params) if conf_of is not None else None
                    if conf is not None:
                        entry = builds.get(conf)
                        if entry is None:
                            fut = idle.pop(conf, None)
                            if fut is None:
                                fut = client.submit(build_configuration, params,
                                                    key=f"build-{conf}-{self.token}-{self.built}", pure=False)
                                self.built += 1
                            entry = builds[conf] = [fut, 0]
                        entry[1] += 1
                        build = entry[0]
                    f = client.submit(_worker_case, 0, params, grid_dict, self.engine, build,
                                      key=f"case-{key}-{self.token}", pure=False)
                    pending[f] = (key, conf, time.monotonic())
                    waiting[key] = [index]
                    self.computed += 1
                    f.add_done_callback(completed.put)
                if not pending:
                    if exhausted:
                        break
                    continue
                finished = set()
                try:
                    finished.add(completed.get(timeout=POLL_S if exhausted or len(pending) >= window else 0.0))
                    while True:
                        finished.add(completed.get_nowait())
                except queue.Empty:
                    pass
                finished &= pending.keys()
                now = time.monotonic()
                if not finished and (exhausted or len(pending) >= window):
                    # a completion the client was not told of, or a case that hangs
                    finished = {f for f in pending if f.status in ("finished", "error", "cancelled")
                                or now - pending[f][2] > self.case_timeout}
                for f in finished:
                    self._finish(f, pending.pop(f), waiting, builds, idle)
        finally:
            for f in pending:
                f.cancel()
            for fut in [*(e[0] for e in builds.values()), *idle.values()]:
                fut.cancel()
            if self.bar is not None:
                self.bar.close()

    def _finish(self, f, entry, waiting, builds, idle) -> None:
        key, conf, _ = entry
        row = None
        try:
            if f.status == "finished":
                _, row = f.result(timeout=POLL_S * 10)
            elif f.status == "error":
                exc = f.exception(timeout=POLL_S * 10)
                row = {"status": f"error: {type(exc).__name__}: {' '.join(str(exc).split())[:300]}"}
        except Exception as exc:  # noqa: BLE001 - the result did not arrive in time: an error row
            row = {"status": f"error: result not received ({type(exc).__name__})"}
        if row is None:
            row = {"status": f"error: not finished within {self.case_timeout:g} s (or cancelled)"}
            f.cancel()
        f.release()
        if not str(row.get("status", "")).startswith("error"):
            _cache_write(self.cache / f"{key}.json", row)
        packed = self.rows.pack(row)
        indices = waiting.pop(key)
        for index in indices:
            self.rows.set(index, packed)
        if self.ran is not None:
            self.ran[key] = packed
        self.done += len(indices)
        if conf is not None:
            e = builds[conf]
            e[1] -= 1
            if e[1] == 0:  # no submitted case needs it: kept a while for the next (few builds are released)
                del builds[conf]
                idle[conf] = e[0]
                while len(idle) > BUILDS_IDLE:
                    idle.pop(next(iter(idle))).release()
        self._progress()


#: Builds no submitted case needs that stay on the cluster for cases still to come (a configuration's cases
#: are submitted one after the other: a build is released soon after its last case, at most this many kept).
BUILDS_IDLE = 4


def _write(out: Path, grid: Grid, rows) -> Path:
    """``sweep.csv`` written as a stream (through a temporary file, replaced atomically), and
    ``sweep.parquet`` with pyarrow."""
    names = grid.varied
    path = out / "sweep.csv"
    out.mkdir(parents=True, exist_ok=True)
    from smartbeam.cosim.master import atomic_write

    with atomic_write(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([*names, *COLUMNS])
        for case, row in zip(iter_cases(grid), rows):
            w.writerow([case.params.get(n, "") for n in names] + ["" if row.get(c) is None else row.get(c)
                                                                   for c in COLUMNS])
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return path
    table = {n: [c.params.get(n) for c in iter_cases(grid)] for n in names}
    table.update({col: [row.get(col) for row in rows] for col in COLUMNS})
    sink = pa.BufferOutputStream()
    pq.write_table(pa.table(table), sink)
    _atomic_bytes(out / "sweep.parquet", sink.getvalue().to_pybytes())
    return path


# --- plots -------------------------------------------------------------------------------------------------

def _numeric(values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _save_figure(fig, path: Path) -> None:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, dpi=110, format="png")
    _atomic_bytes(path, buf.getvalue())


def plot_sweep(out: str | Path, grid: Grid, rows: list[dict]) -> list[Path]:
    """The sweep's figures (PNG in ``out``): with ``piezo_start`` varied, the placement curve -- each metric
    against the patch position, one line per control law (and patch length); with two numeric parameters
    varied, a heatmap of ``integral_w2`` over them (the others at their first value)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    out = Path(out)
    figures = []
    if "piezo_start" in grid.varied:
        metrics = [("integral_w2", "∫w² dt [m²s]"), ("settling_time_s", "2 % settling [s]"),
                   ("hsv_mode1", "mode-1 Hankel s.v."), ("peak_voltage", "peak |u| [V]")]
        others = [n for n in grid.varied if n != "piezo_start"]
        fig, axes = plt.subplots(len(metrics), 1, figsize=(8, 2.4 * len(metrics)), sharex=True)
        groups: dict = {}
        for case, row in zip(iter_cases(grid), rows):
            if row.get("status") != "ok" or "piezo_start" not in case.params:
                continue
            label = ", ".join(f"{n}={case.params[n]}" for n in others if n in case.params) or "all"
            groups.setdefault(label, []).append((case.params["piezo_start"], row))
        for ax, (key, name) in zip(axes, metrics):
            for label, pts in sorted(groups.items()):
                pts.sort(key=lambda p: p[0])
                xs = [p for p, r in pts if r.get(key) is not None]
                ys = [r[key] for _, r in pts if r.get(key) is not None]
                if xs:
                    ax.plot(xs, ys, marker="o", ms=3, lw=1, label=label)
            ax.set_ylabel(name, fontsize=8)
            if key in ("integral_w2", "hsv_mode1"):
                ax.set_yscale("log")
        axes[0].legend(fontsize=6, ncol=2)
        axes[-1].set_xlabel("patch start x_s [m] (unsettled or refused cases left out)")
        fig.tight_layout()
        figures.append(out / "placement.png")
        _save_figure(fig, figures[-1])
        plt.close(fig)
    numeric = [n for n in grid.varied if not grid.cases and _numeric((grid.beam | grid.controller)[n])]
    if len(numeric) >= 2:
        a, b = numeric[:2]
        va, vb = (grid.beam | grid.controller)[a], (grid.beam | grid.controller)[b]
        first = {n: (grid.beam | grid.controller)[n][0] for n in grid.varied if n not in (a, b)}
        Z = np.full((len(vb), len(va)), np.nan)
        ia, ib = {v: i for i, v in reversed(list(enumerate(va)))}, {v: i for i, v in reversed(list(enumerate(vb)))}
        for case, row in zip(iter_cases(grid), rows):
            if all(case.params[n] == v for n, v in first.items()) and row.get("integral_w2") is not None:
                Z[ib[case.params[b]], ia[case.params[a]]] = row["integral_w2"]
        fig, ax = plt.subplots(figsize=(6, 4.5))
        im = ax.imshow(np.log10(Z), origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(va)), [f"{v:g}" for v in va], fontsize=7)
        ax.set_yticks(range(len(vb)), [f"{v:g}" for v in vb], fontsize=7)
        ax.set_xlabel(a)
        ax.set_ylabel(b)
        ax.set_title("log10 ∫w² dt" + (f" ({', '.join(f'{n}={v}' for n, v in first.items())})" if first else ""),
                     fontsize=8)
        fig.colorbar(im, ax=ax)
        fig.tight_layout()
        figures.append(out / "heatmap.png")
        _save_figure(fig, figures[-1])
        plt.close(fig)
    return figures
