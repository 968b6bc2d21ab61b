"""AvcController.fmu: the digital active-vibration controller as an FMI 2.0 CS slave.

It carries its reduced plant models (balanced and modal truncation, written by
``build_fmu.py`` into ``resources/reduced_plant.json``) and designs itself at
initialisation from its parameters (MODEL.md §6). Samples fall at multiples
of ``sample_period``: a communication step that divides it holds the output
between samples; one that is a multiple runs several samples with the input
held; any other is refused.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from smartbeam.config import REDUCTION_METHODS, ControllerSettings
from smartbeam.fmu_runtime import TIME_TOL, JsonFMUState, input_error, step_error

CONTROL_MODES = ("observer", "direct")

PARAMETERS = {
    # name: (default, unit, description)
    "sample_period": (1e-3, "s", "controller sample period T_s"),
    "voltage_limit": (100.0, "V", "actuator saturation V_max (|actuator_voltage| <= V_max)"),
    "target_damping_ratio": (0.1, "1", "closed-loop damping ratio of every retained mode, in (0, 1)"),
    "observer_speed": (2.0, "1", "observer decay rate / regulator decay rate at the same frequencies (> 1)"),
    "direct_gain": (1.0e7, "1", "gain g of the direct output feedback mode: u[k+1] = sat(-g V_s[k])"),
}


class AvcController(JsonFMUState, Fmi2Slave):
    author = "smartbeam developers"
    description = "Observer-based pole-placement vibration controller of the smart beam (discrete time, saturated)"
    version = "0.1.0"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._params = {name: spec[0] for name, spec in PARAMETERS.items()}
        self._params.update(enabled=True, control_mode="observer", reduction_method="balanced")
        self._params.update(globals().get("BUILD_START_VALUES", {}))  # set by build_fmu.py
        self.sensor_voltage = 0.0
        self.actuator_voltage = 0.0
        self._last_u = 0.0
        self._bad_input = None
        self._time = 0.0
        self._law = None
        self._law_params = None
        self._fast_h = None  # sample period of the built law (fast stepping path)
        self._on_grid = False  # is the current time a sample instant?
        for name, (_, _, text) in PARAMETERS.items():
            self.register_variable(Real(
                name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                initial=Fmi2Initial.exact, description=text,
                getter=lambda n=name: self._params[n], setter=lambda v, n=name: self._set_parameter(n, v)))
        self.register_variable(Boolean(
            "enabled", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
            initial=Fmi2Initial.exact, description="controller on (true) or off (false: actuator_voltage = 0)",
            getter=lambda: self._params["enabled"], setter=lambda v: self._set_parameter("enabled", bool(v))))
        self.register_variable(String(
            "control_mode", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
            initial=Fmi2Initial.exact, description="observer (pole placement + observer) or direct (u = -g V_s)",
            getter=lambda: self._params["control_mode"], setter=lambda v: self._set_parameter("control_mode", v)))
        self.register_variable(String(
            "reduction_method", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
            initial=Fmi2Initial.exact, description="design model: balanced (study's method) or modal truncation",
            getter=lambda: self._params["reduction_method"],
            setter=lambda v: self._set_parameter("reduction_method", v)))
        self.register_variable(Real(
            "sensor_voltage", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
            description="measured sensor voltage V_s", setter=self._set_input))
        self.register_variable(Real(
            "actuator_voltage", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
            initial=Fmi2Initial.calculated, description="actuator command, held between samples"))

    # --- variables ---------------------------------------------------------

    def _set_parameter(self, name, value):
        if name == "control_mode" and value not in CONTROL_MODES:
            raise ValueError(f"parameter control_mode = {value!r} is invalid: must be one of {', '.join(CONTROL_MODES)}")
        if name == "reduction_method" and value not in REDUCTION_METHODS:
            raise ValueError(f"parameter reduction_method = {value!r} is invalid: "
                             f"must be one of {', '.join(REDUCTION_METHODS)}")
        if name in PARAMETERS:
            value = float(value)
            if not math.isfinite(value) or (value <= 0 and name != "direct_gain"):
                raise ValueError(f"parameter {name} = {value!r} is invalid: must be a finite number"
                                 + ("" if name == "direct_gain" else " > 0"))
        self._params[name] = value

    def _set_input(self, value):
        if value - value != 0.0:  # inf or nan (the finite case costs one subtraction)
            msg = input_error("sensor_voltage", value)
            self._bad_input = msg
            self.log(msg, Fmi2Status.error)
            return
        self.sensor_voltage = value
        self._bad_input = None

    # --- design ------------------------------------------------------------

    def _settings(self):
        p = self._params
        return ControllerSettings(sample_period=p["sample_period"], target_damping_ratio=p["target_damping_ratio"],
                                  observer_speed=p["observer_speed"], voltage_limit=p["voltage_limit"],
                                  reduction_method=p["reduction_method"])

    def _build(self):
        if self._law is not None and self._law_params == self._params:
            return
        from smartbeam.compensator import DirectFeedback, design_compensator

        p = self._params
        try:
            settings = self._settings()
        except ValueError as exc:
            raise ValueError(f"AvcController parameters rejected at initialization: {exc}") from None
        if p["control_mode"] == "direct":
            law = DirectFeedback(p["direct_gain"], settings.sample_period, settings.voltage_limit)
        else:
            resource = Path(self.resources) / "reduced_plant.json"
            model = json.loads(resource.read_text())["models"][p["reduction_method"]]
            law = design_compensator(model["A"], model["B"], model["C"], settings)
        self._law, self._law_params = law, dict(p)
        self._fast_h = settings.sample_period
        self._enabled = bool(p["enabled"])

    def exit_initialization_mode(self):
        self._build()
        self._law.reset()
        self._last_u = self._law.output() if self._enabled else 0.0
        self.actuator_voltage = self._last_u
        e = self._samples(self._time)
        self._on_grid = abs(e - round(e)) <= TIME_TOL * max(1.0, abs(e))

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._time = float(start_time)

    # --- stepping ----------------------------------------------------------

    def _samples(self, t):
        """Sample index of time t as a float (integral at sample instants)."""
        return t / self._params["sample_period"]

    def do_step(self, current_time, step_size):
        # Fast path: one sample period from a sample instant (the usual co-simulation step).
        # The master's t_k = k h and our t_{k-1} + h may differ in the last bits: compare with
        # TIME_TOL · max(1, t), which never exceeds step_error's tolerance.
        t = self._time
        tol = TIME_TOL * (t if t > 1.0 else 1.0)
        if (step_size == self._fast_h and self._on_grid and self._bad_input is None
                and -tol <= current_time - t <= tol):
            law = self._law
            self._last_u = law.step(self.sensor_voltage)
            self.actuator_voltage = law.output() if self._enabled else 0.0
            self._time = current_time + step_size
            return True
        msg = step_error(current_time, step_size, self._time) or self._bad_input
        if msg is None and self._law is None:
            msg = "doStep before initialization: call fmi2ExitInitializationMode first"
        T = self._params["sample_period"]
        if msg is None:
            r = step_size / T
            m = round(r) if r >= 1 else round(1 / r)
            if abs((r if r >= 1 else 1 / r) - m) > TIME_TOL * m:
                msg = (f"communicationStepSize = {step_size!r} s is invalid: must be a divisor or a multiple "
                       f"of sample_period = {T!r} s")
        if msg is not None:
            self.log(f"step rejected, state kept at t = {self._time!r} s: {msg}", Fmi2Status.error)
            return False
        end = current_time + step_size
        first = math.ceil(self._samples(current_time) - TIME_TOL)
        stop = math.ceil(self._samples(end) - TIME_TOL)  # samples first..stop-1 lie in [t, t + h)
        law, y = self._law, self.sensor_voltage
        for _ in range(first, stop):
            self._last_u = law.step(y)
        e = self._samples(end)
        at_sample = abs(e - round(e)) <= TIME_TOL * max(1.0, e)
        u = law.output() if at_sample else self._last_u
        self.actuator_voltage = u if self._enabled else 0.0
        self._time = end
        self._on_grid = at_sample
        return True

    # --- FMU state ---------------------------------------------------------

    def _get_fmu_state(self):
        law = self._law
        state = {"params": dict(self._params), "sensor_voltage": self.sensor_voltage,
                 "actuator_voltage": self.actuator_voltage, "last_u": self._last_u, "time": self._time,
                 "bad_input": self._bad_input, "on_grid": self._on_grid, "law_state": None}
        if law is not None:
            state["law_state"] = (law.u_next if hasattr(law, "u_next")
                                  else {"x_hat": law.x_hat.tolist(), "u": law.output()})
        return state

    def _set_fmu_state(self, state):
        self._params = dict(state["params"])
        self.sensor_voltage = state["sensor_voltage"]
        self.actuator_voltage = state["actuator_voltage"]
        self._last_u = state["last_u"]
        self._time = float(state["time"])
        self._bad_input = state["bad_input"]
        self._on_grid = state["on_grid"]
        if state["law_state"] is None:
            self._law = None
            return
        self._build()
        if hasattr(self._law, "u_next"):
            self._law.u_next = float(state["law_state"])
        else:
            import numpy as np

            self._law.set_state(np.array(state["law_state"]["x_hat"], dtype=float), state["law_state"]["u"])
