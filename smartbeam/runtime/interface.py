"""The one description of both FMUs' interfaces and their rules (standard library only).

Every variable of ``SmartBeam.fmu``, ``AvcController.fmu`` and the
disturbance source ``TipForce.fmu`` (a component of the SSP) is described
once here: name, type, causality, variability, unit, description, for
choices the item names, and for parameters the library configuration field
it maps to, its default and its bounds (from :data:`~.bounds.BOUNDS`). Everything else is
derived from this table: the slaves register their variables from it; both
kinds of model description, the standalone C's variable tables, the SSP
connectors, the container's mapping and the result columns come from it;
the configuration's choice tuples, its FMU-name map and its defaults too
(:mod:`.config`); and :func:`split_parameters` sorts a flat parameter set
into the beam, the controller's design and the running controller for the
command line and the sweeps alike. :data:`LOOP` is the closed loop's wiring.
"""
from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from .bounds import BOUNDS

__all__ = ["Variable", "BEAM", "PER_PAIR", "interface", "pairs_of", "loop", "result_columns", "expand_wiring",
           "per_pair_names",
           "CONTROLLER", "SOURCE", "INTERFACES", "UNITS", "RESULT_COLUMNS", "LOOP",
           "CONFIG_CLASSES", "COMPONENT_NAMES", "DESIGN_ONLY_SETTINGS", "component_connections", "variables",
           "by_name", "choice_items", "enumeration_value", "enumeration_name", "initial_dependencies",
           "start_values", "split_parameters"]

#: The library's configuration classes by the first part of a :attr:`Variable.field`: the beam's
#: fields are paths in ``SmartBeamConfig`` (``"patch.start"``), the controller's fields of
#: ``ControllerSettings`` (``"sample_period"``).
CONFIG_CLASSES = {"beam": "BeamProperties", "patch": "PiezoPatch", "mesh": "Mesh", "damping": "Damping",
                  "experiment": "Experiment"}


