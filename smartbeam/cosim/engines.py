"""Run the closed loop in engines other than our FMPy master.

* :func:`run_libcosim` -- the OSP co-simulation engine (``libcosimpy``), from
  ``SmartBeamAVC.ssp`` or from the two FMUs wired by hand.
* :func:`run_fmpy_ssp` -- ``fmpy.ssp.simulation.simulate_ssp`` on ``SmartBeamAVC.ssp``.
* :func:`run_container` -- ``fmpy.simulate_fmu`` on the container ``SmartBeamAVC.fmu``.
* :func:`run_mounted_ssp` -- ``SmartBeamOnSupport.ssp`` in our master
  (:func:`smartbeam.cosim.mounted.run_mounted`), ``simulate_ssp`` or libcosim.

Each returns a structured array with ``time`` and the fields of our master's
result (:meth:`smartbeam.cosim.master.CoSimulation.run`): ``tip_displacement``,
``tip_velocity``, ``sensor_voltage``, ``actuator_voltage``, with the same
meaning at the same ``time``, so results compare row by row.

Exchange order. All three engines, like our master, are Jacobi-type fixed-step
masters: at every communication point each FMU's inputs get the other's
outputs of that point, then both step. The controller's output at ``t_k``
depends only on samples before ``t_k``, so no engine has to
iterate and all of them give the same sequence. What differs, and is
handled here, is bookkeeping:

* libcosim's time-series observer records after every step, so its series
  starts at ``t_1 = h`` (no row for ``t = 0``); times are integer nanoseconds.
* ``simulate_ssp`` labels the outputs *after* the step ``[t_k, t_k + h]`` with
  ``t_k``: they are the values at ``t_{k+1}`` and are relabelled here. It
  accumulates ``time += h`` and may run one step past ``stop_time`` (dropped).
  It starts every connector at 0 instead of the FMUs' initial outputs (our
  loop's initial sensor voltage and command are both 0, so this is exact for
  the reference experiment; :func:`run_fmpy_ssp` checks it). It ignores the
  SSD's parameter bindings (they are passed here explicitly). The disturbance
  comes from the SSP's ``disturbance`` component, like the other connections
  (a system input would reach the beam one step late in ``simulate_ssp``).
"""
from __future__ import annotations

import math
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
from fmpy import read_model_description, simulate_fmu
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter, ParameterSet

# Before any FMU is loaded (see smartbeam.cosim.master).
from smartbeam.cosim.master import CosimError, CoSimulation  # (imports numpy, scipy, control, pythonfmu first)
from smartbeam.cosim.mounted import MOUNTED_COLUMNS, column_name, run_mounted
from smartbeam.export.archives import check_archive, safe_extract
from smartbeam.export.ssp import COMPONENTS, read_base_step, read_parameter_sets, validate_ssp
from smartbeam.runtime.interface import RESULT_COLUMNS, component_connections, pairs_of, result_columns
from smartbeam.runtime.source import SIGNALS, signal

__all__ = ["run_libcosim", "run_fmpy_ssp", "run_container", "run_mounted_ssp", "FIELDS"]

FIELDS = RESULT_COLUMNS  # from the interface description (one pair; result_columns(p) for p)


def _source(field: str) -> str:
    """The component a result column comes from: the controller's command(s), the beam's outputs."""
    return "controller" if field.startswith("actuator_voltage") else "beam"
_NS_PER_S = 1_000_000_000


def _steps(stop_time: float, step_size: float) -> int:
    if not (math.isfinite(step_size) and step_size > 0):
        raise ValueError(f"step_size = {step_size!r} s is invalid: must be a finite number > 0")
    if not (math.isfinite(stop_time) and stop_time > 0):
        raise ValueError(f"stop_time = {stop_time!r} s is invalid: must be a finite number > 0")
    n = round(stop_time / step_size)
    if abs(n * step_size - stop_time) > 1e-9 * stop_time:
        raise ValueError(f"stop_time = {stop_time!r} s is not a multiple of step_size = {step_size!r} s")
    return n


def _result(time: np.ndarray, columns: dict[str, np.ndarray], n_pairs: int = 1) -> np.ndarray:
    fields = result_columns(n_pairs)
    out = np.zeros(len(time), dtype=[("time", float)] + [(f, float) for f in fields])
    out["time"] = time
    for f in fields:
        out[f] = columns[f]
    return out


# --- libcosim -----------------------------------------------------------------

