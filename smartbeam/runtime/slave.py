"""The base of both FMU slaves: a refusal path that cannot corrupt the host.

pythonfmu 0.7.0 reports every exception that leaves a slave callback as
``fmi2Fatal``, and its fatal path leaves the instance's Python references
dangling (the second refusal on an instance crashes the host). So no
exception leaves a slave here:

* every callback pythonfmu calls (``set_*``, ``get_*``, ``setup_experiment``,
  ``enter/exit_initialization_mode``, ``do_step``, ``terminate``, the FMU
  state functions) catches everything;
* a refused value keeps the previous one, logs an error (category
  ``logStatusError``) naming the variable, the value and what is allowed,
  and is remembered **per variable** until that variable gets a good value;
* while any refusal (or a failed initialisation or state restore) is
  pending, ``doStep`` returns ``False`` -- pythonfmu's ``fmi2Discard``, the
  only non-fatal failure status it can return -- and says why, with the
  state kept.

The interface (:mod:`.interface`) and the build's start values and stamp
(``resources/build.json``) come from one place; FMU states carry the stamp
and are validated in full before anything is changed.
"""
from __future__ import annotations

import ctypes
import json
import math
import sysconfig
import weakref
from pathlib import Path
from typing import Any

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from .interface import Variable, enumeration_name, enumeration_value, variables

__all__ = ["SafeSlave", "BUILD_FILE", "STATE_FORMAT", "TIME_RTOL", "STEP_FRACTION", "STEP_MAX",
           "step_error", "read_build"]

BUILD_FILE = "build.json"
#: Version of the FMU-state layout; a state of another layout is refused.
STATE_FORMAT = 2
#: Communication points are compared with tolerance ``min(TIME_RTOL · max(1, |t|), STEP_FRACTION · h)``:
#: loose enough for a master that accumulates t += h, tight enough that no skipped or repeated
#: point passes, at any time.
TIME_RTOL = 1e-9
STEP_FRACTION = 1e-3
#: Longest communication step [s]: beyond it the time itself has lost sub-millisecond resolution.
STEP_MAX = 1e9

_VARIABILITY = {"fixed": Fmi2Variability.fixed, "tunable": Fmi2Variability.tunable,
                "continuous": Fmi2Variability.continuous, "discrete": Fmi2Variability.discrete}
_CAUSALITY = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
              "output": Fmi2Causality.output, "calculatedParameter": Fmi2Causality.calculatedParameter}
_KIND = {"Real": Real, "Integer": Integer, "Enumeration": Integer, "Boolean": Boolean}
_FMI_TYPE = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean"}


def _python_api():
    """``(PyErr_Clear, PyList_GetItem)`` of the running interpreter, for :meth:`SafeSlave.set_string`
    (own function objects: ``ctypes.pythonapi``'s are shared with the host); ``(None, None)`` if not found."""
    for lib in (None, sysconfig.get_config_var("LDLIBRARY")):
        try:
            api = ctypes.PyDLL(lib)
            clear, item = api.PyErr_Clear, api.PyList_GetItem
        except (OSError, AttributeError, TypeError):
            continue
        clear.argtypes, clear.restype = [], None
        item.argtypes, item.restype = [ctypes.py_object, ctypes.c_ssize_t], ctypes.c_void_p
        return clear, item
    return None, None


_PYERR_CLEAR, _PYLIST_GETITEM = _python_api()


def time_tolerance(t: float, h: float) -> float:
    """How far a communication point may be from the FMU's time ``t`` and still be taken as equal to it:
    :data:`TIME_RTOL` relative (absolute below 1 s), at most :data:`STEP_FRACTION` of the step ``h``.

    Parameters
    ----------
    t : float
        The FMU's time [s].
    h : float
        The step [s].

    Returns
    -------
    float
        [s].
    """
    tol = TIME_RTOL * (abs(t) if abs(t) > 1.0 else 1.0)
    return tol if tol < STEP_FRACTION * h else STEP_FRACTION * h


