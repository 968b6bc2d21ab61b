"""The slave of ``SmartBeam.fmu``: the smart cantilever beam (plant).

The model is assembled at initialisation from the parameters (numpy only);
each step is exact for inputs held over the step (closed-form zero-order
hold per mode), for any step size, at O(n) cost.
"""
from __future__ import annotations

import math

import numpy as np

from .config import SmartBeamConfig, validate_parameter
from .interface import per_pair_names
from .model import initial_state, modal_model, output_names
from .plant import DiscretePlant
from .slave import STEP_MAX, SafeSlave

__all__ = ["BeamSlave"]

_OUTPUTS = ("sensor_voltage", "tip_displacement", "tip_velocity")  # the plant's output order
# the loads on the support, made on demand from state and inputs (row of clamp_loads; 2: clamp_force_dynamic)
_CLAMP = {"clamp_force": 0, "clamp_moment": 1, "clamp_force_dynamic": 2}


class BeamSlave(SafeSlave):
    """The slave of ``SmartBeam.fmu`` (see the module docstring).

    Parameters
    ----------
    **kwargs
        Passed to pythonfmu's ``Fmi2Slave`` (``instance_name``, ``resources``, ...).
    """
    MODEL = "SmartBeam"
    DERIVED = frozenset([*_CLAMP, "clamp_mass"])
    description = "Smart flexible cantilever beam with piezoelectric sensor/actuator pair (Euler-Bernoulli FEM)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._plant = None
        self._last_h = None
        self._stale = True  # outputs do not yet follow the parameters (initialization mode)
        # the command inputs and the outputs, in the plant's order (one pair: the names without a number)
        self._names = (per_pair_names("actuator_voltage", self.n_pairs), output_names(self.n_pairs))

    # --- variables ---------------------------------------------------------

    def _apply_parameter(self, name, value):
        validate_parameter(name, value)

    def _parameters_changed(self):
        self._stale = True

    def _output_getter(self, name):
        values = self._values
        row = _CLAMP.get(name)
        if row is not None:
            def get_load():
                if self._stale and self._mode == "initialization":
                    self._initial_outputs()
                if self._plant is None:
                    return 0.0
                a = values["base_acceleration"]
                loads = self._plant.clamp_loads(self._command(), values["tip_force"], a)
                return loads[row] if row < 2 else loads[0] + self._plant.modal.clamp_mass * a
            return get_load
        if name == "clamp_mass":
            def get_mass():
                if self._stale and self._mode in ("instantiated", "initialization"):
                    self._initial_outputs()
                return 0.0 if self._plant is None else self._plant.modal.clamp_mass
            return get_mass

        def get():
            if self._stale and self._mode == "initialization":
                self._initial_outputs()
            return values[name]
        return get

    def _initial_outputs(self):
        """Outputs in initialization mode: those of the current parameters (when they are consistent)."""
        self._stale = False
        try:
            self._build_plant()
        except ValueError:
            return  # reported by fmi2ExitInitializationMode
        self._set_outputs(self._plant.output().tolist())

    def _set_outputs(self, y):
        v = self._values
        if self.n_pairs == 1:
            v["sensor_voltage"], v["tip_displacement"], v["tip_velocity"] = y
        else:
            v.update(zip(self._names[1], y))

    def _command(self):
        """The actuator voltage input: a float for one pair, a list of one per pair for several."""
        v = self._values
        return v["actuator_voltage"] if self.n_pairs == 1 else [v[n] for n in self._names[0]]

    # --- life cycle --------------------------------------------------------

    def _build_plant(self):
        config = SmartBeamConfig.from_parameters(self._params)
        modal = modal_model(config)
        self._plant = DiscretePlant(modal, initial_state(modal.model))
        self._plant_params = dict(self._params)

    def _initialize(self):
        if self._plant is None or self._plant_params != self._params:
            self._build_plant()
        else:
            self._plant.x = initial_state(self._plant.modal.model)
        self._set_outputs(self._plant.output().tolist())
        self._last_h = None
        self._stale = False

    def do_step(self, current_time, step_size):
        try:
            # Fast path: the usual contiguous step of the size used last, nothing pending.
            t = self._time
            if step_size == self._last_h and not self._refused and self._mode == "step" and self.n_pairs == 1:
                tol = 1e-9 * (t if t > 1.0 else 1.0)
                if tol > 1e-3 * step_size:
                    tol = 1e-3 * step_size
                if -tol <= current_time - t <= tol and -STEP_MAX <= t + step_size <= STEP_MAX:
                    v = self._values
                    v["sensor_voltage"], v["tip_displacement"], v["tip_velocity"] = self._plant.step(
                        step_size, v["actuator_voltage"], v["tip_force"], v["base_acceleration"])
                    self._time = current_time + step_size
                    return True
            return self._step(current_time, step_size)
        except Exception as exc:  # noqa: BLE001 - never into pythonfmu (it would be fmi2Fatal)
            return self._step_failed(exc)

    def _step(self, current_time, step_size):
        msg = self._check_step(current_time, step_size)
        if msg is not None:
            self._error(f"step refused, state kept at t = {self._time!r} s: {msg}")
            return False
        v = self._values
        self._set_outputs(self._plant.step(step_size, self._command(), v["tip_force"], v["base_acceleration"]))
        self._time = current_time + step_size
        self._last_h = step_size
        return True

    # --- FMU state ---------------------------------------------------------

    def _save(self):
        p = self._plant
        return {"x": None if p is None else p.state.tolist(),
                "plant_params": None if p is None else dict(self._plant_params)}

    def _restore(self, state):
        x = state.get("x")
        params = state["params"]
        for name, value in params.items():  # every value within its bounds (the patch is checked at init)
            validate_parameter(name, value)
        if x is None:
            if self._stepping(state):
                raise ValueError("the state's plant state x is null, but the state is of an initialised beam in step "
                                 "mode (it would leave an instance that cannot step)")

            def commit():
                self._plant = None
                self._last_h = None
            return commit
        if not isinstance(x, list) or not all(isinstance(e, (int, float)) and not isinstance(e, bool)
                                              and math.isfinite(e) for e in x):
            raise ValueError("the state's plant state must be a list of finite numbers")
        plant_params = state.get("plant_params")
        if plant_params != params:
            raise ValueError("the state's plant was built with other parameters than the state's")
        if self._plant is not None and self._plant_params == plant_params:
            plant = self._plant
        else:
            config = SmartBeamConfig.from_parameters(plant_params)  # validates every value and the patch
            modal = modal_model(config)
            plant = DiscretePlant(modal)
        if len(x) != plant.n_states:
            raise ValueError(f"the state's plant state has {len(x)} values; the plant has {plant.n_states}")
        xs = np.array(x, dtype=float)
        m = plant.modal
        with np.errstate(over="ignore", invalid="ignore"):
            y = np.concatenate([m.C @ xs, m.C_clamp @ xs])
        if not np.all(np.isfinite(y)):
            raise ValueError("the state's outputs would not be finite (its modal state is too large)")

        def commit():
            plant.state = xs
            self._plant, self._plant_params = plant, dict(plant_params)
            self._last_h = None
            self._stale = False
        return commit