def _checked_ssp(ssp: str | Path) -> Path:
    """``ssp``, after :func:`~smartbeam.export.ssp.validate_ssp` found nothing wrong with it."""
    problems = validate_ssp(ssp)
    if problems:
        raise CosimError(f"{Path(ssp).name} is not the closed loop it should be: " + "; ".join(problems))
    return Path(ssp)


def _libcosim_from_ssp(ssp: str | Path, step_size: float):
    """libcosim's execution of the checked archive ``ssp``, whose OSP base step must be ``step_size``."""
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimExecution import CosimExecution

    base = read_base_step(ssp)
    if base is not None and abs(base - step_size) > 1e-15:
        raise ValueError(f"step_size = {step_size!r} s differs from the SSP's OSP baseStepSize = {base!r} s")
    try:
        return CosimExecution.from_ssp_file(str(Path(ssp).resolve()))
    except AssertionError:
        raise CosimError(f"libcosim could not load {Path(ssp).name}: {get_last_error_message()}") from None


def run_libcosim(stop_time: float = 10.0, step_size: float = 1e-3, ssp: str | Path | None = None,
                 beam_fmu: str | Path | None = None, controller_fmu: str | Path | None = None,
                 tip_force: Callable[[float], float] | None = None,
                 disturbance: dict | None = None) -> np.ndarray:
    """The closed loop in libcosim: from ``ssp`` or from the two FMUs wired here.

    With ``ssp`` the archive is checked (:func:`~smartbeam.export.ssp.validate_ssp`)
    and loaded as it is, with its parameter sets and OSP fixed-step
    algorithm; ``step_size`` must equal its ``baseStepSize``; ``disturbance``
    sets parameters of its ``disturbance`` component (``amplitude``,
    ``frequency``, ``start_time``, ``duration``). Without, ``beam_fmu`` and
    ``controller_fmu`` are added as local slaves and connected in code, and
    ``tip_force(t)`` [N] is set into ``beam.tip_force`` before each step by an
    override manipulator.

    Returns the result at ``t_1 .. t_n`` (libcosim records after each step).

    Parameters
    ----------
    stop_time : float, optional
        [s].
    step_size : float, optional
        The communication step [s]: a whole number of nanoseconds.
    ssp : path-like, optional
        The closed loop's SSP archive.
    beam_fmu, controller_fmu : path-like, optional
        The FMUs, without ``ssp``.
    tip_force : callable, optional
        ``tip_force(t) -> F`` [N], without ``ssp``.
    disturbance : dict, optional
        Parameters of the SSP's ``disturbance`` component, with ``ssp``.

    Returns
    -------
    numpy structured array
        Fields ``time`` and the result columns.

    Raises
    ------
    ValueError
        If the step is not a whole number of nanoseconds, or the arguments mix the two ways.
    CosimError
        If the archive fails its checks or libcosim fails.
    """
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    n = _steps(stop_time, step_size)
    h_ns = round(step_size * _NS_PER_S)
    if abs(h_ns / _NS_PER_S - step_size) > 1e-15 * max(step_size, 1.0):
        raise ValueError(f"step_size = {step_size!r} s is not a whole number of nanoseconds (libcosim's time unit)")
    log_output_level(CosimLogLevel.WARNING)
    tmp = Path(tempfile.mkdtemp(prefix="smartbeam_libcosim_"))
    try:
        if ssp is not None:
            if tip_force is not None:
                raise ValueError("with ssp the disturbance is the SSP's own component: give its parameters as "
                                 "disturbance={...}, or wire the FMUs here (beam_fmu=, controller_fmu=)")
            _checked_ssp(ssp)  # first: nothing else reads a file that has not passed
            ex = _libcosim_from_ssp(ssp, step_size)
            index = {s.name.decode(): s.index for s in ex.slave_infos()}
        else:
            if beam_fmu is None or controller_fmu is None:
                raise ValueError("run_libcosim needs ssp, or both beam_fmu and controller_fmu")
            ex = CosimExecution.from_step_size(h_ns)
            index = {}
            for name, fmu in (("beam", beam_fmu), ("controller", controller_fmu)):
                if not Path(fmu).is_file():
                    raise CosimError(f"FMU not found: {fmu}")
                index[name] = ex.add_local_slave(CosimLocalSlave(fmu_path=str(Path(fmu).resolve()),
                                                                 instance_name=name))
                if index[name] < 0:
                    raise CosimError(f"libcosim could not load {fmu}: {get_last_error_message()}")
        vr = {name: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for name, i in index.items()}
        n_pairs = pairs_of(vr["beam"])
        fields = result_columns(n_pairs)
        for name, value in (disturbance or {}).items():
            if ssp is None or name not in vr["disturbance"]:
                raise ValueError(f"disturbance parameter {name!r}: the SSP's source has "
                                 f"{', '.join(k for k in vr.get('disturbance', {}) if k != 'tip_force')}")
            ex.real_initial_value(index["disturbance"], vr["disturbance"][name], float(value))
        if ssp is None:
            for a, av, b, bv in component_connections(feedback_only=True, n_pairs=n_pairs):
                ex.connect_real_variables(index[a], vr[a][av], index[b], vr[b][bv])
        obs = CosimObserver.create_time_series()
        ex.add_observer(obs)
        for f in fields:
            obs.start_time_series(index[_source(f)], vr[_source(f)][f], CosimVariableType.REAL)
        if tip_force is None:
            ok = ex.step(n)
        else:
            manip = CosimManipulator.create_override()
            ex.add_manipulator(manip)
            b, f_vr = index["beam"], vr["beam"]["tip_force"]
            ok = True
            for k in range(n):
                manip.slave_real_values(b, [f_vr], [float(tip_force(k * step_size))])  # at t_k = k h, as ours
                if not ex.step(1):
                    ok = False
                    break
        if not ok:  # e.g. an FMU refused a parameter: its doStep returned fmi2Discard
            raise CosimError(f"libcosim step failed: {get_last_error_message()}")
        cols, time = {}, None
        for f in fields:
            t_ns, steps, values = obs.time_series_real_samples(index[_source(f)], vr[_source(f)][f], 1, n)
            if len(values) != n or list(steps) != list(range(1, n + 1)):
                raise CosimError(f"libcosim returned {len(values)} samples of {f}, expected {n}")
            cols[f] = np.asarray(values, dtype=float)
            time = np.asarray(t_ns, dtype=np.int64) / _NS_PER_S
        assert time is not None  # fields is not empty
        return _result(time, cols, n_pairs)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


