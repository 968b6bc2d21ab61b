"""The one description of both FMUs' interfaces (standard library only).

Every variable of ``SmartBeam.fmu``, ``AvcController.fmu`` and the
disturbance source ``TipForce.fmu`` (a component of the SSP) is described
once here: name, type, causality, variability, unit, description, and for
choices the item names. The slaves register their variables from it; the
build derives the model description's units, enumeration types,
``InitialUnknowns`` and output dependencies from it; the SSP connectors, the
container's mapping and the result columns come from it too.

Start values of parameters are not here: they are the build's (each FMU
carries them in ``resources/build.json``).
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Variable", "BEAM", "CONTROLLER", "SOURCE", "INTERFACES", "UNITS", "RESULT_COLUMNS", "variables",
           "by_name", "enumeration_value", "enumeration_name", "initial_dependencies"]


@dataclass(frozen=True)
class Variable:
    """One FMU variable.

    ``type`` is ``Real``, ``Integer``, ``Boolean`` or ``Enumeration``: a
    choice among ``items`` (values 1, 2, … in that order), declared to FMI as
    an ``Integer`` with ``min``/``max`` and the items in its description --
    not as an FMI ``Enumeration``, which libcosim ignores (an SSP could then
    not set it there). ``structural``: a controller design
    parameter that the build fixed (the FMU refuses any other value).
    ``depends_on``: for an output, the inputs it depends on directly (none
    here: neither FMU has direct feedthrough). ``initial_depends_on``: for an
    output, the knowns of Initialization Mode (inputs and the variables with
    initial = "exact": here the parameters) that its value there depends on
    (its ``InitialUnknowns`` dependencies; without the attribute an importer
    must assume every known, inputs too, and reports an algebraic loop).
    """

    name: str
    type: str
    causality: str
    variability: str
    description: str
    unit: str | None = None
    items: tuple[str, ...] | None = None
    structural: bool = False
    depends_on: tuple[str, ...] = ()
    initial_depends_on: tuple[str, ...] = ()

    @property
    def initial(self) -> str | None:
        return {"parameter": "exact", "output": "calculated"}.get(self.causality)


def _p(name, description, unit=None, type="Real", variability="fixed", **kw):
    return Variable(name, type, "parameter", variability, description, unit, **kw)


BEAM: tuple[Variable, ...] = (
    _p("n_elements", "number of equal beam finite elements (1..1000)", "1", type="Integer"),
    _p("beam_length", "beam length L", "m"),
    _p("beam_width", "width b of beam and patches", "m"),
    _p("beam_thickness", "beam thickness t_b", "m"),
    _p("beam_youngs_modulus", "beam Young's modulus E_b", "Pa"),
    _p("beam_density", "beam density rho_b", "kg/m3"),
    _p("piezo_start", "patch start x_s from the clamp (must fall on an element node)", "m"),
    _p("piezo_length", "patch length l_p (at least one element; its end must fall on an element node)", "m"),
    _p("piezo_thickness", "thickness t_p of each piezo layer", "m"),
    _p("piezo_youngs_modulus", "piezo Young's modulus E_p", "Pa"),
    _p("piezo_density", "piezo density rho_p", "kg/m3"),
    _p("d31", "piezoelectric strain constant d31", "m/V"),
    _p("e31", "piezoelectric stress constant e31 (as given by the reference study)", "1"),
    _p("signal_gain", "sensor signal-conditioning gain G_c", "1"),
    _p("rayleigh_alpha", "Rayleigh damping alpha (C = alpha M + beta K)", "1/s"),
    _p("rayleigh_beta", "Rayleigh damping beta (C = alpha M + beta K)", "s"),
    _p("initial_tip_displacement", "initial tip displacement w0 (static tip-load shape, zero velocity)", "m"),
    _p("actuator_model", "actuator load model: 1 = force_pair (reference study), 2 = moment_pair (pin force)",
       type="Enumeration", items=("force_pair", "moment_pair")),
    Variable("actuator_voltage", "Real", "input", "continuous", "voltage applied to the actuator layer", "V"),
    Variable("tip_force", "Real", "input", "continuous", "transverse force at the free end", "N"),
    # At initialisation the beam rests in its static tip-load shape scaled to w0, with zero velocity
    # (model.initial_state): the tip is at w0 whatever the other parameters, and the sensor voltage
    # V_s = p^T q' (model.sensor_actuator_vectors) and the tip velocity are zero.
    Variable("sensor_voltage", "Real", "output", "continuous", "sensor-layer voltage after signal conditioning",
             "V"),
    Variable("tip_displacement", "Real", "output", "continuous", "transverse displacement of the free end", "m",
             initial_depends_on=("initial_tip_displacement",)),
    Variable("tip_velocity", "Real", "output", "continuous", "transverse velocity of the free end", "m/s"),
)

CONTROLLER: tuple[Variable, ...] = (
    _p("sample_period", "controller sample period T_s (fixed by the build: the design is made for it)", "s",
       structural=True),
    _p("voltage_limit", "actuator saturation V_max (|actuator_voltage| <= V_max)", "V", variability="tunable"),
    _p("target_damping_ratio", "closed-loop damping ratio of every retained mode (fixed by the build)", "1",
       structural=True),
    _p("observer_speed", "observer decay rate / regulator decay rate at the same frequencies (fixed by the build)",
       "1", structural=True),
    _p("direct_gain", "gain g of the direct output feedback mode: u[k+1] = sat(-g V_s[k])", "1",
       variability="tunable"),
    _p("enabled", "controller on (true) or off (false: actuator_voltage = 0)", type="Boolean",
       variability="tunable"),
    _p("control_law", "control law: 1 = pole_placement (+ observer, the study's), 2 = lqg (LQR + Kalman predictor), "
       "3 = ppf (positive position feedback), 4 = direct (u[k+1] = sat(-g V_s[k]))",
       type="Enumeration", items=("pole_placement", "lqg", "ppf", "direct")),
    _p("reduction_method", "design model: 1 = balanced (the study's method), 2 = modal truncation",
       type="Enumeration", items=("balanced", "modal")),
    Variable("sensor_voltage", "Real", "input", "continuous", "measured sensor voltage V_s", "V"),
    # every law starts from a zero command
    Variable("actuator_voltage", "Real", "output", "discrete", "actuator command, held between samples", "V"),
)

SOURCE: tuple[Variable, ...] = (
    _p("amplitude", "force amplitude A (0: no disturbance)", "N"),
    _p("frequency", "burst frequency f (0: a constant force A over the burst)", "Hz"),
    _p("start_time", "burst start t0", "s"),
    _p("duration", "burst duration d: tip_force = A sin(2 pi f (t - t0)) for t0 <= t < t0 + d, else 0", "s"),
    Variable("tip_force", "Real", "output", "discrete",
             "disturbance force at the communication points, to be held over each step", "N",
             initial_depends_on=("amplitude", "frequency", "start_time", "duration")),  # and the start time
)

INTERFACES = {"SmartBeam": BEAM, "AvcController": CONTROLLER, "TipForce": SOURCE}

#: FMI unit definitions: name -> SI base-unit exponents.
UNITS = {
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "s": {"s": 1},
    "1/s": {"s": -1},
    "Hz": {"s": -1},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "kg/m3": {"kg": 1, "m": -3},
    "m/V": {"kg": -1, "m": -1, "s": 3, "A": 1},
    "1": {},
}

#: Columns of every closed-loop result (after ``time``): the beam's outputs, then the command.
RESULT_COLUMNS = ("tip_displacement", "tip_velocity", "sensor_voltage", "actuator_voltage")


def variables(model: str, causality: str | None = None) -> tuple[Variable, ...]:
    """The variables of ``model`` (``SmartBeam``, ``AvcController``, ``TipForce``), optionally of one causality."""
    return tuple(v for v in INTERFACES[model] if causality is None or v.causality == causality)


def by_name(model: str) -> dict[str, Variable]:
    return {v.name: v for v in INTERFACES[model]}


def enumeration_value(var: Variable, item: str) -> int:
    """The Integer value (1-based) of the item name ``item`` of an Enumeration."""
    return var.items.index(item) + 1


def enumeration_name(var: Variable, value: int) -> str:
    return var.items[int(value) - 1]


def initial_dependencies(var: Variable, index: dict[str, int]) -> str:
    """``var``'s InitialUnknowns ``dependencies`` attribute: the model-description indices (``index``: name ->
    index) of its :attr:`Variable.initial_depends_on`, ascending; "" (none of the knowns) if there are none."""
    return " ".join(str(i) for i in sorted(index[d] for d in var.initial_depends_on))