def step_error(current_time: float, step_size: float, model_time: float) -> str | None:
    """Why a ``doStep(current_time, step_size)`` is invalid, or None if it is valid.

    Parameters
    ----------
    current_time : float
        ``currentCommunicationPoint`` [s].
    step_size : float
        ``communicationStepSize`` [s].
    model_time : float
        The FMU's current time [s].

    Returns
    -------
    str or None
        The message of the refusal.
    """
    if not (isinstance(step_size, float) and math.isfinite(step_size) and 0 < step_size <= STEP_MAX):
        return f"communicationStepSize = {step_size!r} s is invalid: must be a finite number in (0, {STEP_MAX:g}]"
    if abs(model_time + step_size) > STEP_MAX:
        return (f"the step would end at t = {model_time + step_size!r} s, beyond the largest time {STEP_MAX:g} s "
                "(the FMU state must stay restorable)")
    if not math.isfinite(current_time) or abs(current_time - model_time) > time_tolerance(model_time, step_size):
        return (f"currentCommunicationPoint = {current_time!r} s is invalid: must equal the FMU's current time "
                f"{model_time!r} s (steps must be contiguous; use fmi2SetFMUstate to go back)")
    return None


def read_build(resources: str | None, model: str) -> dict:
    """The build record of an FMU (``resources/build.json``).

    Parameters
    ----------
    resources : str or None
        The FMU's resources folder (pythonfmu's ``resources``).
    model : str
        The model the record must be of (``SmartBeam``, ``AvcController``, ``TipForce``).

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        If it is missing, unreadable or made for another model.
    """
    if not resources:
        raise ValueError("the FMU has no resources folder (fmi2Instantiate gave no fmuResourceLocation)")
    path = Path(resources) / BUILD_FILE
    try:
        build = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ValueError(f"cannot read the build record {path}: {exc}") from None
    if build.get("model") != model:
        raise ValueError(f"{path} is the build record of {build.get('model')!r}, not of {model!r}")
    return build


class _SetString:
    """``slave.set_string`` as an attribute of the instance itself (not a bound method: no reference cycle).

    pythonfmu 0.7.0 looks ``set_string`` up with a ``UnicodeDecodeError`` pending (see
    :meth:`SafeSlave.set_string`). The class's function is found (it is in the first class dict of the MRO), but
    the lookup goes on into the instance's attributes: once CPython keeps them in a dictionary of their own
    (past about 30 attributes; the controller's instances have more) a miss there reports the pending error as
    the lookup's, pythonfmu calls NULL and the host crashes. An entry there is a hit, whatever the layout."""

    __slots__ = ("_slave",)

    def __init__(self, slave):
        self._slave = weakref.ref(slave)

    def __call__(self, vrs, values, _clear=_PYERR_CLEAR):
        if _clear is not None:
            _clear()  # first: the decode error pythonfmu left pending
        slave = self._slave()
        if slave is not None:
            type(slave).set_string(slave, vrs, values)


class Refusal(ValueError):
    """A value or call the FMU refuses (the message says why)."""