# --- FMPy simulate_ssp ------------------------------------------------------------

def _fmpy_parameter_set(sets: dict):
    """The SSD's parameter sets ``sets`` as the ParameterSet ``simulate_ssp`` applies (it ignores the SSD's)."""
    pset = ParameterSet(name="reference")
    for comp, params in sets.items():
        for name, (typ, value) in params.items():
            if typ == "Real":
                v = float(value)
            elif typ == "Integer":
                v = int(value)
            elif typ == "Boolean":
                # simulate_ssp sets a Boolean as `value != 0.0`: the literal "false" would become true.
                v = 1.0 if value.strip().lower() in ("true", "1") else 0.0
            else:
                raise ValueError(f"{comp}.{name}: parameter type {typ} is not supported by simulate_ssp")
            pset.parameters.append(Parameter(name=f"{comp}.{name}", type=typ, value=v))
    return pset


def _source_signal(params: dict[str, tuple[str, str]]):
    """The signal a source component's parameter set ``{name: (type, value)}`` gives, as a function of time."""
    kw: dict = {}
    for name, (typ, value) in params.items():
        if name == "signal":
            kw["kind"] = SIGNALS[int(value) - 1]
        else:
            kw[name] = int(value) if typ == "Integer" else float(value)
    return signal(**kw)


def _check_zero_start(sets: dict, resources: Path, step_size: float) -> int:
    """Raise unless the FMUs' initial sensor voltages, commands and force are 0 (where simulate_ssp starts them);
    return the number of sensor/actuator pairs."""
    with CoSimulation(resources / COMPONENTS["beam"], resources / COMPONENTS["controller"]) as cs:
        r = cs.run(step_size, step_size, {k: v for k, (_, v) in sets["beam"].items()},
                   {k: v for k, (_, v) in sets["controller"].items()})  # one step: the t_0 values
        n_pairs = cs.n_pairs
    f0 = _source_signal(sets["disturbance"])(0.0)
    start = {c: float(r[c][0]) for c in result_columns(n_pairs) if c.startswith(("sensor_", "actuator_"))}
    if any(v != 0.0 for v in start.values()) or f0 != 0.0:
        raise CosimError("simulate_ssp starts its connectors at 0, but the FMUs start at "
                         + ", ".join(f"{c} = {v!r} V" for c, v in start.items())
                         + f", tip_force = {f0!r} N: its first step is not the closed loop's")
    return n_pairs


