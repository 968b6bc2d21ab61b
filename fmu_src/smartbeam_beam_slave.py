"""SmartBeam.fmu: the smart cantilever beam (plant) as an FMI 2.0 CS slave.

A thin shell: the physics is the bundled ``smartbeam`` package. The model is
assembled at initialisation from the parameters; each step is exact for
inputs held over the step (zero-order hold), for any step size, with the
discretisation cached per step size.
"""
from __future__ import annotations

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from smartbeam.config import PARAMETER_UNITS, SmartBeamConfig, validate_parameter
from smartbeam.fmu_runtime import TIME_TOL, JsonFMUState, input_error, step_error
from smartbeam.statespace import DiscretePlant, initial_state, state_space_matrices

PARAMETER_DESCRIPTIONS = {
    "n_elements": "number of equal beam finite elements",
    "beam_length": "beam length L",
    "beam_width": "width b of beam and patches",
    "beam_thickness": "beam thickness t_b",
    "beam_youngs_modulus": "beam Young's modulus E_b",
    "beam_density": "beam density rho_b",
    "piezo_start": "patch start x_s from the clamp (must fall on an element node)",
    "piezo_length": "patch length l_p (its end must fall on an element node)",
    "piezo_thickness": "thickness t_p of each piezo layer",
    "piezo_youngs_modulus": "piezo Young's modulus E_p",
    "piezo_density": "piezo density rho_p",
    "d31": "piezoelectric strain constant d31",
    "e31": "piezoelectric stress constant e31 (as given by the reference study)",
    "signal_gain": "sensor signal-conditioning gain G_c",
    "rayleigh_alpha": "Rayleigh damping alpha (C = alpha M + beta K)",
    "rayleigh_beta": "Rayleigh damping beta (C = alpha M + beta K)",
    "initial_tip_displacement": "initial tip displacement w0 (static tip-load shape, zero velocity)",
    "actuator_model": "actuator load model: force_pair (reference study) or moment_pair",
}
INPUTS = {"actuator_voltage": "voltage applied to the actuator layer", "tip_force": "transverse force at the free end"}
_INPUT_ATTRS = {"actuator_voltage": "_u_a", "tip_force": "_f_tip"}  # attributes, for the step's hot path
OUTPUTS = {
    "sensor_voltage": "sensor-layer voltage after signal conditioning",
    "tip_displacement": "transverse displacement of the free end",
    "tip_velocity": "transverse velocity of the free end",
}


class SmartBeam(JsonFMUState, Fmi2Slave):
    author = "smartbeam developers"
    description = "Smart flexible cantilever beam with piezoelectric sensor/actuator pair (Euler-Bernoulli FEM)"
    version = "0.1.0"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._params = SmartBeamConfig().to_parameters()
        self._params.update(globals().get("BUILD_START_VALUES", {}))  # set by build_fmu.py
        self._u_a = self._f_tip = 0.0  # the inputs actuator_voltage and tip_force (see _INPUT_ATTRS)
        self._outputs = [0.0, 0.0, 0.0]  # sensor_voltage, tip_displacement, tip_velocity
        self._bad_input = None
        self._plant = None
        self._plant_params = None
        self._time = 0.0
        self._last_h = None  # step size of the last accepted step (fast path)
        for name in self._params:
            kind = Integer if name == "n_elements" else String if name == "actuator_model" else Real
            self.register_variable(kind(
                name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                initial=Fmi2Initial.exact, description=PARAMETER_DESCRIPTIONS[name],
                getter=lambda n=name: self._params[n], setter=lambda v, n=name: self._set_parameter(n, v)))
        for name, text in INPUTS.items():
            self.register_variable(Real(
                name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                description=text, getter=lambda a=_INPUT_ATTRS[name]: getattr(self, a),
                setter=lambda v, n=name: self._set_input(n, v)))
        for k, (name, text) in enumerate(OUTPUTS.items()):
            self.register_variable(Real(
                name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                initial=Fmi2Initial.calculated, description=text, getter=lambda k=k: self._outputs[k]))

    # --- variables ---------------------------------------------------------

    def _set_parameter(self, name, value):
        # A bad value is refused (the previous one stays) with an exact message; under
        # pythonfmu an exception from a setter is reported as fmi2Fatal.
        if name == "n_elements":
            value = int(value)
        elif name != "actuator_model":
            value = float(value)
        validate_parameter(name, value)
        self._params[name] = value

    def _set_input(self, name, value):
        if value - value != 0.0:  # inf or nan (the finite case costs one subtraction)
            msg = input_error(name, value)
            self._bad_input = msg
            self.log(msg, Fmi2Status.error)
            return
        if name == "actuator_voltage":
            self._u_a = value
        else:
            self._f_tip = value
        if self._bad_input is not None and self._bad_input.startswith(f"input {name} "):
            self._bad_input = None

    # --- life cycle --------------------------------------------------------

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._time = float(start_time)

    def exit_initialization_mode(self):
        self._build()
        self._plant.x = initial_state(self._plant.matrices.model)
        self._outputs = list(self._plant.output())
        self._last_h = None

    def _build(self):
        if self._plant is not None and self._plant_params == self._params:
            return
        try:
            config = SmartBeamConfig.from_parameters(self._params)
        except ValueError as exc:
            raise ValueError(f"SmartBeam parameters rejected at initialization: {exc}") from None
        self._plant = DiscretePlant(state_space_matrices(config))
        self._plant_params = dict(self._params)

    def do_step(self, current_time, step_size):
        # Fast path: the usual contiguous step of the size used last, no pending bad input. Its time
        # tolerance TIME_TOL · max(1, t) never exceeds step_error's, so it accepts no step the checks refuse.
        t = self._time
        tol = TIME_TOL * (t if t > 1.0 else 1.0)
        if step_size == self._last_h and self._bad_input is None and -tol <= current_time - t <= tol:
            self._outputs = self._plant.step(step_size, self._u_a, self._f_tip).tolist()
            self._time = current_time + step_size
            return True
        msg = step_error(current_time, step_size, self._time) or self._bad_input
        if msg is None and self._plant is None:
            msg = "doStep before initialization: call fmi2ExitInitializationMode first"
        if msg is not None:
            self.log(f"step rejected, state kept at t = {self._time!r} s: {msg}", Fmi2Status.error)
            return False
        y = self._plant.step(step_size, self._u_a, self._f_tip)
        self._outputs = y.tolist()
        self._time = current_time + step_size
        self._last_h = step_size
        return True

    # --- FMU state ---------------------------------------------------------

    def _get_fmu_state(self):
        return {
            "params": dict(self._params),
            "inputs": {name: getattr(self, attr) for name, attr in _INPUT_ATTRS.items()},
            "outputs": list(self._outputs),
            "time": self._time,
            "bad_input": self._bad_input,
            # the plant's internal (modal) state, so that a restore is exact
            "x": None if self._plant is None else self._plant.state.tolist(),
            "coordinates": None if self._plant is None else self._plant.coordinates,
        }

    def _set_fmu_state(self, state):
        self._params = dict(state["params"])
        self._outputs = list(state["outputs"])
        self._time = float(state["time"])
        self._bad_input = state["bad_input"]
        self._last_h = None
        for name, attr in _INPUT_ATTRS.items():
            setattr(self, attr, state["inputs"][name])
        if state["x"] is None:
            self._plant = None
        else:
            self._build()
            if state.get("coordinates") != self._plant.coordinates:
                raise ValueError(f"FMU state in {state.get('coordinates')!r} coordinates cannot be restored into a "
                                 f"plant in {self._plant.coordinates!r} coordinates")
            self._plant.state = state["x"]
