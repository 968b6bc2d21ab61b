"""FMPy co-simulation master for a plant FMU and a controller FMU.

At every communication point ``t_k = k h`` the master reads the plant's
measurement and the controller's command, records them, sets each into the
other, and steps both FMUs over ``[t_k, t_k + h]``. With a controller such as
the observer compensator (its output depends only on samples before ``t_k``) this loop has
no algebraic coupling and equals the monolithic discrete-time closed loop to
round-off.

Instances are kept between runs and reset (``fmi2Reset``) instead of being
re-extracted and re-instantiated, so a sweep costs one set-up.

.. note:: Our FMUs import numpy only. In a Python host, pythonfmu FMUs share
   the host's interpreter, and an extension-heavy module (scipy,
   python-control) first imported *after* a pythonfmu FMU was instantiated
   can make the interpreter abort at exit ("corrupted double-linked list";
   4 of 8 runs of a ``regress`` that built FMUs after running others). This
   module therefore imports numpy, scipy, python-control and the installed
   pythonfmu before any FMU is loaded (an FMU's bundled copy of pythonfmu
   carries no binaries and would shadow the installed one for a later build).
"""
from __future__ import annotations

import contextlib
import math
import os
import re
import shutil
import signal
import sys
import tempfile
import threading
import time
import weakref
from collections.abc import Callable, Iterator, Mapping, Sequence
from ctypes import byref
from dataclasses import dataclass
from pathlib import Path

# numpy, scipy, python-control and pythonfmu are imported here, before any FMU is loaded: see the module note
import control  # noqa: F401
import numpy as np
import pythonfmu  # noqa: F401
import scipy.linalg  # noqa: F401
import scipy.ndimage  # noqa: F401  (fmpy.util.validate_signal)
import scipy.signal  # noqa: F401
from fmpy import calloc, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Real,
    fmi2ValueReference,
)
from fmpy.logging import addLoggerProxy
from fmpy.util import read_csv, write_csv

from smartbeam.export.archives import ArchiveError, check_archive, safe_extract
from smartbeam.runtime.interface import INTERFACES, LOOP, PAIR_NAME, RESULT_COLUMNS, pairs_of, per_pair_names

__all__ = ["CosimError", "FMUInstance", "read_fmu_description", "CoSimulation", "Wiring", "default_fmu_dir",
           "write_csv", "atomic_write", "column_unit", "write_results_csv", "read_results_csv",
           "Progress"]

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]


class CosimError(RuntimeError):
    """A co-simulation failed: names the FMU, the call and the FMU's own log messages."""


