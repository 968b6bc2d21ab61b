"""One case of a sweep: its parameters split into a build and run-time settings, the build of its
configuration, its run (monolithic, or through the standalone C FMUs) and its row's metrics.

**Engines.** ``fmu``: the case runs as a co-simulation of the standalone C FMUs built for its
configuration (:mod:`smartbeam.export.standalone`: the build is a Dask task whose FMU files travel to the
workers that need them; each worker thread keeps one :class:`~smartbeam.cosim.master.CoSimulation` per build
and reuses its instances, ``fmi2Reset``, across cases). ``monolithic``: the same design and the same exact
plant stepping in one process (:func:`smartbeam.design.compensator.simulate`). The two agree to round-off
(tested to 1e-9).

A case's *configuration* is everything that needs its own build: the beam parameters and the design
settings; ``control_law``, ``reduction_method``, ``direct_gain`` and ``enabled`` are chosen on the
controller FMU at run time.
"""
from __future__ import annotations

import atexit
import json
import math
import shutil
import tempfile
import threading
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

from smartbeam.runtime.config import ControllerSettings, SmartBeamConfig, flat_names, reference_config
from smartbeam.runtime.fem import natural_frequencies
from smartbeam.runtime.interface import per_pair_names, split_parameters, start_values
from smartbeam.design.analysis import integrated_squared, settling_time
from smartbeam.design.compensator import DirectFeedback, closed_loop_poles, simulate
from smartbeam.design.laws import design_law
from smartbeam.design.placement import placement_measures
from smartbeam.design.reduction import DroppedModeWarning, reduce_model
from smartbeam.export.pythonfmus import build_records, check_design_size
from smartbeam.export.standalone import build_standalone
from smartbeam.cosim.master import CoSimulation, CosimError
from smartbeam.studies.sweep.cache import configuration_key
from smartbeam.studies.sweep.grid import RUNTIME_CONTROLLER, Case, Grid

__all__ = ["Configurations", "run_case", "run_case_monolithic", "run_case_fmu", "build_configuration",
           "worker_case", "WORKER_SIMS_MAX"]

def _split_design(params: dict):
    """``(config, settings)`` of a case: what its build depends on (the interface's one rule,
    :func:`~smartbeam.runtime.interface.split_parameters`). Raises ValueError for an invalid one."""
    beam, design, _ = split_parameters(params)
    config = SmartBeamConfig.from_parameters(beam, reference_config(2))
    return config, replace(ControllerSettings(), **design)


def _split_runtime(params: dict, settings) -> dict:
    """The run-time controller parameters of a case with design ``settings``; ValueError if invalid."""
    _, _, given = split_parameters(params)
    start = start_values("AvcController", settings)  # what the FMU built for these settings starts from
    runtime = {name: given.get(name, start[name]) for name in RUNTIME_CONTROLLER}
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


class Configurations:
    """Called with a case's parameters: its configuration key (:func:`~.cache.configuration_key`), or None for
    an invalid case. Computed when the case is submitted, from a bounded memo of the designs seen (the beam
    and the design settings of a case; its run-time parameters are checked per case, which is cheap).

    Parameters
    ----------
    code : str
        :func:`~.cache.code_hash`'s hash, part of every configuration key.
    """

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


def _metrics(config, r, w0: float) -> dict:
    """The row's figures of a run; with several pairs the peak voltage is the largest over the actuators and the
    actuator energy their sum."""
    ts = settling_time(r["time"], r["tip_displacement"], w0)
    u = [c for c in r.dtype.names if c.startswith("actuator_voltage")]
    return {"settling_time_s": ts if np.isfinite(ts) else None,
            "integral_w2": integrated_squared(r["time"], r["tip_displacement"]),
            "peak_voltage": max(float(np.abs(r[c]).max()) for c in u),
            "actuator_energy": sum(integrated_squared(r["time"], r[c]) for c in u)}


def _base_row(config) -> dict:
    f = natural_frequencies(config, 3)
    row = {"f1_hz": float(f[0]), "f2_hz": float(f[1]) if len(f) > 1 else None,
           "f3_hz": float(f[2]) if len(f) > 2 else None}
    row.update(placement_measures(config))
    return row


def _stability(config, settings, runtime, designs: dict | None):
    """``(retained modes, stable, max pole radius, compensator)`` of the case's law: from the build record when
    ``designs`` is given (compensator None), else designed here."""
    law, method = runtime["control_law"], runtime["reduction_method"]
    if law == "direct":
        g = runtime["direct_gain"]
        radius = float(np.abs(closed_loop_poles(config, DirectFeedback(g, settings.sample_period,
                                                                       settings.voltage_limit))).max())
        return "", radius < 1, radius, None
    if designs is not None:
        d = designs[method]
        rec = d["laws"][law]
        if rec.get("compensator") is None:  # the build could not design it: the monolithic engine's invalid row
            raise ValueError(rec.get("error", "no design"))
        return " ".join(map(str, d["retained_modes"])), rec["stable"], rec["max_closed_loop_pole"], None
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
    """One case with the monolithic engine (the design and the plant of the FMUs, in one process).

    Parameters
    ----------
    params : dict
        The case's parameters (beam, design settings and run-time ones), by name.
    stop_time, step_size : float
        The run's stop time and step [s].

    Returns
    -------
    dict
        The row: the result columns and ``status`` (``ok``, ``refused: ...`` or ``invalid: ...``).
    """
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
    """Build the standalone pair for a case's configuration; return the FMU files' bytes and the records.

    Parameters
    ----------
    params : dict
        A case's parameters (its beam and design settings count).

    Returns
    -------
    dict
        ``files`` (model name -> FMU bytes), ``designs`` and ``stamp`` (from the build records); or
        ``invalid`` (why the design refuses the configuration).
    """
    config, settings, _ = _split(params)
    try:
        records = build_records(config, settings)
    except ValueError as exc:  # a configuration the design refuses: its cases become invalid rows
        return {"invalid": " ".join(str(exc).split())}
    with tempfile.TemporaryDirectory(prefix="smartbeam_sweep_build_") as tmp:
        built = build_standalone(tmp, records, check=False, verbose=False, models=("SmartBeam", "AvcController"),
                                 standards=("2.0",), windows=False)  # (a sweep loads this platform's library)
        files = {m: Path(p).read_bytes() for m, p in built.items()}
    return {"files": files, "designs": records["AvcController"]["designs"],
            "stamp": records["AvcController"]["stamp"] + records["SmartBeam"]["stamp"]}