def run_fmpy_ssp(ssp: str | Path, stop_time: float = 10.0, step_size: float = 1e-3,
                 disturbance: dict | None = None) -> np.ndarray:
    """The closed loop of ``ssp`` run by FMPy's ``simulate_ssp``, relabelled to our master's times.

    ``disturbance`` sets parameters of the SSP's ``disturbance`` component
    (``amplitude``, ``frequency``, ``start_time``, ``duration``). The archive is
    checked first (:func:`~smartbeam.export.ssp.validate_ssp`).

    Returns the result at ``t_1 .. t_n``.

    Parameters
    ----------
    ssp : path-like
        The closed loop's SSP archive.
    stop_time : float, optional
        [s].
    step_size : float, optional
        The communication step [s].
    disturbance : dict, optional
        Parameters of the SSP's ``disturbance`` component.

    Returns
    -------
    numpy structured array
        Fields ``time`` and the result columns.

    Raises
    ------
    CosimError
        If the archive is not the closed loop or not a safe, readable archive
        (:func:`~smartbeam.export.ssp.validate_ssp`), or the run's first step would
        not be exact: the FMUs' initial outputs are not the zeros
        ``simulate_ssp`` starts its connectors at.
    """
    ssp = _checked_ssp(ssp)
    n = _steps(stop_time, step_size)
    sets = read_parameter_sets(ssp)
    for name, value in (disturbance or {}).items():
        if name not in sets["disturbance"]:
            raise ValueError(f"disturbance parameter {name!r}: the SSP's source has {', '.join(sets['disturbance'])}")
        sets["disturbance"][name] = ("Real", repr(float(value)))
    with tempfile.TemporaryDirectory(prefix="smartbeam_ssp_") as tmp:
        safe_extract(ssp, tmp, f"SSP {ssp.name}")  # checked by validate_ssp: never raises here
        n_pairs = _check_zero_start(sets, Path(tmp) / "resources", step_size)
    raw = simulate_ssp(str(ssp), stop_time=stop_time, step_size=step_size, parameter_set=_fmpy_parameter_set(sets))
    if len(raw) < n:
        raise CosimError(f"simulate_ssp returned {len(raw)} rows, expected {n}")
    raw = raw[:n]  # it may take one step past stop_time (time accumulated as time += h)
    cols = {f: raw[f"{_source(f)}.{f}"] for f in result_columns(n_pairs)}
    return _result((np.arange(n) + 1) * step_size, cols, n_pairs)


# --- the mounted beam's SSP -------------------------------------------------------