@dataclass(frozen=True)
class Variable:
    """One FMU variable.

    ``type`` is ``Real``, ``Integer``, ``Boolean`` or ``Enumeration``: a
    choice among ``items`` (values 1, 2, … in that order), declared to FMI as
    an ``Integer`` with ``min``/``max`` and the items in its description --
    not as an FMI ``Enumeration``, which libcosim ignores (an SSP could then
    not set it there). ``structural``: a controller design
    parameter that the build fixed (the FMU refuses any other value).
    ``depends_on``: for an output, the inputs it depends on directly (the
    beam's loads on its support depend on every input; no other output has
    direct feedthrough). ``initial_depends_on``: for an
    output, the knowns of Initialization Mode (inputs and the variables with
    initial = "exact": here the parameters) that its value there depends on
    (its ``InitialUnknowns`` dependencies; without the attribute an importer
    must assume every known, inputs too, and reports an algebraic loop).

    For parameters: ``field`` is the library configuration field the
    parameter maps to (a path in ``SmartBeamConfig`` for the beam, a field of
    ``ControllerSettings`` for the controller; None: a run-time parameter of
    the FMU alone), ``default`` its default (the configuration's default, or
    the FMU's start value when no configuration carries it), ``bounds`` the
    closed interval ``(lowest, highest, reason)`` its values must lie in (None:
    any finite value, or the choices), and ``design`` whether the controller's
    designs depend on it (a new value is a new build).

    Parameters
    ----------
    name : str
        The variable's name in the FMU.
    type : str
        ``Real``, ``Integer``, ``Boolean`` or ``Enumeration``.
    causality : str
        ``parameter``, ``input``, ``output`` or ``calculatedParameter`` (a value the FMU computes from its
        parameters).
    variability : str
        ``fixed``, ``tunable``, ``continuous`` or ``discrete``.
    description : str
        Its description in the model description.
    unit : str, optional
        Its unit, a key of :data:`UNITS` (None: none).
    items : tuple of str, optional
        A choice's item names, in the order of their values 1, 2, … (None: no choice).
    structural : bool
        A controller design parameter that the build fixed.
    depends_on : tuple of str
        An output's direct dependencies on inputs.
    initial_depends_on : tuple of str
        An output's knowns of Initialization Mode that its value there depends on.
    field : str, optional
        A parameter's library configuration field (None: a run-time parameter of the FMU alone).
    default : object, optional
        A parameter's default.
    bounds : tuple of (float, float, str), optional
        A parameter's closed interval ``(lowest, highest, reason)`` (None: any finite value, or the choices).
    design : bool
        Whether the controller's designs depend on the parameter.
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
    field: str | None = None
    default: Any = None
    bounds: tuple[float, float, str] | None = None
    design: bool = False

    def check_bounds(self, value) -> None:
        """Raise ValueError unless ``value`` is a finite number within :attr:`bounds` (any, without bounds).

        The one message of every FMU's bounded parameters: ``parameter NAME = VALUE is invalid: must lie in
        [LOW, HIGH] UNIT (REASON)`` (integers written in full, no unit for a number of unit ``1``).

        Parameters
        ----------
        value : float or int
            The value to check.

        Raises
        ------
        ValueError
            Naming the parameter, its value and what is allowed.
        """
        if self.bounds is None:
            return
        lo, hi, why = self.bounds
        if not (value - value == 0 and lo <= value <= hi):  # (inf - inf and nan - nan are nan)
            span = f"[{int(lo)}, {int(hi)}]" if self.type == "Integer" else f"[{lo:g}, {hi:g}]"
            unit = "" if self.unit in (None, "1") else f" {self.unit}"
            raise ValueError(f"parameter {self.name} = {value!r} is invalid: must lie in {span}{unit} ({why})")

    @property
    def initial(self) -> str | None:
        """The FMI ``initial`` attribute: ``exact`` for parameters, ``calculated`` for outputs and calculated
        parameters, else None."""
        return {"parameter": "exact", "output": "calculated", "calculatedParameter": "calculated"}.get(self.causality)


def _bounds_key(owner: str, field: str | None, name: str) -> tuple[str, str]:
    if field is None:
        return owner, name
    if owner == "SmartBeam":
        group, _, attr = field.rpartition(".")
        return CONFIG_CLASSES.get(group, "SmartBeamConfig"), attr
    return "ControllerSettings", field


def _p(owner, name, description, unit=None, type="Real", variability="fixed", field=None, default=None, **kw):
    return Variable(name, type, "parameter", variability, description, unit, field=field, default=default,
                    bounds=BOUNDS.get(_bounds_key(owner, field, name)), **kw)


def _b(*args, **kw):
    return _p("SmartBeam", *args, **kw)


def _c(*args, **kw):
    return _p("AvcController", *args, **kw)


def _s(*args, **kw):
    return _p("TipForce", *args, **kw)


def _m(*args, **kw):
    return _p("Support", *args, **kw)


_INPUTS = ("actuator_voltage", "tip_force", "base_acceleration")
#: the beam parameters its initial shape depends on (all but the damping)
_SHAPE = ("n_elements", "beam_length", "beam_width", "beam_thickness", "beam_youngs_modulus", "beam_density",
          "piezo_start", "piezo_length", "piezo_thickness", "piezo_youngs_modulus", "piezo_density", "d31",
          "initial_tip_displacement", "actuator_model")

BEAM: tuple[Variable, ...] = (
    _b("n_elements", "number of equal beam finite elements (1..1000)", "1", type="Integer", field="mesh.n_elements",
       default=4),
    _b("beam_length", "beam length L", "m", field="beam.length", default=0.3),
    _b("beam_width", "width b of beam and patches", "m", field="beam.width", default=0.03),
    _b("beam_thickness", "beam thickness t_b", "m", field="beam.thickness", default=0.5e-3),
    _b("beam_youngs_modulus", "beam Young's modulus E_b", "Pa", field="beam.youngs_modulus", default=193.06e9),
    _b("beam_density", "beam density rho_b", "kg/m3", field="beam.density", default=8030.0),
    _b("piezo_start", "patch start x_s from the clamp (must fall on an element node)", "m", field="patch.start",
       default=0.075),
    _b("piezo_length", "patch length l_p (at least one element; its end must fall on an element node)", "m",
       field="patch.length", default=0.075),
    _b("piezo_thickness", "thickness t_p of each piezo layer", "m", field="patch.thickness", default=0.35e-3),
    _b("piezo_youngs_modulus", "piezo Young's modulus E_p", "Pa", field="patch.youngs_modulus", default=68e9),
    _b("piezo_density", "piezo density rho_p", "kg/m3", field="patch.density", default=7700.0),
    _b("d31", "piezoelectric strain constant d31", "m/V", field="patch.d31", default=125e-12),
    _b("e31", "piezoelectric stress constant e31 (as given by the reference study)", "1", field="patch.e31",
       default=10.5e-3),
    _b("signal_gain", "sensor signal-conditioning gain G_c", "1", field="patch.signal_gain", default=100.0),
    _b("rayleigh_alpha", "Rayleigh damping alpha (C = alpha M + beta K)", "1/s", field="damping.alpha",
       default=1e-3),
    _b("rayleigh_beta", "Rayleigh damping beta (C = alpha M + beta K)", "s", field="damping.beta", default=1e-4),
    _b("initial_tip_displacement", "initial tip displacement w0 (static tip-load shape, zero velocity)", "m",
       field="experiment.initial_tip_displacement", default=0.01),
    _b("actuator_model", "actuator load model: 1 = force_pair (reference study), 2 = moment_pair (pin force)",
       type="Enumeration", items=("force_pair", "moment_pair"), field="actuator_model", default="force_pair"),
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
    # The mounted beam's variables come last: no value reference of the clamped beam's moved.
    Variable("base_acceleration", "Real", "input", "continuous",
             "transverse acceleration of the clamp (the support's motion; the displacement outputs are relative "
             "to the clamp)", "m/s2"),
    # The loads on the support close the beam's momentum balances (model.ModalModel): they depend directly on
    # every input (the base acceleration through the clamp node's mass, ModalModel.clamp_mass), and in
    # initialization on the initial shape, hence on every parameter that shapes the beam.
    Variable("clamp_force", "Real", "output", "continuous",
             "transverse force of the beam on its support (positive along the displacement)", "N",
             depends_on=_INPUTS, initial_depends_on=_SHAPE + _INPUTS),
    Variable("clamp_moment", "Real", "output", "continuous",
             "moment of the beam on its support about the clamp (positive in the sense of the slope)", "N.m",
             depends_on=_INPUTS, initial_depends_on=_SHAPE + _INPUTS),
    # For coupling without iteration: clamp_force = clamp_force_dynamic - clamp_mass * base_acceleration, where
    # clamp_force_dynamic does not depend on base_acceleration directly; a support adds clamp_mass to its own.
    Variable("clamp_force_dynamic", "Real", "output", "continuous",
             "clamp_force + clamp_mass * base_acceleration: the force on the support without its direct "
             "feedthrough of base_acceleration (a support that adds clamp_mass to its own mass couples to it "
             "without an algebraic loop)", "N",
             depends_on=_INPUTS[:2], initial_depends_on=_SHAPE + _INPUTS[:2]),
    Variable("clamp_mass", "Real", "calculatedParameter", "fixed",
             "the mass the support carries directly: d clamp_force / d base_acceleration = -clamp_mass (the clamp "
             "node's mass, condensed; it falls with the element length)", "kg",
             initial_depends_on=("n_elements", "beam_length", "beam_width", "beam_thickness", "beam_density",
                                 "piezo_start", "piezo_length", "piezo_thickness", "piezo_density")),  # the mass
)

CONTROLLER: tuple[Variable, ...] = (
    _c("sample_period", "controller sample period T_s (fixed by the build: the design is made for it)", "s",
       structural=True, design=True, field="sample_period", default=1e-3),
    _c("voltage_limit", "actuator saturation V_max (|actuator_voltage| <= V_max)", "V", variability="tunable",
       design=True, field="voltage_limit", default=100.0),
    _c("target_damping_ratio", "closed-loop damping ratio of every retained mode (fixed by the build)", "1",
       structural=True, design=True, field="target_damping_ratio", default=0.1),
    _c("observer_speed", "observer decay rate / regulator decay rate at the same frequencies (fixed by the build)",
       "1", structural=True, design=True, field="observer_speed", default=2.0),
    _c("direct_gain", "gain g of the direct output feedback mode: u[k+1] = sat(-g V_s[k])", "1",
       variability="tunable", default=1.0e7),
    _c("enabled", "controller on (true) or off (false: actuator_voltage = 0)", type="Boolean",
       variability="tunable", default=True),
    _c("control_law", "control law: 1 = pole_placement (+ observer, the study's), 2 = lqg (LQR + Kalman predictor), "
       "3 = ppf (positive position feedback), 4 = direct (u[k+1] = sat(-g V_s[k])), 5 = pid (PID with a leaky "
       "integral, a filtered derivative and anti-windup)",
       type="Enumeration", items=("pole_placement", "lqg", "ppf", "direct", "pid"), field="control_law",
       default="pole_placement"),
    _c("reduction_method", "design model: 1 = balanced (the study's method), 2 = modal truncation",
       type="Enumeration", items=("balanced", "modal"), field="reduction_method", default="balanced"),
    Variable("sensor_voltage", "Real", "input", "continuous", "measured sensor voltage V_s", "V"),
    # every law starts from a zero command
    Variable("actuator_voltage", "Real", "output", "discrete", "actuator command, held between samples", "V"),
)

def _source(model: str, output: str, unit: str, what: str) -> tuple[Variable, ...]:
    """A signal source's variables (TipForce, BaseExcitation): the signal's parameters and its output."""
    def p(*args, **kw):
        return _p(model, *args, **kw)

    return (
        p("amplitude", f"{what} amplitude A (0: none; the RMS for noise)", unit, default=0.0),
        p("frequency", "burst frequency f (0: a constant A over the window); a sweep's start frequency; the "
          "noise's upper band edge", "Hz", default=0.0),
        p("start_time", "window start t0", "s", default=0.0),
        p("duration", "window duration d: the signal for t0 <= t < t0 + d, else 0", "s", default=1e9),
        Variable(output, "Real", "output", "continuous",
                 f"{what} (Co-Simulation: its value at the communication points, to be held over each step)", unit,
                 initial_depends_on=("amplitude", "frequency", "start_time", "duration", "signal", "frequency_end",
                                     "seed")),  # and the start time
        # the signal kinds came later: after the output, no value reference moved
        p("signal", "signal: 1 = burst (A sin(2 pi f (t - t0)), or A for f = 0), 2 = sweep (linear swept sine from "
          "frequency to frequency_end over the window), 3 = noise (band-limited, RMS A up to frequency, a "
          "random-phase multisine of 64 lines)", type="Enumeration", items=("burst", "sweep", "noise"),
          default="burst"),
        p("frequency_end", "a sweep's end frequency (at t0 + d)", "Hz", default=0.0),
        p("seed", "the noise's seed (its phases: splitmix64)", "1", type="Integer", default=0),
    )


SOURCE: tuple[Variable, ...] = _source("TipForce", "tip_force", "N", "disturbance force")
#: The sources' signals as the clamp's prescribed acceleration (a shaker table; to the beam's base_acceleration).
BASE_SOURCE: tuple[Variable, ...] = _source("BaseExcitation", "base_acceleration", "m/s2", "base acceleration")

#: The support the mounted beam is clamped to: a mass on a spring and damper to the ground (SmartBeamOnSupport.ssp).
#: ``(m + m_a) a = drive_force + beam_force - c z' - k z`` with ``z`` relative to the ground, ``a = z'' + a_g``
#: absolute; ``m_a`` (attached_mass) is the attached bodies' directly carried mass (the beam's clamp_mass), whose
#: force ``-m_a a`` their ``beam_force`` leaves out (the beam's clamp_force_dynamic).
SUPPORT: tuple[Variable, ...] = (
    _m("support_mass", "mass m of the support", "kg", default=0.05),
    _m("support_stiffness", "stiffness k of the spring from the support to the ground (0: a free mass)", "N/m",
       default=500.0),
    _m("support_damping", "damping c of the damper from the support to the ground", "N.s/m", default=0.1),
    _m("attached_mass", "mass m_a the attached bodies load the support with directly (the beam's clamp_mass; "
       "their beam_force must then leave out -m_a * acceleration, as the beam's clamp_force_dynamic does)", "kg",
       default=0.0),
    Variable("drive_force", "Real", "input", "continuous", "external force on the support", "N"),
    Variable("ground_acceleration", "Real", "input", "continuous",
             "acceleration of the ground the spring and damper stand on", "m/s2"),
    Variable("beam_force", "Real", "input", "continuous",
             "force of the attached bodies on the support, less -attached_mass * acceleration (connect the "
             "beam's clamp_force_dynamic)", "N"),
    Variable("acceleration", "Real", "output", "continuous",
             "absolute acceleration of the support (connect to the beam's base_acceleration)", "m/s2",
             depends_on=("drive_force", "beam_force"),
             initial_depends_on=("support_mass", "attached_mass", "drive_force", "beam_force")),
    Variable("displacement", "Real", "output", "continuous", "displacement z of the support from the ground", "m"),
    Variable("velocity", "Real", "output", "continuous", "velocity of the support relative to the ground", "m/s"),
)

INTERFACES = {"SmartBeam": BEAM, "AvcController": CONTROLLER, "TipForce": SOURCE, "Support": SUPPORT,
              "BaseExcitation": BASE_SOURCE}

#: FMI unit definitions: name -> SI base-unit exponents.
UNITS = {
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "s": {"s": 1},
    "1/s": {"s": -1},
    "Hz": {"s": -1},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "m/s2": {"m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "kg": {"kg": 1},
    "kg/m3": {"kg": 1, "m": -3},
    "m/V": {"kg": -1, "m": -1, "s": 3, "A": 1},
    "1": {},
}

#: Columns of every closed-loop result (after ``time``): the beam's outputs, then the command.
RESULT_COLUMNS = ("tip_displacement", "tip_velocity", "sensor_voltage", "actuator_voltage")

def result_columns(n_pairs: int = 1) -> tuple[str, ...]:
    """The columns of a closed-loop result (after ``time``): :data:`RESULT_COLUMNS` for one pair; for several the
    tip's two, then ``sensor_voltage[k]`` and ``actuator_voltage[k]`` per pair.

    Parameters
    ----------
    n_pairs : int
        The number of sensor/actuator pairs.

    Returns
    -------
    tuple of str
    """
    if n_pairs <= 1:
        return RESULT_COLUMNS
    return ("tip_displacement", "tip_velocity", *per_pair_names("sensor_voltage", n_pairs),
            *per_pair_names("actuator_voltage", n_pairs))


#: The closed loop's wiring, ``(from FMU, its output, to FMU, its input)``: the beam's measurement to the
#: controller, its command back, and the disturbance source's force to the beam's tip. The FMPy master, the
#: SSP, the container and the other engines all wire the loop from this.
LOOP: tuple[tuple[str, str, str, str], ...] = (
    ("SmartBeam", "sensor_voltage", "AvcController", "sensor_voltage"),
    ("AvcController", "actuator_voltage", "SmartBeam", "actuator_voltage"),
    ("TipForce", "tip_force", "SmartBeam", "tip_force"),
)

#: The name of each FMU as a component of the closed loop (in the SSP, the container and libcosim).
COMPONENT_NAMES = {"SmartBeam": "beam", "AvcController": "controller", "TipForce": "disturbance",
                   "Support": "support", "BaseExcitation": "ground"}

#: The mounted beam's wiring in SmartBeamOnSupport.ssp, ``(from FMU, its output, to FMU, its input)``: the closed
#: loop, the support's motion to the clamp and the clamp's force back (without its feedthrough, which the support
#: carries as attached_mass: no algebraic loop), and the sources driving the support: a force on it, and the motion
#: of the ground it stands on (a prescribed motion).
MOUNT: tuple[tuple[str, str, str, str], ...] = (
    ("SmartBeam", "sensor_voltage", "AvcController", "sensor_voltage"),
    ("AvcController", "actuator_voltage", "SmartBeam", "actuator_voltage"),
    ("Support", "acceleration", "SmartBeam", "base_acceleration"),
    ("SmartBeam", "clamp_force_dynamic", "Support", "beam_force"),
    ("TipForce", "tip_force", "Support", "drive_force"),
    ("BaseExcitation", "base_acceleration", "Support", "ground_acceleration"),
)


def component_connections(feedback_only: bool = False, n_pairs: int = 1) -> tuple[tuple[str, str, str, str], ...]:
    """:data:`LOOP` with component names (:data:`COMPONENT_NAMES`): ``(from, output, to, input)``.

    Parameters
    ----------
    feedback_only : bool
        Only the feedback loop between beam and controller (without the disturbance source).
    n_pairs : int
        The number of sensor/actuator pairs (each pair's measurement and command its own connection).

    Returns
    -------
    tuple of (str, str, str, str)
        The connections in :data:`LOOP`'s order.
    """
    return tuple((COMPONENT_NAMES[a], av, COMPONENT_NAMES[b], bv) for a, av, b, bv in loop(n_pairs)
                 if not (feedback_only and "TipForce" in (a, b)))


#: ``ControllerSettings`` fields that are design settings only (no FMU variable carries them): each value is a
#: build. Kept in step with ``ControllerSettings`` by a test.
DESIGN_ONLY_SETTINGS = ("reduction_order", "lqg_state_weight", "lqg_input_weight", "lqg_process_noise",
                        "lqg_sensor_noise", "ppf_damping", "ppf_gain_fraction", "ppf_washout")


#: The variables there is one of per sensor/actuator pair (``name[k]`` in an FMU of several pairs): the beam's
#: patch parameters, its command input and its sensor output; the controller's measurement input, its command
#: output and its direct-feedback gain.
#: The beam parameters of a patch (the ones a pair number may follow).
_PATCH_PARAMETERS = frozenset(v.name for v in BEAM if (v.field or "").startswith("patch."))

PER_PAIR = {
    "SmartBeam": frozenset({*_PATCH_PARAMETERS, "actuator_voltage", "sensor_voltage"}),
    "AvcController": frozenset({"sensor_voltage", "actuator_voltage", "direct_gain"}),
}


def _pair_copy(var: Variable, k: int, n_pairs: int, per_pair: frozenset) -> Variable:
    def names(deps: tuple[str, ...]) -> tuple[str, ...]:
        return tuple(x for d in deps for x in (per_pair_names(d, n_pairs) if d in per_pair else (d,)))

    if k == 0:  # a variable of the whole beam: only its dependencies are per pair
        return replace(var, depends_on=names(var.depends_on), initial_depends_on=names(var.initial_depends_on))
    return replace(var, name=f"{var.name}[{k}]", description=f"{var.description} (pair {k})",
                   depends_on=names(var.depends_on), initial_depends_on=names(var.initial_depends_on))


def per_pair_names(name: str, n_pairs: int) -> tuple[str, ...]:
    """``name`` once per pair: ``(name,)`` for one pair or none, ``name[1]`` … ``name[p]`` for ``p``.

    Parameters
    ----------
    name : str
        The variable's name for one pair.
    n_pairs : int
        The number of sensor/actuator pairs.

    Returns
    -------
    tuple of str
    """
    return (name,) if n_pairs <= 1 else tuple(f"{name}[{k}]" for k in range(1, n_pairs + 1))


def interface(model: str, n_pairs: int = 1) -> tuple[Variable, ...]:
    """The variables of ``model``'s FMU built for ``n_pairs`` sensor/actuator pairs.

    One pair (or a model without pairs): :data:`INTERFACES`' table, unchanged. Several: each variable of
    :data:`PER_PAIR` in its place as ``name[1]`` … ``name[p]`` (FMI 2.0's structured naming of an array's
    elements), described "… (pair k)", and every dependency on it on all of them. The number of pairs is
    structural, a build's choice, so the value references of an FMU of several pairs are its own.

    Parameters
    ----------
    model : str
        ``SmartBeam``, ``AvcController``, ``TipForce``, ``Support`` or ``BaseExcitation``.
    n_pairs : int
        The number of sensor/actuator pairs (1 .. :data:`PAIRS_MAX`).

    Returns
    -------
    tuple of Variable
        In interface order.

    Raises
    ------
    KeyError
        If ``model`` is none of these.
    ValueError
        If ``n_pairs`` is not an integer in ``1 ..`` :data:`PAIRS_MAX`.
    """
    spec = INTERFACES[model]
    if isinstance(n_pairs, bool) or not isinstance(n_pairs, int) or not 1 <= n_pairs <= PAIRS_MAX:
        raise ValueError(f"n_pairs = {n_pairs!r} is invalid: must be an integer in [1, {PAIRS_MAX}]")
    per_pair = PER_PAIR.get(model)
    if n_pairs == 1 or not per_pair:
        return spec
    return tuple(_pair_copy(v, k, n_pairs, per_pair) for v in spec
                 for k in (range(1, n_pairs + 1) if v.name in per_pair else (0,)))


def variables(model: str, causality: str | None = None, n_pairs: int = 1) -> tuple[Variable, ...]:
    """The variables of ``model`` (``SmartBeam``, ``AvcController``, ``TipForce``), optionally of one causality.

    Parameters
    ----------
    model : str
        ``SmartBeam``, ``AvcController`` or ``TipForce``.
    causality : str, optional
        ``parameter``, ``input`` or ``output``; None: every variable.
    n_pairs : int
        The number of sensor/actuator pairs of the FMU (:func:`interface`).

    Returns
    -------
    tuple of Variable
        In interface order.

    Raises
    ------
    KeyError
        If ``model`` is none of the three.
    """
    return tuple(v for v in interface(model, n_pairs) if causality is None or v.causality == causality)


def by_name(model: str, n_pairs: int = 1) -> dict[str, Variable]:
    """The variables of ``model`` by name.

    Parameters
    ----------
    model : str
        ``SmartBeam``, ``AvcController`` or ``TipForce``.
    n_pairs : int
        The number of sensor/actuator pairs of the FMU (:func:`interface`).

    Returns
    -------
    dict of str to Variable
        ``{name: variable}`` in interface order.

    Raises
    ------
    KeyError
        If ``model`` is none of the three.
    """
    return {v.name: v for v in interface(model, n_pairs)}


def pairs_of(names) -> int:
    """The number of sensor/actuator pairs of an FMU with the variable names ``names``: ``p`` if it has
    ``sensor_voltage[1]`` … ``sensor_voltage[p]``, else 1.

    Parameters
    ----------
    names : iterable of str
        An FMU's variable names.

    Returns
    -------
    int
    """
    names = set(names)
    p = 0
    while f"sensor_voltage[{p + 1}]" in names:
        p += 1
    return max(p, 1)


def loop(n_pairs: int = 1) -> tuple[tuple[str, str, str, str], ...]:
    """:data:`LOOP` for ``n_pairs`` pairs: the measurement and the command once per pair (``name[k]``).

    Parameters
    ----------
    n_pairs : int
        The number of sensor/actuator pairs.

    Returns
    -------
    tuple of (str, str, str, str)
    """
    return expand_wiring(LOOP, n_pairs)


def expand_wiring(wiring, n_pairs: int, model_of: Mapping[str, str] | None = None):
    """``wiring`` (``(from, output, to, input)`` connections) for ``n_pairs`` pairs: a connection between two
    variables of one per pair (:data:`PER_PAIR`) becomes one per pair, ``name[k]`` to ``name[k]``.

    Parameters
    ----------
    wiring : sequence of (str, str, str, str)
        The connections of one pair.
    n_pairs : int
        The number of sensor/actuator pairs.
    model_of : mapping, optional
        The model of each element the connections name (None: they name models, as :data:`LOOP` does; for
        component names, the inverse of :data:`COMPONENT_NAMES`).

    Returns
    -------
    tuple of (str, str, str, str)
    """
    if n_pairs <= 1:
        return tuple(wiring)

    def per_pair(element: str, name: str) -> bool:
        return name in PER_PAIR.get(element if model_of is None else model_of.get(element, element), ())

    out: list[tuple[str, str, str, str]] = []
    for a, av, b, bv in wiring:
        if per_pair(a, av) and per_pair(b, bv):
            out.extend((a, f"{av}[{k}]", b, f"{bv}[{k}]") for k in range(1, n_pairs + 1))
        else:
            out.append((a, av, b, bv))
    return tuple(out)


def choice_items(model: str, name: str) -> tuple[str, ...]:
    """The item names of the choice (Enumeration) ``name`` of ``model``, in the order of their values 1, 2, …

    Parameters
    ----------
    model : str
        ``SmartBeam``, ``AvcController`` or ``TipForce``.
    name : str
        The name of one of its variables.

    Returns
    -------
    tuple of str
        The item names.

    Raises
    ------
    KeyError
        If ``model`` is none of the three, or has no variable ``name``.
    ValueError
        If the variable is not a choice.
    """
    items = by_name(model)[name].items
    if items is None:
        raise ValueError(f"{model}.{name} is not a choice")
    return items


def enumeration_value(var: Variable, item: str) -> int:
    """The Integer value (1-based) of the item name ``item`` of an Enumeration.

    Parameters
    ----------
    var : Variable
        A choice (``type`` ``Enumeration``).
    item : str
        One of its item names.

    Returns
    -------
    int
        Its value.

    Raises
    ------
    ValueError
        If ``var`` is not a choice or ``item`` is not one of its items.
    """
    if var.items is None:
        raise ValueError(f"{var.name} is not a choice")
    return var.items.index(item) + 1


def enumeration_name(var: Variable, value: int) -> str:
    """The item name of the Integer value (1-based) ``value`` of an Enumeration.

    Parameters
    ----------
    var : Variable
        A choice (``type`` ``Enumeration``).
    value : int
        A value in ``1 .. len(var.items)``.

    Returns
    -------
    str
        Its item name.

    Raises
    ------
    ValueError
        If ``var`` is not a choice.
    """
    if var.items is None:
        raise ValueError(f"{var.name} is not a choice")
    return var.items[int(value) - 1]


def initial_dependencies(var: Variable, index: dict[str, int]) -> str:
    """``var``'s InitialUnknowns ``dependencies`` attribute: the model-description indices (``index``: name ->
    index) of its :attr:`Variable.initial_depends_on`, ascending; "" (none of the knowns) if there are none.

    Parameters
    ----------
    var : Variable
        An output.
    index : dict of str to int
        ``{name: index}``: the 1-based index of each variable among the model description's ModelVariables.

    Returns
    -------
    str
        The indices separated by spaces.
    """
    return " ".join(str(i) for i in sorted(index[d] for d in var.initial_depends_on))


def _attribute(obj: Any, path: str) -> Any:
    for part in path.split("."):
        obj = getattr(obj, part)
    return obj


def start_values(model: str, source: Any = None, n_pairs: int | None = None) -> dict[str, Any]:
    """The parameter start values of ``model``'s FMU.

    Parameters
    ----------
    model : str
        ``SmartBeam``, ``AvcController`` or ``TipForce``.
    source : object, optional
        The configuration the FMU is built for (a ``SmartBeamConfig`` for the
        beam, ``ControllerSettings`` for the controller): each parameter with
        a :attr:`Variable.field` takes its value there (pair ``k``'s patch for
        ``piezo_start[k]``), the others their :attr:`Variable.default`. None:
        every parameter its default.
    n_pairs : int, optional
        The number of sensor/actuator pairs of the FMU (:func:`interface`); None: the beam's (``source.n_pairs``),
        or one.

    Returns
    -------
    dict
        ``{name: value}`` in interface order (choices by item name).
    """
    if n_pairs is None:
        n_pairs = getattr(source, "n_pairs", 1) if model == "SmartBeam" else 1
    base = {v.name: v for v in INTERFACES[model]}
    out = {}
    for v in interface(model, n_pairs):
        if v.causality != "parameter":
            continue
        pair = PAIR_NAME.match(v.name)
        spec = base[pair.group(1)] if pair else v
        if source is None or not spec.field:
            out[v.name] = spec.default
        elif pair and spec.field.startswith("patch."):
            out[v.name] = _attribute(source.patches[int(pair.group(2)) - 1], spec.field.split(".", 1)[1])
        else:
            out[v.name] = _attribute(source, spec.field)
    return out


#: A patch parameter of one of several pairs: ``piezo_start[2]`` (pairs from 1, ASCII digits, no leading zero).
PAIR_NAME = re.compile(r"^(\w+)\[([1-9][0-9]{0,5})\]$", re.ASCII)
#: The most pairs a flat parameter may number (each patch covers an element at least).
PAIRS_MAX = 1000


def per_pair_name(name: str) -> tuple[str, int] | None:
    """``(name, k)`` of a patch parameter of pair ``k`` such as ``piezo_start[2]`` (``1 <= k <=`` :data:`PAIRS_MAX`),
    else None.

    Parameters
    ----------
    name : str
        A flat parameter name.

    Returns
    -------
    tuple of (str, int) or None
    """
    m = PAIR_NAME.match(name)
    if m is None or int(m.group(2)) > PAIRS_MAX or m.group(1) not in _PATCH_PARAMETERS:
        return None
    return m.group(1), int(m.group(2))




def split_parameters(flat: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """Sort flat parameters into the beam's, the controller's design and the running controller's.

    The one rule the command line and the sweeps follow: a beam FMU parameter goes to the beam (so does a patch
    parameter of one of several pairs, ``piezo_start[2]``); a controller
    parameter whose value the designs depend on (:attr:`Variable.design`), and every design-only setting
    (:data:`DESIGN_ONLY_SETTINGS`), to the design (a new value is a new build); the other controller parameters
    (``control_law``, ``reduction_method``, ``direct_gain``, ``enabled``) to the running controller, which
    takes them without a rebuild.

    Parameters
    ----------
    flat : mapping
        ``{name: value}`` with FMU parameter names (and design-only setting names).

    Returns
    -------
    beam, design, runtime : dict
        The three parts, each in the order given.

    Raises
    ------
    ValueError
        For a name that is none of these, listing the names allowed.
    """
    beam_names = {v.name: v for v in variables("SmartBeam", "parameter")}  # in interface order
    ctrl = {v.name: v for v in variables("AvcController", "parameter")}
    beam: dict[str, Any] = {}
    design: dict[str, Any] = {}
    runtime: dict[str, Any] = {}
    for name, value in flat.items():
        if name in beam_names or per_pair_name(name) is not None:
            beam[name] = value
        elif name in DESIGN_ONLY_SETTINGS or (name in ctrl and ctrl[name].design):
            design[name] = value
        elif name in ctrl:
            runtime[name] = value
        else:
            allowed = [*beam_names, *ctrl, *DESIGN_ONLY_SETTINGS]
            raise ValueError(f"unknown parameter {name!r}: allowed are the beam's "
                             f"({', '.join(v for v in allowed if v in beam_names)}), the controller's "
                             f"({', '.join(ctrl)}) and the design settings ({', '.join(DESIGN_ONLY_SETTINGS)})")
    return beam, design, runtime