#: Each thread's own FMU instances: build stamp -> (folder, CoSimulation), in LRU order. A multi-threaded
#: Dask worker runs cases at the same time; a thread evicts only its own entries (never an instance another
#: thread is running) and keeps at most WORKER_SIMS_MAX.
_THREAD = threading.local()
#: Every thread's cache, for the exit handler.
_ALL_CACHES: list[dict] = []
_CACHES_LOCK = threading.Lock()
WORKER_SIMS_MAX = 8


def _close(entry) -> None:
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
    """One case through the standalone FMUs of its configuration (instances reused across cases).

    Parameters
    ----------
    params : dict
        The case's parameters, by name.
    build : dict
        :func:`build_configuration`'s result for the case's configuration.
    stop_time, step_size : float
        The run's stop time and communication step [s].

    Returns
    -------
    dict
        The row: the result columns and ``status`` (``ok``, ``refused: ...``, ``invalid: ...`` or
        ``error: ...``).
    """
    config, settings, runtime = _split(params)
    if "invalid" in build:
        return {"status": "invalid: " + build["invalid"]}
    row = _base_row(config)
    try:
        retained, stable, radius, _ = _stability(config, settings, runtime, build["designs"])
    except ValueError as exc:  # a law the build could not design for this beam
        return {"status": "invalid: " + " ".join(str(exc).split())}
    row.update(retained_modes=retained, stable=stable, max_pole_radius=radius)
    if not stable:  # the controller FMU refuses it (tested in tests/test_standalone.py); the same row as monolithic
        row["status"] = _refused(runtime, radius)
        return row
    cs = _simulation(build)
    ctrl = {"control_law": runtime["control_law"], "reduction_method": runtime["reduction_method"],
            **{name: runtime["direct_gain"] for name in per_pair_names("direct_gain", config.n_pairs)},
            "enabled": runtime["enabled"]}  # (several pairs: the case's direct gain on every pair)
    try:
        r = cs.run(stop_time, step_size, controller_parameters=ctrl)
    except CosimError as exc:  # not expected for a stable design: reported, and not cached
        row["status"] = "error: " + " ".join(str(exc).split("FMU log:")[-1].split())[:300]
        return row
    row.update(_metrics(config, r, config.experiment.initial_tip_displacement))
    row["status"] = "ok"
    return row


def run_case(case: Case, grid: Grid, engine: str = "fmu", build: dict | None = None) -> dict:
    """The row of one case (an invalid case gives a row whose status says why).

    Parameters
    ----------
    case : Case
        The case.
    grid : Grid
        The sweep's grid (its stop time and step size).
    engine : str, optional
        ``"fmu"`` or ``"monolithic"``.
    build : dict, optional
        The FMU engine's build of the case's configuration (:func:`build_configuration`; default: built
        here).

    Returns
    -------
    dict
        The row.
    """
    try:
        _split(case.params)
    except (ValueError, TypeError) as exc:
        return {"status": "invalid: " + flat_names(" ".join(str(exc).split())).replace("ControllerSettings.", "")}
    if engine == "monolithic":
        return run_case_monolithic(case.params, grid.stop_time, grid.step_size)
    if build is None:
        build = build_configuration(case.params)
    return run_case_fmu(case.params, build, grid.stop_time, grid.step_size)


def worker_case(index: int, params: dict, grid_dict: dict, engine: str, build: dict | None) -> tuple[int, dict]:
    """``(index, row)`` of one case (the Dask task of :func:`~.scheduler.run_sweep`): a failed case is an
    ``error`` row, not an exception.

    Parameters
    ----------
    index : int
        The case's index in the grid.
    params : dict
        The case's parameters.
    grid_dict : dict
        The grid's fields (:class:`~.grid.Grid` as a dict).
    engine : str
        ``"fmu"`` or ``"monolithic"``.
    build : dict or None
        The build of the case's configuration, or None (:func:`run_case`).

    Returns
    -------
    tuple of int and dict
        ``index`` and the row.
    """
    grid = Grid(**grid_dict)
    try:
        return index, run_case(Case(index, params), grid, engine, build)
    except Exception as exc:  # noqa: BLE001 - a failed case is a row, not the end of the sweep
        return index, {"status": f"error: {type(exc).__name__}: {' '.join(str(exc).split())[:300]}"}

