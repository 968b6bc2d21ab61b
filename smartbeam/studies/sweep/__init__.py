"""Design studies at scale: sweeps of co-simulations on Dask (``smartbeam sweep``).

A grid (TOML) lists, under ``[beam]`` and ``[controller]``, the values to take for any beam FMU parameter
and any controller setting; the sweep is their full factorial (or the explicit ``[[case]]`` list). Each
case gives one row of ``sweep.csv``: the varied parameters, the first three natural frequencies, the
retained modes, the closed loop's stability with the full plant and its largest pole modulus, the
release's 2 % settling time, ``∫w² dt``, the peak voltage, the actuator energy ``∫u² dt``, a status,
and a placement measure of the first three modes (:func:`~smartbeam.design.placement.placement_measures`,
Hać & Liu 1993).

The modules, by job:

* :mod:`.grid`: the grid (:class:`Grid`, :func:`load_grid`, every value checked) and its cases, in case
  order (:func:`iter_cases`, :func:`expand`) or in submission order;
* :mod:`.cases`: one case -- its parameters split into a build and run-time settings, the build of its
  configuration, its run with the ``fmu`` or the ``monolithic`` engine (they agree to round-off) and its
  metrics, and each worker thread's FMU instances;
* :mod:`.cache`: the code hash, the keys of configurations and cases, the cached rows;
* :mod:`.scheduler`: :func:`run_sweep` on Dask (a local cluster or an existing one), lazy and bounded;
* :mod:`.results`: the rows, ``sweep.csv`` and ``sweep.parquet``;
* :mod:`.plots`: :func:`plot_sweep`;
* :mod:`.study`: :func:`sweep_study`, the whole study (``smartbeam sweep``): the sweep, its figures and
  its summary.
"""
from __future__ import annotations

from smartbeam.design.placement import placement_measures
from smartbeam.studies.sweep.cache import case_key, code_hash, configuration_key
from smartbeam.studies.sweep.cases import build_configuration, run_case, run_case_fmu, run_case_monolithic
from smartbeam.studies.sweep.grid import (MAX_SAMPLES, RUNTIME_CONTROLLER, Case, Grid, expand, iter_cases,
                                          load_grid, n_cases)
from smartbeam.studies.sweep.plots import plot_sweep
from smartbeam.studies.sweep.results import COLUMNS, SweepResult
from smartbeam.studies.sweep.scheduler import BUILDS_IDLE, CASE_TIMEOUT_S, POLL_S, run_sweep
from smartbeam.studies.sweep.study import SweepStudy, sweep_study

__all__ = ["Grid", "Case", "load_grid", "expand", "iter_cases", "n_cases", "run_case", "run_case_monolithic",
           "run_case_fmu", "build_configuration", "run_sweep", "placement_measures", "plot_sweep", "code_hash",
           "configuration_key", "case_key", "COLUMNS", "RUNTIME_CONTROLLER", "MAX_SAMPLES", "SweepResult",
           "POLL_S", "CASE_TIMEOUT_S", "BUILDS_IDLE", "SweepStudy", "sweep_study"]