class SafeSlave(Fmi2Slave):
    """Base of the smartbeam slaves (see the module docstring).

    Subclasses set :attr:`MODEL`, implement :meth:`_apply_parameter`,
    :meth:`_initialize`, :meth:`do_step` (catching everything), :meth:`_save`, :meth:`_restore`, and
    keep their inputs and outputs in ``self._values`` (name -> value).

    Parameters
    ----------
    **kwargs
        Passed to pythonfmu's ``Fmi2Slave`` (``instance_name``, ``resources``, ...).
    """

    MODEL = ""
    #: Outputs made on demand by their getters (never read from the value store).
    DERIVED: frozenset[str] = frozenset()
    author = "smartbeam developers"
    description = ""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        cls = type(self)  # Fmi2Slave.__init__ blanks these instance attributes: take the class's
        self.author, self.description = cls.author, cls.description
        self._refused: dict[str, str] = {}   # variable (or "initialization", "state") -> message
        self._mode = "instantiated"          # -> "initialization" -> "step" -> "terminated"
        self._time = 0.0
        self._values: dict[str, Any] = {}
        try:
            self._build = read_build(self.resources, self.MODEL)
        except ValueError as exc:
            self._build = {"start_values": {}, "stamp": None}
            self._refuse("build", str(exc))
        #: the number of sensor/actuator pairs the FMU was built for (structural: its variables follow it)
        self.n_pairs = self._build.get("n_pairs", 1)
        try:
            self._vars = {v.name: v for v in variables(self.MODEL, n_pairs=self.n_pairs)}
        except ValueError as exc:
            self._refuse("build", f"the build record's {exc}")
            self.n_pairs = 1
            self._vars = {v.name: v for v in variables(self.MODEL)}
        self.stamp = self._build.get("stamp")
        self.version = self._build.get("smartbeam_version", "0")
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0,
                                                    step_size=self._build.get("default_step", 1e-3))
        self._params = dict(self._build.get("start_values", {}))
        for var in self._vars.values():
            if var.causality != "parameter":
                self._values[var.name] = 0.0
            self._register(var)
        # the hot path's lookups: value reference -> name of the Real inputs, and of all Real inputs/outputs
        self._input_vr = {vr: v.name for vr, v in self.vars.items() if self._vars[v.name].causality == "input"}
        self._value_vr = {vr: v.name for vr, v in self.vars.items()
                          if v.name in self._values and v.name not in self.DERIVED}
        self._real_getters = {vr: v.getter for vr, v in self.vars.items() if isinstance(v, Real)}
        # fmi2SetString's entry in the instance's own dict (see set_string): found with an exception pending
        # however the instance's attributes are stored
        self.set_string = _SetString(self)

    # --- registration ------------------------------------------------------

    def _register(self, var: Variable) -> None:
        kind = _KIND[var.type]
        kwargs = dict(causality=_CAUSALITY[var.causality], variability=_VARIABILITY[var.variability],
                      description=var.description)
        if var.initial == "exact":
            kwargs["initial"] = Fmi2Initial.exact
        elif var.initial == "calculated":
            kwargs["initial"] = Fmi2Initial.calculated
        name = var.name
        if var.causality == "parameter":
            getter = (lambda n=name, v=var: enumeration_value(v, self._params[n])) if var.type == "Enumeration" \
                else (lambda n=name: self._params.get(n))
            setter = lambda value, n=name: self._set_parameter(n, value)  # noqa: E731
        elif var.causality == "input":
            getter = lambda n=name: self._values[n]  # noqa: E731
            setter = self._input_setter(name)
        else:
            getter = self._output_getter(name)
            setter = None
        self.register_variable(kind(name, getter=getter, setter=setter, **kwargs))

    def _input_setter(self, name: str):
        values, refused = self._values, self._refused

        def set_input(value):
            if value - value != 0.0:  # inf or nan (the finite case costs one subtraction)
                self._refuse(name, f"input {name} = {value!r} is invalid: must be a finite number "
                                   f"(the previous value {values[name]!r} is kept)")
                return
            values[name] = value
            if refused and name in refused:
                del refused[name]
        return set_input

    def _output_getter(self, name: str):
        values = self._values
        return lambda: values[name]

    # --- refusals ----------------------------------------------------------

    def _log(self, message: str, status, category: str | None = None) -> None:
        """Log ``message`` as written. The FMI logger takes a printf format and the host formats it: a
        ``%`` from a value (a state's ``"pole_placem%nt"``) would be a conversion -- ``%n`` writes memory
        and crashed the host -- so every ``%`` is escaped, as the C FMUs do. Logging never fails a callback."""
        try:
            text = str(message).replace("%", "%%")
            if category is None:
                self.log(text, status)
            else:
                self.log(text, status, category=category)
        except Exception:  # noqa: BLE001
            pass

    def _refuse(self, key: str, message: str) -> None:
        self._refused[key] = message
        self._log(message, Fmi2Status.error)

    def _error(self, message: str) -> None:
        self._log(message, Fmi2Status.error)

    def _warning(self, message: str) -> None:
        self._log(message, Fmi2Status.warning, category="logStatusWarning")

    def _pending(self) -> str | None:
        if not self._refused:
            return None
        return "; ".join(f"{m}" for m in self._refused.values())

    def _set_parameter(self, name: str, value) -> None:
        var = self._vars[name]
        raw = value
        if var.type == "Enumeration":
            try:
                index = int(value)
                if not 1 <= index <= len(var.items):
                    raise IndexError
                value = enumeration_name(var, index)
            except (IndexError, ValueError, TypeError):
                allowed = ", ".join(f"{i + 1} = {n}" for i, n in enumerate(var.items))
                raise Refusal(f"parameter {name} = {raw!r} is invalid: must be one of {allowed}") from None
        elif var.type == "Boolean":
            value = bool(value)
        elif var.type == "Integer":
            value = int(value)
        else:
            value = float(value)
        if self._mode in ("step", "terminated") and var.variability != "tunable":
            if value == self._params.get(name):
                return  # its own value again: nothing to refuse
            raise Refusal(f"parameter {name} = {raw!r} refused: {name} is a fixed parameter and can only be set "
                          f"before fmi2ExitInitializationMode (it stays {self._params[name]!r})")
        self._apply_parameter(name, value)  # raises ValueError with the reason
        self._params[name] = value

    def _safe_set(self, vrs, values, fmi_type: str) -> None:
        for vr, value in zip(vrs, values):
            var = self.vars.get(vr)
            if var is None:
                self._error(f"set{fmi_type}: there is no variable with value reference {vr}")
                continue
            spec = self._vars[var.name]
            if _FMI_TYPE[spec.type] != fmi_type:
                self._refuse(var.name, f"set{fmi_type} on {var.name} refused: it is a {spec.type} variable")
                continue
            if var.setter is None:
                self._refuse(var.name, f"set{fmi_type} on {var.name} refused: {spec.causality} {var.name} "
                                       "cannot be set")
                continue
            if self._mode == "terminated":
                self._refuse(var.name, f"set{fmi_type} on {var.name} refused after fmi2Terminate")
                continue
            try:
                var.setter(value)
                if spec.causality == "parameter":
                    self._refused.pop(var.name, None)
                    self._parameters_changed()
            except Exception as exc:  # noqa: BLE001 - a refusal, never an exception into pythonfmu
                self._refuse(var.name, str(exc) if isinstance(exc, ValueError) else
                             f"setting {var.name} = {value!r} failed: {exc!r}")

    def _parameters_changed(self) -> None:
        """Hook: a parameter got a new value (outputs in initialization mode follow it)."""

    def _safe_get(self, vrs, fmi_type: str, default):
        convert = {"Real": float, "Integer": int, "Boolean": bool}[fmi_type]
        out = []
        for vr in vrs:
            var = self.vars.get(vr)
            try:
                if var is None or _FMI_TYPE[self._vars[var.name].type] != fmi_type:
                    raise Refusal(f"get{fmi_type}: value reference {vr} is not a {fmi_type} variable")
                value = var.getter()
                if value is None:
                    raise Refusal(f"get{fmi_type}: {var.name} has no value (the FMU's build record is missing)")
                out.append(convert(value))
            except Exception as exc:  # noqa: BLE001
                self._error(str(exc))
                out.append(default)
        return out

    # --- the callbacks pythonfmu calls (none may raise) ----------------------

    def set_real(self, vrs, values):
        """fmi2SetReal: set Real variables (inputs, parameters); a refused value is logged, never fatal.

        Parameters
        ----------
        vrs : list of int
            Value references.
        values : list of float
            One value per reference.
        """
        # Hot path: finite Real inputs in any mode but terminated; anything else goes the careful way.
        try:
            if self._mode == "terminated":
                raise LookupError
            names, v = self._input_vr, self._values
            for vr, x in zip(vrs, values):
                if x - x != 0.0:  # inf or nan (the finite case costs one subtraction)
                    raise ValueError
                v[names[vr]] = x
            if self._refused:  # a good value clears its own variable's refusal (and only that)
                for vr in vrs:
                    self._refused.pop(names[vr], None)
        except Exception:  # noqa: BLE001 - an unknown reference, a parameter, a bad value: the careful path
            self._safe_set(vrs, values, "Real")

    def get_real(self, vrs):
        """fmi2GetReal: the values of Real variables (NaN, logged, for an unknown reference).

        Parameters
        ----------
        vrs : list of int
            Value references.

        Returns
        -------
        list of float
        """
        if self._mode == "step":  # hot path: inputs and outputs straight from their store
            try:
                v, names = self._values, self._value_vr
                return [v[names[vr]] for vr in vrs]
            except Exception:  # noqa: BLE001
                pass
        try:
            getters = self._real_getters
            return [float(getters[vr]()) for vr in vrs]
        except Exception:  # noqa: BLE001
            return self._safe_get(vrs, "Real", float("nan"))

    def set_integer(self, vrs, values):
        """fmi2SetInteger: set Integer and Enumeration variables (refusals logged, never fatal).

        Parameters
        ----------
        vrs : list of int
            Value references.
        values : list of int
            One value per reference.
        """
        self._safe_set(vrs, values, "Integer")

    def get_integer(self, vrs):
        """fmi2GetInteger: the values of Integer and Enumeration variables (0, logged, if unknown).

        Parameters
        ----------
        vrs : list of int
            Value references.

        Returns
        -------
        list of int
        """
        return self._safe_get(vrs, "Integer", 0)

    def set_boolean(self, vrs, values):
        """fmi2SetBoolean: set Boolean variables (refusals logged, never fatal).

        Parameters
        ----------
        vrs : list of int
            Value references.
        values : list of bool
            One value per reference.
        """
        self._safe_set(vrs, values, "Boolean")

    def get_boolean(self, vrs):
        """fmi2GetBoolean: the values of Boolean variables (False, logged, if unknown).

        Parameters
        ----------
        vrs : list of int
            Value references.

        Returns
        -------
        list of bool
        """
        return self._safe_get(vrs, "Boolean", False)

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        # set_string in every class's own dict (see set_string): found by the first class of any MRO
        if "set_string" not in cls.__dict__:
            cls.set_string = SafeSlave.set_string

    def set_string(self, vrs, values, _clear=_PYERR_CLEAR, _item=_PYLIST_GETITEM):
        """fmi2SetString: refused, logged (this FMU has no String variables); never fatal.

        pythonfmu 0.7.0 (``PySlaveInstance::SetString``) builds ``values`` with ``Py_BuildValue("s", ...)``:
        bytes that are not UTF-8 give a NULL list item and a pending ``UnicodeDecodeError``, and it calls
        this method anyway. With that exception pending, the method is found only in the first class dict
        of the instance's MRO (``find_name_in_mro`` takes the pending error for a failed lookup after the
        first miss: hence :meth:`__init_subclass__`); on return, pythonfmu would turn the pending error
        into fmi2Fatal (whose path corrupts the host: the second such call crashed it). So the first
        thing here clears it, and a NULL item is never touched (``values[i]`` on it would crash).

        Parameters
        ----------
        vrs : list of int
            Value references.
        values : list of str
            One value per reference (an item may be NULL: see above).
        """
        if _clear is not None:
            _clear()  # before anything else: the decode error pythonfmu left pending (a no-op otherwise)
        bad = set(range(len(vrs)))  # without the C API no item is read (a NULL one would crash)
        if _item is not None:
            try:
                bad = {i for i in range(len(vrs)) if not _item(values, i)}
            except Exception:  # noqa: BLE001
                bad = set(range(len(vrs)))
        for i, vr in enumerate(vrs):
            try:
                value = "bytes that are not UTF-8" if i in bad else repr(values[i])
            except Exception:  # noqa: BLE001
                value = "an unreadable value"
            self._error(f"fmi2SetString refused: value reference {vr} (value {value}): this FMU has no String "
                        "variables")

    def get_string(self, vrs):
        """fmi2GetString: this FMU has no String variables; each reference is logged as an error.

        Parameters
        ----------
        vrs : list of int
            Value references.

        Returns
        -------
        list of str
            An empty string per reference.
        """
        for vr in vrs:
            self._error(f"getString: value reference {vr} is not a String variable (this FMU has none)")
        return ["" for _ in vrs]

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        """fmi2SetupExperiment: the start time (refused, logged, after initialization or if invalid).

        Parameters
        ----------
        start_time : float
            [s]: finite, within the largest time the FMU steps to.
        stop_time, tolerance : float, optional
            Not used.
        """
        try:
            if self._mode != "instantiated":
                self._refuse("setup", f"fmi2SetupExperiment refused in {self._mode} mode")
                return
            t = float(start_time)
            if not math.isfinite(t) or abs(t) > STEP_MAX:
                self._refuse("setup", f"startTime = {start_time!r} s is invalid: must be finite, |t| <= {STEP_MAX:g}")
                return
            self._refused.pop("setup", None)
            self._time = t
        except Exception as exc:  # noqa: BLE001
            self._refuse("setup", f"fmi2SetupExperiment failed: {exc!r}")

    def enter_initialization_mode(self):
        """fmi2EnterInitializationMode: applies the parameters (once after fmi2Instantiate or fmi2Reset)."""
        try:
            if self._mode != "instantiated":
                self._refuse("sequence", f"fmi2EnterInitializationMode refused in {self._mode} mode (it is "
                                         "allowed once after fmi2Instantiate or fmi2Reset); the FMU will not step "
                                         "until fmi2Reset")
                return
            self._mode = "initialization"
            self._parameters_changed()
        except Exception as exc:  # noqa: BLE001
            self._refuse("initialization", f"fmi2EnterInitializationMode failed: {exc!r}")

    def exit_initialization_mode(self):
        """fmi2ExitInitializationMode: initializes the model; a failure is refused, and every doStep
        refuses until fmi2Reset.
        """
        try:
            if self._mode != "initialization":
                self._refuse("sequence", f"fmi2ExitInitializationMode refused in {self._mode} mode (call "
                                         "fmi2EnterInitializationMode first); the FMU will not step until fmi2Reset")
                return
            self._mode = "step"
            if "build" in self._refused:
                return
            self._initialize()
            self._refused.pop("initialization", None)
        except Exception as exc:  # noqa: BLE001 - refused; every doStep says so until fmi2Reset
            self._refuse("initialization", f"{self.MODEL} initialization failed, the FMU will not step: "
                         + (str(exc) if isinstance(exc, ValueError) else repr(exc)))

    def _step_failed(self, exc: Exception) -> bool:
        """``do_step``'s answer to an exception: logged, the state kept, fmi2Discard (False)."""
        self._error(f"step refused, state kept at t = {self._time!r} s: "
                    + (str(exc) if isinstance(exc, (ValueError, ArithmeticError)) else f"internal error {exc!r}"))
        return False

    def _check_step(self, current_time, step_size) -> str | None:
        """Why this step cannot be taken (None: it can)."""
        if self._mode != "step":
            return {"instantiated": "doStep before initialization: call fmi2ExitInitializationMode first",
                    "initialization": "doStep in initialization mode: call fmi2ExitInitializationMode first",
                    "terminated": "doStep after fmi2Terminate: call fmi2Reset first"}[self._mode]
        pending = self._pending()
        if pending is not None:
            return f"a refused value or call is pending ({pending})"
        return step_error(current_time, step_size, self._time)

    def terminate(self):
        """fmi2Terminate: no more steps until fmi2Reset."""
        self._mode = "terminated"

    # --- FMU state ---------------------------------------------------------
    # Limits of pythonfmu 0.7.0's C++ wrapper (PySlaveInstance.cpp), not reachable from here:
    # GetFMUstate calls _get_fmu_state() with no argument and overwrites the host's pointer with the new
    # object without releasing the one passed for reuse (each such call leaks a state); FreeFMUstate
    # releases the state but does not set the host's pointer to NULL (a second free of it is a double
    # release). Hosts should pass NULL to fmi2GetFMUstate and forget a state once freed (FMPy does both).

    def _get_fmu_state(self):
        try:
            state = {"format": STATE_FORMAT, "model": self.MODEL, "stamp": self.stamp, "mode": self._mode,
                     "time": self._time, "params": dict(self._params), "values": dict(self._values),
                     "refused": dict(self._refused)}
            state.update(self._save())
            return state
        except Exception as exc:  # noqa: BLE001
            self._refuse("state", f"fmi2GetFMUstate failed: {exc!r}")
            return {"invalid": f"fmi2GetFMUstate failed: {exc!r}"}

    def _set_fmu_state(self, state):
        try:
            self._restore_checked(state)
            self._refused.pop("state", None)
        except Exception as exc:  # noqa: BLE001 - nothing changed; every doStep refuses until a good restore
            self._refuse("state", "fmi2SetFMUstate refused, nothing was changed: "
                         + (str(exc) if isinstance(exc, ValueError) else repr(exc)))

    def _restore_checked(self, state) -> None:
        if not isinstance(state, dict):
            raise ValueError(f"the state is a {type(state).__name__}, not a smartbeam FMU state")
        if "invalid" in state:
            raise ValueError(str(state["invalid"]))
        if state.get("format") != STATE_FORMAT or state.get("model") != self.MODEL:
            raise ValueError(f"the state is of {state.get('model')!r} format {state.get('format')!r}; this FMU "
                             f"takes {self.MODEL!r} format {STATE_FORMAT}")
        if state.get("stamp") != self.stamp:
            raise ValueError(f"the state comes from another build (stamp {state.get('stamp')!r}; this FMU is "
                             f"{self.stamp!r})")
        mode = state.get("mode")
        if mode not in ("instantiated", "initialization", "step", "terminated"):
            raise ValueError(f"state mode {mode!r} is invalid")
        t = state.get("time")
        if not isinstance(t, (int, float)) or isinstance(t, bool) or not math.isfinite(t) or abs(t) > STEP_MAX:
            raise ValueError(f"state time {t!r} is invalid")
        params = state.get("params")
        if not isinstance(params, dict) or set(params) != set(self._params):
            raise ValueError("the state's parameters are not this FMU's")
        for name, v in params.items():
            var = self._vars[name]
            ok = (v in var.items if var.type == "Enumeration" else isinstance(v, bool) if var.type == "Boolean"
                  else isinstance(v, int) and not isinstance(v, bool) if var.type == "Integer"
                  else isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v))
            if not ok:
                raise ValueError(f"state parameter {name} = {v!r} is invalid for a {var.type} parameter")
        values = state.get("values")
        if not isinstance(values, dict) or set(values) != set(self._values):
            raise ValueError("the state's inputs and outputs are not this FMU's")
        for name, v in values.items():
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise ValueError(f"state value {name} = {v!r} is invalid: must be a finite number")
        refused = state.get("refused")
        if not isinstance(refused, dict) or not all(isinstance(m, str) for m in refused.values()):
            raise ValueError("the state's pending refusals are invalid")
        commit = self._restore(state)  # validates the rest; returns the commit (nothing changed yet)
        self._mode, self._time = mode, float(t)
        self._params = dict(params)
        self._values.update({k: float(v) for k, v in values.items()})
        self._refused.clear()  # the same dict: the input setters hold it
        self._refused.update({k: v for k, v in refused.items() if k != "state"})
        commit()

    @staticmethod
    def _stepping(state: dict) -> bool:
        """Whether a state to restore is of an instance that can step (step mode, initialised): its model
        part must then be there -- a state without it would leave an instance that only discards."""
        refused = state.get("refused")
        failed = isinstance(refused, dict) and bool({"initialization", "build"} & set(refused))
        return state.get("mode") == "step" and not failed

    @staticmethod
    def _fmu_state_to_bytes(state):
        try:
            return json.dumps(state, allow_nan=False).encode("utf-8")
        except Exception as exc:  # noqa: BLE001 - the restore of these bytes will say so
            return json.dumps({"invalid": f"the state could not be serialized: {exc!r}"}).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data):
        try:
            state = json.loads(bytes(data).decode("utf-8"),
                               parse_constant=lambda c: (_ for _ in ()).throw(ValueError(f"{c} in the state")))
            return state if isinstance(state, dict) else {"invalid": "the serialized state is not an object"}
        except Exception as exc:  # noqa: BLE001
            return {"invalid": f"the serialized state is not a smartbeam FMU state ({exc})"}

    # --- to implement --------------------------------------------------------

    def _apply_parameter(self, name: str, value) -> None:
        """Validate (raise ValueError naming the parameter) and apply a new parameter value."""
        raise NotImplementedError

    def _initialize(self) -> None:
        raise NotImplementedError

    def do_step(self, current_time: float, step_size: float) -> bool:
        """The step (subclasses: catch everything, answer with :meth:`_step_failed`).

        Parameters
        ----------
        current_time : float
            ``currentCommunicationPoint`` [s]: the FMU's current time.
        step_size : float
            ``communicationStepSize`` [s].

        Returns
        -------
        bool
            True if the step was made (fmi2OK), False if it was refused (fmi2Discard; the state is kept and
            the reason logged).
        """
        raise NotImplementedError

    def _save(self) -> dict:
        raise NotImplementedError

    def _restore(self, state: dict):
        """Validate the subclass part of ``state``; return a function that applies it."""
        raise NotImplementedError