def run_mounted_ssp(ssp: str | Path, stop_time: float, step_size: float, engine: str = "master") -> np.ndarray:
    """``SmartBeamOnSupport.ssp`` run by ``engine``: ``master`` (our master on its FMUs and parameter sets),
    ``fmpy`` (``simulate_ssp``) or ``libcosim``; the result at ``t_1 .. t_n``.

    The engines exchange differently: ours reads every output at the communication point, after the inputs
    it depends on were set there (the support's acceleration after the beam's force of the same instant);
    ``simulate_ssp`` and libcosim read each FMU's outputs after its step, with the inputs of the step's start,
    and pass them on for the next step. Both are first order in the step, and they differ at that order.

    Parameters
    ----------
    ssp : path-like
        The archive (checked with :func:`~smartbeam.export.ssp.validate_ssp` first).
    stop_time, step_size : float
        [s]; a whole number of steps (of nanoseconds, for libcosim).
    engine : str
        ``master``, ``fmpy`` or ``libcosim``.

    Returns
    -------
    numpy structured array
        Fields ``time`` and :data:`~smartbeam.cosim.mounted.MOUNTED_COLUMNS` (the support's as ``support_<name>``).

    Raises
    ------
    ValueError
        For an unknown engine or a step that does not divide the stop time.
    CosimError
        If the archive fails its checks or the engine fails.
    """
    ssp = _checked_ssp(ssp)
    n = _steps(stop_time, step_size)
    sets = read_parameter_sets(ssp)
    names = [column_name(c, v) for c, v in MOUNTED_COLUMNS]
    out = np.zeros(n, dtype=[("time", float)] + [(f, float) for f in names])
    out["time"] = (np.arange(n) + 1) * step_size
    if engine == "master":
        with tempfile.TemporaryDirectory(prefix="smartbeam_ssp_") as tmp:
            safe_extract(ssp, tmp, f"SSP {ssp.name}")
            res = Path(tmp) / "resources"

            def values(comp):
                return {k: (float(v) if t == "Real" else int(v) if t == "Integer" else v.lower() == "true")
                        for k, (t, v) in sets[comp].items()}

            r = run_mounted(res / "SmartBeam.fmu", res / "Support.fmu", stop_time, step_size,
                            controller_fmu=res / "AvcController.fmu",
                            drive_force=_source_signal(sets["disturbance"]),
                            ground_acceleration=_source_signal(sets["ground"]),
                            beam_parameters=values("beam"), support_parameters=values("support"))
        for f in names:
            out[f] = r[f][1:]
        return out
    if engine == "fmpy":
        raw = simulate_ssp(str(ssp), stop_time=stop_time, step_size=step_size, parameter_set=_fmpy_parameter_set(sets))
        if len(raw) < n:
            raise CosimError(f"simulate_ssp returned {len(raw)} rows, expected {n}")
        for (c, v), f in zip(MOUNTED_COLUMNS, names):
            out[f] = raw[f"{c}.{v}"][:n]
        return out
    if engine != "libcosim":
        raise ValueError(f"engine = {engine!r} is invalid: must be master, fmpy or libcosim")
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    ex = _libcosim_from_ssp(ssp, step_size)
    index = {s.name.decode(): s.index for s in ex.slave_infos()}
    vr = {name: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for name, i in index.items()}
    obs = CosimObserver.create_time_series()
    ex.add_observer(obs)
    for c, v in MOUNTED_COLUMNS:
        obs.start_time_series(index[c], vr[c][v], CosimVariableType.REAL)
    if not ex.step(n):
        raise CosimError(f"libcosim step failed: {get_last_error_message()}")
    for (c, v), f in zip(MOUNTED_COLUMNS, names):
        _, steps, values_ = obs.time_series_real_samples(index[c], vr[c][v], 1, n)
        if len(values_) != n:
            raise CosimError(f"libcosim returned {len(values_)} samples of {c}.{v}, expected {n}")
        out[f] = np.asarray(values_, dtype=float)
    return out


# --- container FMU --------------------------------------------------------------

def run_container(fmu: str | Path, stop_time: float = 10.0, step_size: float = 1e-3,
                  tip_force: Callable[[float], float] | None = None) -> np.ndarray:
    """``fmpy.simulate_fmu`` on the container ``SmartBeamAVC.fmu``; the result at ``t_0 .. t_n``.

    ``tip_force(t)`` is sampled at every ``t_k`` and given to FMPy as a
    piecewise-constant input (held over ``[t_k, t_k + h]``, like our master).

    Parameters
    ----------
    fmu : path-like
        The container FMU.
    stop_time : float, optional
        [s].
    step_size : float, optional
        The communication step [s].
    tip_force : callable, optional
        ``tip_force(t) -> F`` [N].

    Returns
    -------
    numpy structured array
        Fields ``time`` and the result columns.

    Raises
    ------
    CosimError
        If the FMU fails the archive checks or FMPy returns other rows.
    """
    problems = check_archive(fmu, f"FMU {fmu}", verify=True)  # FMPy extracts it: refuse an untrusted one first
    if problems:
        raise CosimError("; ".join(problems))
    n = _steps(stop_time, step_size)
    t = np.arange(n + 1) * step_size
    kwargs = {}
    if tip_force is not None:
        # FMPy treats a repeated time stamp as a step change: hold each value over its step.
        f = np.array([float(tip_force(tk)) for tk in t])
        tt = np.repeat(t, 2)[1:-1]
        sig = np.zeros(len(tt), dtype=[("time", float), ("tip_force", float)])
        sig["time"], sig["tip_force"] = tt, np.repeat(f[:-1], 2)
        kwargs["input"] = sig
    n_pairs = pairs_of(v.name for v in read_model_description(str(fmu)).modelVariables)
    fields = result_columns(n_pairs)
    raw = simulate_fmu(str(fmu), stop_time=stop_time, step_size=step_size, output_interval=step_size,
                       output=list(fields), **kwargs)
    if len(raw) != n + 1:
        raise CosimError(f"simulate_fmu returned {len(raw)} rows, expected {n + 1}")
    return _result(t, {f: raw[f] for f in fields}, n_pairs)