@contextlib.contextmanager
def atomic_write(path, mode: str = "w", **open_kw):
    """Open a temporary file next to ``path`` for writing; on success it replaces ``path`` (``os.replace``).

    If the body raises (an error, Ctrl-C), the temporary file is removed and ``path`` is untouched: a reader never
    sees a half-written file, only the old one or the new one.

    Parameters
    ----------
    path : path-like
        The file to write.
    mode : str, optional
        A writing mode of :func:`open` (``w`` or ``wb``).
    **open_kw
        Passed to :func:`os.fdopen` (``encoding``, ``newline``, ...).

    Yields
    ------
    file object
        The temporary file.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    try:
        with os.fdopen(fd, mode, **open_kw) as f:
            yield f
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def column_unit(name: str) -> str | None:
    """The unit of a result column: ``s`` for ``time``, else the FMU variable's unit
    (``smartbeam.runtime.interface``).

    Parameters
    ----------
    name : str

    Returns
    -------
    str or None
        None for a column without a unit.
    """
    if name == "time":
        return "s"
    pair = PAIR_NAME.match(name)  # one pair's variable of several: the variable's unit
    if pair is not None:
        name = pair.group(1)
    for variables in INTERFACES.values():
        for v in variables:
            if v.name == name and v.unit:
                return v.unit
    return None


def write_results_csv(path, result: np.ndarray) -> Path:
    """Write a result (structured array, ``time`` first) as CSV, atomically (:func:`atomic_write`).

    The header names every column with its unit, ``"time [s]","tip_displacement [m]",...``; the values are
    written as :func:`fmpy.util.write_csv` writes them (shortest round-trip decimal). The one CSV writer of the
    tools; :func:`read_results_csv` reads its files and the unit-less ones of ``fmpy.util.write_csv``.

    Parameters
    ----------
    path : path-like
    result : numpy structured array

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    TypeError
        If ``result`` is not a structured array.
    """
    names = result.dtype.names
    if names is None:
        raise TypeError(f"{path}: a result is a structured array, not one of {result.dtype}")
    header = ",".join('"' + (f"{n} [{column_unit(n)}]" if column_unit(n) else n) + '"' for n in names)
    with atomic_write(path, "w", newline="\n") as f:
        f.write(header + "\n")
        for row in result.tolist():
            f.write(",".join(map(repr, row)) + "\n")
    return Path(path)


_UNIT_SUFFIX = re.compile(r"\s*\[[^\]]*\]$")


def read_results_csv(path) -> np.ndarray:
    """A CSV of :func:`write_results_csv` or :func:`fmpy.util.write_csv` as a structured array, columns named
    without their units (``time``, ``tip_displacement``, ...).

    Parameters
    ----------
    path : path-like

    Returns
    -------
    numpy structured array
    """
    r = read_csv(str(path))
    r.dtype.names = tuple(_UNIT_SUFFIX.sub("", n) for n in r.dtype.names)
    return r


def default_fmu_dir() -> Path:
    """Where ``smartbeam build`` puts the FMUs by default (``build/fmus`` of the working directory).

    Returns
    -------
    Path
    """
    return Path("build") / "fmus"


_LIVE: weakref.WeakValueDictionary[str, FMUInstance] = weakref.WeakValueDictionary()
_instance_counter = 0
_CALLBACKS = None


def _dispatch_log(env, instance, status, category, message):
    inst = _LIVE.get(instance.decode("utf-8", "replace") if instance else "")
    if inst is not None:
        inst.messages.append((int(status), message.decode("utf-8", "replace") if message else ""))


def _callbacks():
    global _CALLBACKS
    if _CALLBACKS is None:
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(_dispatch_log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(cb))
        _CALLBACKS = cb
    return _CALLBACKS


def read_fmu_description(path: str | Path):
    """FMPy's model description of the FMU file ``path``, after the archive checks (an FMU is untrusted).

    Parameters
    ----------
    path : path-like

    Returns
    -------
    fmpy.model_description.ModelDescription

    Raises
    ------
    CosimError
        If ``path`` fails :func:`~smartbeam.export.archives.check_archive` or holds no readable
        ``modelDescription.xml``.
    """
    path = Path(path)
    problems = check_archive(path, f"FMU {path}")
    if problems:
        raise CosimError("; ".join(problems))
    try:
        return read_model_description(str(path))
    except Exception as exc:  # noqa: BLE001 - no modelDescription.xml (KeyError), not XML, not FMI ...
        why = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc  # a KeyError without its quotes
        raise CosimError(f"FMU {path}: not an FMU ({' '.join(str(why).split()) or type(exc).__name__})") from None


class FMUInstance:
    """One loaded, instantiated FMI 2.0 CS FMU, with its variables by name and its log kept.

    Parameters
    ----------
    path : path-like
        The ``.fmu`` file.
    instance_name : str
    """

    def __init__(self, path: str | Path, instance_name: str):
        path = Path(path)
        if not path.is_file():
            raise CosimError(f"FMU not found: {path} (build it with `smartbeam build`)")
        self.path = path
        self.md = read_fmu_description(path)
        if self.md.coSimulation is None:
            raise CosimError(f"{path.name} is not a Co-Simulation FMU")
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []
        self._unzipdir = tempfile.mkdtemp()  # where FMPy's extract put it
        try:
            safe_extract(path, self._unzipdir, f"FMU {path}")
        except ArchiveError as exc:
            shutil.rmtree(self._unzipdir, ignore_errors=True)
            raise CosimError(str(exc)) from None
        # FMPy's logger proxy keeps one Python logger for all FMUs: ours dispatches by
        # instance name, so every instance gets a unique one.
        global _instance_counter
        _instance_counter += 1
        self.name = f"{instance_name}-{_instance_counter}"
        _LIVE[self.name] = self
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self._unzipdir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=self.name)
        self.fmu.instantiate(callbacks=_callbacks(), loggingOn=True)

    def last_messages(self, n: int = 3) -> str:
        """The last ``n`` non-empty log messages, on one line.

        Parameters
        ----------
        n : int, optional
            How many.

        Returns
        -------
        str
        """
        msgs = [" ".join(m.split()) for _, m in self.messages if m.strip()]
        return " | ".join(msgs[-n:])

    def vr(self, name: str) -> int:
        """The value reference of the variable ``name``.

        Parameters
        ----------
        name : str

        Returns
        -------
        int

        Raises
        ------
        CosimError
            If the FMU has no such variable (the message lists those it has).
        """
        try:
            return self.variables[name].valueReference
        except KeyError:
            raise CosimError(f"{self.path.name} has no variable {name!r}; it has: "
                             + ", ".join(sorted(self.variables))) from None

    def set(self, name: str, value) -> None:
        """Set a variable of any type by name (the value is converted to the variable's type).

        Parameters
        ----------
        name : str
            The variable.
        value : float, int, bool or str
            An Enumeration also takes the name of an item.

        Raises
        ------
        CosimError
            If there is no such variable, the value is not one of its type, or the FMU refuses it.
        """
        if name not in self.variables:
            self.vr(name)  # raises CosimError, naming the variables
        v = self.variables[name]
        vr = [v.valueReference]
        try:
            if v.type == "Real":
                self.fmu.setReal(vr, [float(value)])
            elif v.type in ("Integer", "Enumeration") and isinstance(value, str) \
                    and not value.strip().lstrip("-").isdigit():
                items = _items(self.md, v)
                if value not in items:
                    raise CosimError(f"{self.path.name}: {name} = {value!r} is not one of its items: "
                                     + ", ".join(items))
                self.fmu.setInteger(vr, [items[value]])
            elif v.type in ("Integer", "Enumeration"):
                if float(value) != int(float(value)):
                    raise ValueError
                self.fmu.setInteger(vr, [int(float(value))])
            elif v.type == "Boolean":
                if isinstance(value, str):
                    if value.lower() not in ("true", "false", "1", "0"):
                        raise ValueError
                    value = value.lower() in ("true", "1")
                self.fmu.setBoolean(vr, [bool(value)])
            else:
                self.fmu.setString(vr, [str(value)])
        except ValueError:
            raise CosimError(f"{self.path.name}: {name} = {value!r} is not a valid {v.type}") from None
        except FMICallException as exc:
            raise CosimError(f"{self.path.name}: setting {name} = {value!r} failed "
                             f"({_STATUS[exc.status]}): {self.last_messages(1)}") from None

    def get_real(self, names: Sequence[str]) -> list[float]:
        """The values of the Real variables ``names``.

        Parameters
        ----------
        names : sequence of str

        Returns
        -------
        list of float
        """
        return self.fmu.getReal([self.vr(n) for n in names])

    def reset(self) -> None:
        """fmi2Reset, and forget the log messages."""
        self.fmu.reset()
        self.messages.clear()

    def free(self) -> None:
        """Terminate (a failure ignored) and free the instance, and remove its extracted folder."""
        try:
            self.fmu.terminate()
        except Exception:  # noqa: BLE001 - terminate may legitimately fail after an error; free anyway
            pass
        try:
            self.fmu.freeInstance()
        finally:
            shutil.rmtree(self._unzipdir, ignore_errors=True)


def _items(md, v) -> dict[str, int]:
    """Item name -> value of a choice: an FMI Enumeration's items, or a smartbeam Integer choice's."""
    if v.declaredType is not None and getattr(v.declaredType, "items", None):
        return {i.name: int(i.value) for i in v.declaredType.items}

    spec = {x.name: x for x in INTERFACES.get(md.modelName, ())}.get(v.name)
    return {item: k for k, item in enumerate(spec.items, start=1)} if spec is not None and spec.items else {}


@dataclass(frozen=True)
class Wiring:
    """Variable names that connect plant and controller (defaults: our FMUs' names).

    Parameters
    ----------
    plant_measurement : str
        The plant's output the controller measures.
    plant_command : str
        The plant's input the command is set into.
    plant_disturbance : str or None
        The plant's input the tip force is set into (None: no disturbance input).
    controller_measurement : str
        The controller's input for the measurement.
    controller_command : str
        The controller's output command.
    plant_records : tuple of str
        The plant's outputs recorded in the result.
    """

    plant_measurement: str | tuple[str, ...] = LOOP[0][1]
    plant_command: str | tuple[str, ...] = LOOP[1][3]
    plant_disturbance: str | None = LOOP[2][3]
    controller_measurement: str | tuple[str, ...] = LOOP[0][3]
    controller_command: str | tuple[str, ...] = LOOP[1][1]
    plant_records: tuple[str, ...] = tuple(c for c in RESULT_COLUMNS if c != "actuator_voltage")

    @classmethod
    def for_pairs(cls, n_pairs: int) -> Wiring:
        """The wiring of our FMUs built for ``n_pairs`` sensor/actuator pairs: each pair's measurement and command
        (``sensor_voltage[k]``, ``actuator_voltage[k]``; the names without a number for one pair), the tip's two
        outputs and every sensor recorded.

        Parameters
        ----------
        n_pairs : int

        Returns
        -------
        Wiring
        """
        if n_pairs <= 1:
            return cls()
        sensors, commands = per_pair_names(LOOP[0][1], n_pairs), per_pair_names(LOOP[1][1], n_pairs)
        return cls(plant_measurement=sensors, plant_command=commands, controller_measurement=sensors,
                   controller_command=commands, plant_records=("tip_displacement", "tip_velocity", *sensors))

    @property
    def commands(self) -> tuple[str, ...]:
        """The controller's command outputs (one per pair), the result's last columns."""
        c = self.controller_command
        return (c,) if isinstance(c, str) else tuple(c)


def _names(x) -> list[str]:
    return [x] if isinstance(x, str) else list(x)


class CoSimulation:
    """A plant FMU and an optional controller FMU, co-simulated by FMPy at a fixed step.

    Use as a context manager (instances are freed at exit, also on error),
    and call :meth:`run` as often as needed: later runs reset the instances.

    Parameters
    ----------
    plant_fmu, controller_fmu : path-like, optional
        Default ``build/fmus/SmartBeam.fmu`` and ``build/fmus/AvcController.fmu``;
        ``controller_fmu=False`` runs the plant alone (open loop).
    wiring : Wiring
    """

    def __init__(self, plant_fmu=None, controller_fmu=None, wiring: Wiring = Wiring()):
        d = default_fmu_dir()
        self.plant: FMUInstance | None = FMUInstance(plant_fmu or d / "SmartBeam.fmu", "plant")
        #: the number of sensor/actuator pairs of the plant (our beam FMU's ``sensor_voltage[k]``; else 1)
        self.n_pairs = pairs_of(self.plant.variables)
        # the default wiring follows the plant's pairs
        self.wiring = Wiring.for_pairs(self.n_pairs) if wiring == Wiring() else wiring
        self.controller: FMUInstance | None = None
        try:
            if controller_fmu is not False:
                self.controller = FMUInstance(controller_fmu or d / "AvcController.fmu", "controller")
        except Exception:
            self.plant.free()
            raise
        self._runs = 0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        """Free both instances (also called at the end of a ``with`` block)."""
        for inst in (self.plant, self.controller):
            if inst is not None:
                inst.free()
        self.plant = self.controller = None

    def _instances(self):
        return [i for i in (self.plant, self.controller) if i is not None]

    def run(
        self,
        stop_time: float = 10.0,
        step_size: float = 1e-3,
        plant_parameters: Mapping[str, object] | None = None,
        controller_parameters: Mapping[str, object] | None = None,
        tip_force: Callable[[float], float] | None = None,
        progress: bool = False,
        base_acceleration: Callable[[float], float] | None = None,
    ) -> np.ndarray:
        """Run one co-simulation from t = 0 and return the structured result.

        Parameters
        ----------
        stop_time, step_size : float
            [s]; ``step_size`` is the communication step ``h``.
        plant_parameters, controller_parameters : mapping, optional
            Start values set before initialisation, by variable name.
        tip_force : callable, optional
            Disturbance ``F(t)`` [N] set into the plant at every ``t_k`` (held over the step).
        progress : bool
            Show a progress bar on stderr.
        base_acceleration : callable, optional
            The clamp's prescribed acceleration ``a_b(t)`` [m/s²] set into the plant at every ``t_k`` (held over
            the step): base excitation, the displacements relative to the clamp.

        Returns
        -------
        numpy structured array: ``time``, the plant's recorded outputs, and
        ``actuator_voltage`` (the command applied over ``[t_k, t_k + h]``).
        """
        if not (math.isfinite(step_size) and step_size > 0):
            raise CosimError(f"step_size = {step_size!r} s is invalid: must be a finite number > 0")
        if not (math.isfinite(stop_time) and stop_time > 0):
            raise CosimError(f"stop_time = {stop_time!r} s is invalid: must be a finite number > 0")
        w = self.wiring
        plant, ctrl = self.plant, self.controller
        if plant is None:
            raise CosimError("this CoSimulation is closed")
        if self._runs:
            for inst in self._instances():
                inst.reset()
        self._runs += 1
        with deferred_interrupt() as interrupted:
            return self._run(plant, ctrl, w, stop_time, step_size, plant_parameters, controller_parameters,
                             tip_force, progress, interrupted, base_acceleration)

    def _run(self, plant, ctrl, w, stop_time, step_size, plant_parameters, controller_parameters, tip_force,
             progress, interrupted, base_acceleration=None):
        current = plant
        try:
            for inst, params in ((plant, plant_parameters), (ctrl, controller_parameters)):
                if inst is None:
                    continue
                current = inst
                for name, value in (params or {}).items():
                    inst.set(name, value)
                inst.fmu.setupExperiment(startTime=0.0, stopTime=stop_time)
                inst.fmu.enterInitializationMode()
                inst.fmu.exitInitializationMode()
            n = int(round(stop_time / step_size))
            records = list(w.plant_records)
            commands = list(w.commands)
            cols = ["time", *records, *commands]
            out = np.zeros(n + 1, dtype=[(c, float) for c in cols])
            rec_vrs = [plant.vr(r) for r in records]
            meas_vrs = [plant.vr(x) for x in _names(w.plant_measurement)]
            cmd_vrs = [plant.vr(x) for x in _names(w.plant_command)]
            if len(cmd_vrs) != len(commands):
                raise CosimError(f"the wiring sets {len(cmd_vrs)} plant commands from {len(commands)} controller "
                                 "commands")
            dists = [(plant.vr(name), f) for name, f in ((w.plant_disturbance, tip_force),
                                                         ("base_acceleration", base_acceleration)) if f is not None]
            pf = _HotCalls(plant.fmu)
            if ctrl is not None:
                cf = _HotCalls(ctrl.fmu)
                c_meas = cf.setter([ctrl.vr(x) for x in _names(w.controller_measurement)])
                c_cmd = cf.getter([ctrl.vr(x) for x in commands])
            bar = Progress(n) if progress else None
            all_vrs = rec_vrs + [vr for vr in meas_vrs if vr not in rec_vrs]
            meas_idx = [all_vrs.index(vr) for vr in meas_vrs]
            get_plant = pf.getter(all_vrs)
            set_plant = pf.setter([*cmd_vrs, *(vr for vr, _ in dists)])
            n_rec, n_cmd = len(records), len(commands)
            zero = [0.0] * n_cmd
            data = np.empty((n + 1, len(cols)))
            one = n_cmd == 1 and len(meas_idx) == 1  # one pair: the loop as it always was
            m0 = meas_idx[0]
            for k in range(n + 1):
                t = k * step_size
                y = get_plant()
                u = list(c_cmd()) if ctrl is not None else zero
                data[k, 0] = t
                data[k, 1 : 1 + n_rec] = y[:n_rec]
                data[k, 1 + n_rec:] = u
                if k == n:
                    break
                if ctrl is not None:
                    current = ctrl
                    if one:
                        c_meas(y[m0])
                    else:
                        c_meas(*(y[i] for i in meas_idx))
                current = plant
                if dists:
                    set_plant(*u, *(float(f(t)) for _, f in dists))
                else:
                    set_plant(*u)
                pf.do_step(t, step_size)
                if ctrl is not None:
                    current = ctrl
                    cf.do_step(t, step_size)
                if bar is not None:
                    bar.update(k + 1)
                if interrupted:
                    raise KeyboardInterrupt
            if bar is not None:
                bar.close()
            for i, c in enumerate(cols):
                out[c] = data[:, i]
            return out
        except FMICallException as exc:
            raise CosimError(f"{current.path.name} ({current.name}): {exc} -- FMU log: "
                             f"{current.last_messages()}") from None


class _HotCalls:
    """The three calls of a co-simulation step (get/set Real, doStep) straight through the FMU's ctypes
    functions, as FMPy loaded them, with FMPy's status rule (above fmi2Warning raises FMICallException).

    FMPy's wrappers rebuild the value-reference arrays and go through its call logger on every call: about
    two thirds of a step of our FMUs. The arrays are built once here; with an FMI call logger set, FMPy's
    own wrappers are used (the log stays complete).
    """

    def __init__(self, fmu):
        self.fmu = fmu
        fns = getattr(fmu, "_functions", None) or {}
        names = ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep")
        self.direct = getattr(fmu, "fmiCallLogger", None) is None and all(n in fns for n in names)
        if self.direct:
            self._get, self._set, self._do = (fns[n] for n in names)
        self._c = fmu.component

    def getter(self, vrs):
        """``f() -> values`` (a ctypes array, indexable like a list) of the variables ``vrs``."""
        if not self.direct:
            return lambda: self.fmu.getReal(vrs)
        n = len(vrs)
        vr, val, get, c = (fmi2ValueReference * n)(*vrs), (fmi2Real * n)(), self._get, self._c

        def f():
            status = get(c, vr, n, val)
            if status > 1:
                raise FMICallException(function="fmi2GetReal", status=status)
            return val
        return f

    def setter(self, vrs):
        """``f(*values)`` setting the variables ``vrs``."""
        if not self.direct:
            return lambda *values: self.fmu.setReal(vrs, list(values))
        n = len(vrs)
        vr, val, put, c = (fmi2ValueReference * n)(*vrs), (fmi2Real * n)(), self._set, self._c

        def f(*values):
            val[:] = values
            status = put(c, vr, n, val)
            if status > 1:
                raise FMICallException(function="fmi2SetReal", status=status)
        return f

    def do_step(self, t: float, h: float) -> None:
        if not self.direct:
            self.fmu.doStep(t, h)
            return
        status = self._do(self._c, t, h, 1)
        if status > 1:
            raise FMICallException(function="fmi2DoStep", status=status)


@contextlib.contextmanager
def deferred_interrupt() -> Iterator[list]:
    """Hold Ctrl-C (SIGINT) while FMUs step: raised as KeyboardInterrupt between two steps, never inside an FMU.

    A pythonfmu FMU runs its slave in this interpreter: Python's own SIGINT handler would raise the
    KeyboardInterrupt inside the slave, where pythonfmu turns it into fmi2Fatal (and its fatal path corrupts
    the host). In the main thread, while the default handler is installed, the signal only sets the flag
    yielded here (a list, true once interrupted), which the stepping loop checks; anywhere else, nothing
    changes. If the body ends without raising, a held interrupt is raised on exit.

    Yields
    ------
    list
        The flag: non-empty once an interrupt is held.

    Raises
    ------
    KeyboardInterrupt
        On exit, if an interrupt was held and the body did not raise.
    """
    flag: list = []
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield flag
        return
    previous = signal.signal(signal.SIGINT, lambda signum, frame: flag.append(signum))
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)
    if flag:
        raise KeyboardInterrupt


class Progress:
    """A minimal text progress bar on stderr (only on a terminal, and only once a run takes more than a second).

    Parameters
    ----------
    total : int
        The count that is 100 %.
    label : str
        The text before the bar.
    """

    def __init__(self, total: int, label: str = "co-simulation"):
        self.total, self.label = max(total, 1), label
        self.start = time.perf_counter()
        self.shown = False
        self._next = 0

    def update(self, done: int) -> None:
        """Show ``done`` of :attr:`total` (redrawn at most 50 times a run).

        Parameters
        ----------
        done : int
            The count reached.
        """
        if done < self._next:
            return
        self._next = done + max(self.total // 50, 1)
        elapsed = time.perf_counter() - self.start
        if (elapsed < 1.0 and not self.shown) or not sys.stderr.isatty():
            return
        self.shown = True
        frac = done / self.total
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r{self.label} [{bar:<30}] {100 * frac:5.1f}% {elapsed:5.1f} s")
        sys.stderr.flush()

    def close(self) -> None:
        """End the bar's line (if it was shown)."""
        if self.shown:
            self.update(self.total)
            sys.stderr.write("\n")
            sys.stderr.flush()
