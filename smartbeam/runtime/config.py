"""Configuration of the smart beam: frozen, validated dataclasses (standard library only).

Every quantity is in SI units. Defaults are the reference case (patch on
element 2 of 4). Each dataclass validates itself at construction and raises
a :class:`ValueError` that names the field, its value and what is allowed;
vary a configuration with :func:`dataclasses.replace` (which validates the
copy again).

Every value is bounded (:data:`BOUNDS`): by physics where physics sets a
range (no beam material is stiffer than 1e13 Pa), and by cost where a value
would make the model unaffordable or its arithmetic overflow (the mesh size,
the sample period). The same bounds hold in the library, the FMUs, the
command line and on an FMU state restore.
"""
from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any

__all__ = [
    "ACTUATOR_MODELS",
    "REDUCTION_METHODS",
    "CONTROL_LAWS",
    "BeamProperties",
    "PiezoPatch",
    "Mesh",
    "Damping",
    "Experiment",
    "SmartBeamConfig",
    "ControllerSettings",
    "PRESETS",
    "reference_config",
    "BOUNDS",
    "N_ELEMENTS_MAX",
    "validate_parameter",
    "flat_names",
    "pair_parameter",
]

from .bounds import BOUNDS, N_ELEMENTS_MAX  # re-exported
from .interface import BEAM, CONFIG_CLASSES, CONTROLLER, choice_items, per_pair_name, start_values

#: Actuator load models (the reference study's force pair, or the pin-force moment pair).
ACTUATOR_MODELS = choice_items("SmartBeam", "actuator_model")
#: Model-reduction methods of the controller design.
REDUCTION_METHODS = choice_items("AvcController", "reduction_method")
#: Control laws of the controller FMU (every build designs the first three; ``direct`` needs no design).
CONTROL_LAWS = choice_items("AvcController", "control_law")

# Relative tolerance for "this coordinate falls on an element node".
_NODE_TOL = 1e-9

#: The defaults of the configuration fields that FMU parameters carry, from the interface description.
_D: dict[str, Any] = {v.field: v.default for v in (*BEAM, *CONTROLLER) if v.field}


def _fmt_bounds(owner: str, name: str) -> str:
    lo, hi, why = BOUNDS[(owner, name)]
    return f"must lie in [{lo:g}, {hi:g}] ({why})"


def _check_number(owner: str, name: str, value: Any, positive: bool = False) -> None:
    """A finite real number within BOUNDS (and > 0 when ``positive``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{owner}.{name} = {value!r} is invalid: must be a finite number")
    bounds = BOUNDS.get((owner, name))
    if positive and value <= 0:
        raise ValueError(f"{owner}.{name} = {value!r} is invalid: must be > 0"
                         + (f" and {_fmt_bounds(owner, name)[5:]}" if bounds else ""))
    if bounds and not bounds[0] <= value <= bounds[1]:
        raise ValueError(f"{owner}.{name} = {value!r} is invalid: {_fmt_bounds(owner, name)}")


def _check_positive(owner: str, name: str, value: Any) -> None:
    _check_number(owner, name, value, positive=True)


def _check_nonnegative(owner: str, name: str, value: Any) -> None:
    _check_number(owner, name, value)
    if value < 0:
        raise ValueError(f"{owner}.{name} = {value!r} is invalid: must be a finite number >= 0")


def _check_finite(owner: str, name: str, value: Any) -> None:
    _check_number(owner, name, value)


@dataclass(frozen=True)
class BeamProperties:
    """The host beam (clamped at x = 0, free at x = length).

    Parameters
    ----------
    length, width, thickness : float
        Geometry [m].
    youngs_modulus : float
        [Pa].
    density : float
        [kg/m³].

    Raises
    ------
    ValueError
        If a field is not a finite number > 0 within its :data:`BOUNDS`.
    """

    length: float = _D["beam.length"]
    width: float = _D["beam.width"]
    thickness: float = _D["beam.thickness"]
    youngs_modulus: float = _D["beam.youngs_modulus"]
    density: float = _D["beam.density"]

    def __post_init__(self) -> None:
        for f in fields(self):
            _check_positive("BeamProperties", f.name, getattr(self, f.name))

    @property
    def second_moment(self) -> float:
        """Second moment of area ``b t³/12`` [m⁴]."""
        return self.width * self.thickness**3 / 12.0

    @property
    def bending_stiffness(self) -> float:
        """``E I`` [N m²]."""
        return self.youngs_modulus * self.second_moment

    @property
    def mass_per_length(self) -> float:
        """``ρ A`` [kg/m]."""
        return self.density * self.width * self.thickness


@dataclass(frozen=True)
class PiezoPatch:
    """The collocated sensor/actuator pair bonded over ``[start, start + length]``.

    The bottom layer is the sensor, the top one the actuator; both have the
    beam's width. ``d31`` [m/V], ``e31`` (stress constant as given by the
    reference study), ``signal_gain`` the sensor's conditioning gain ``G_c`` [-].

    Parameters
    ----------
    start : float
        Distance of the patch's start from the clamp [m] (on an element node, checked by
        :class:`SmartBeamConfig`).
    length : float
        Patch length [m] (at least one element; its end on an element node).
    thickness : float
        Thickness of each piezo layer [m].
    youngs_modulus : float
        [Pa].
    density : float
        [kg/m³].
    d31 : float
        Piezoelectric strain constant [m/V].
    e31 : float
        Piezoelectric stress constant, as given by the reference study.
    signal_gain : float
        The sensor's signal-conditioning gain ``G_c`` [-].

    Raises
    ------
    ValueError
        If a field is not a finite number within its :data:`BOUNDS`, ``start`` is negative, or
        ``length``, ``thickness``, ``youngs_modulus`` or ``density`` is not > 0.
    """

    start: float = _D["patch.start"]
    length: float = _D["patch.length"]
    thickness: float = _D["patch.thickness"]
    youngs_modulus: float = _D["patch.youngs_modulus"]
    density: float = _D["patch.density"]
    d31: float = _D["patch.d31"]
    e31: float = _D["patch.e31"]
    signal_gain: float = _D["patch.signal_gain"]

    def __post_init__(self) -> None:
        _check_nonnegative("PiezoPatch", "start", self.start)
        for name in ("length", "thickness", "youngs_modulus", "density"):
            _check_positive("PiezoPatch", name, getattr(self, name))
        for name in ("d31", "e31", "signal_gain"):
            _check_finite("PiezoPatch", name, getattr(self, name))


@dataclass(frozen=True)
class Mesh:
    """Uniform mesh of ``n_elements`` Hermite beam elements.

    Parameters
    ----------
    n_elements : int
        Number of elements, in ``1 ..`` :data:`N_ELEMENTS_MAX`.

    Raises
    ------
    ValueError
        If ``n_elements`` is not an integer in that range.
    """

    n_elements: int = _D["mesh.n_elements"]

    def __post_init__(self) -> None:
        n = self.n_elements
        lo, hi, why = BOUNDS[("Mesh", "n_elements")]
        if isinstance(n, bool) or not isinstance(n, int) or not lo <= n <= hi:
            raise ValueError(f"Mesh.n_elements = {n!r} is invalid: must be an integer in [{lo}, {hi}] ({why})")


@dataclass(frozen=True)
class Damping:
    """Rayleigh damping ``C = alpha M + beta K`` (alpha [1/s], beta [s]).

    Parameters
    ----------
    alpha : float
        Mass-proportional coefficient [1/s].
    beta : float
        Stiffness-proportional coefficient [s].

    Raises
    ------
    ValueError
        If a coefficient is not a finite number >= 0 within its :data:`BOUNDS`.
    """

    alpha: float = _D["damping.alpha"]
    beta: float = _D["damping.beta"]

    def __post_init__(self) -> None:
        _check_nonnegative("Damping", "alpha", self.alpha)
        _check_nonnegative("Damping", "beta", self.beta)


@dataclass(frozen=True)
class Experiment:
    """The reference experiment: release from a static tip deflection.

    ``initial_tip_displacement`` [m]; ``stop_time`` [s] of the reference run.

    Parameters
    ----------
    initial_tip_displacement : float
        Tip displacement ``w0`` of the static tip-load shape the beam is released from [m].
    stop_time : float
        End of the reference run [s].

    Raises
    ------
    ValueError
        If a field is not a finite number within its :data:`BOUNDS`, or ``stop_time`` is not > 0.
    """

    initial_tip_displacement: float = _D["experiment.initial_tip_displacement"]
    stop_time: float = 10.0

    def __post_init__(self) -> None:
        _check_finite("Experiment", "initial_tip_displacement", self.initial_tip_displacement)
        _check_positive("Experiment", "stop_time", self.stop_time)


@dataclass(frozen=True)
class SmartBeamConfig:
    """A complete smart-beam configuration.

    ``patch=None`` is a bare beam (no sensor, no actuator: their columns and
    rows of the state space are zero). ``patch`` may also be a tuple of
    patches, one collocated sensor/actuator pair each, on spans that do not
    overlap: pair ``k`` (1-based) is the ``k``-th of the tuple, in the order
    given. A tuple of one is stored as that patch, so that one pair is
    exactly the single-patch beam (equal, same hash); :attr:`patches` is
    always the tuple. ``actuator_model`` is one of :data:`ACTUATOR_MODELS`
    and holds for every pair.

    Parameters
    ----------
    beam : BeamProperties
        The host beam.
    patch : PiezoPatch, tuple of PiezoPatch, or None
        The sensor/actuator pair(s) (None or an empty tuple: a bare beam).
    mesh : Mesh
        The finite-element mesh.
    damping : Damping
        The Rayleigh damping.
    experiment : Experiment
        The reference experiment.
    actuator_model : str
        The actuator load model, one of :data:`ACTUATOR_MODELS`.

    Raises
    ------
    ValueError
        If a patch leaves the beam, if its ends do not fall on element nodes
        (no silent snapping), if two patches overlap, or if the actuator model is unknown.
    """

    beam: BeamProperties = field(default_factory=BeamProperties)
    patch: PiezoPatch | tuple[PiezoPatch, ...] | None = field(default_factory=PiezoPatch)
    mesh: Mesh = field(default_factory=Mesh)
    damping: Damping = field(default_factory=Damping)
    experiment: Experiment = field(default_factory=Experiment)
    actuator_model: str = _D["actuator_model"]

    def __post_init__(self) -> None:
        if self.actuator_model not in ACTUATOR_MODELS:
            raise ValueError(
                f"SmartBeamConfig.actuator_model = {self.actuator_model!r} is invalid: "
                f"must be one of {', '.join(ACTUATOR_MODELS)}"
            )
        patch = self.patch
        if isinstance(patch, list):
            patch = tuple(patch)
        if isinstance(patch, tuple):
            for k, p in enumerate(patch):
                if not isinstance(p, PiezoPatch):
                    raise ValueError(f"SmartBeamConfig.patch[{k + 1}] = {p!r} is invalid: must be a PiezoPatch")
            patch = None if not patch else (patch[0] if len(patch) == 1 else patch)
        elif patch is not None and not isinstance(patch, PiezoPatch):
            raise ValueError(f"SmartBeamConfig.patch = {patch!r} is invalid: must be a PiezoPatch, a tuple of "
                             "them, or None")
        object.__setattr__(self, "patch", patch)
        _ = self.pair_nodes  # validates every patch's ends against the mesh, and that none overlap

    @property
    def element_length(self) -> float:
        """Length of one element [m]."""
        return self.beam.length / self.mesh.n_elements

    @property
    def patches(self) -> tuple[PiezoPatch, ...]:
        """The sensor/actuator pairs' patches, pair 1 first (empty for a bare beam)."""
        p = self.patch
        return () if p is None else (p if isinstance(p, tuple) else (p,))

    @property
    def n_pairs(self) -> int:
        """The number of sensor/actuator pairs ``p`` (0 for a bare beam)."""
        return len(self.patches)

    @property
    def pair_nodes(self) -> tuple[tuple[int, int], ...]:
        """Per pair, the indices ``(i, j)`` of the nodes at its patch's start and end (node 0 at the clamp)."""
        many = self.n_pairs > 1
        nodes = tuple(self._nodes_of(p, f"patch[{k + 1}]: " if many else "") for k, p in enumerate(self.patches))
        order = sorted(range(len(nodes)), key=lambda k: nodes[k])
        for a, b in zip(order, order[1:]):
            if nodes[b][0] < nodes[a][1]:
                l = self.element_length
                raise ValueError(
                    f"SmartBeamConfig.patch[{a + 1}] ({nodes[a][0] * l:.6g}..{nodes[a][1] * l:.6g} m) and "
                    f"patch[{b + 1}] ({nodes[b][0] * l:.6g}..{nodes[b][1] * l:.6g} m) overlap: the patches of "
                    "different pairs must cover different elements"
                )
        return nodes

    @property
    def patch_nodes(self) -> tuple[int, int] | None:
        """Indices ``(i, j)`` of the nodes at the patch's start and end (node 0 at the clamp); None for a bare
        beam. For several pairs use :attr:`pair_nodes`.

        Raises
        ------
        ValueError
            If the beam has more than one pair.
        """
        nodes = self.pair_nodes
        if len(nodes) > 1:
            raise ValueError(f"SmartBeamConfig has {len(nodes)} sensor/actuator pairs: patch_nodes is of a "
                             "single pair, use pair_nodes")
        return nodes[0] if nodes else None

    def _nodes_of(self, p: PiezoPatch, label: str) -> tuple[int, int]:
        L, n = self.beam.length, self.mesh.n_elements
        end = p.start + p.length
        if end > L * (1 + _NODE_TOL):
            raise ValueError(
                f"{label}PiezoPatch.start + PiezoPatch.length = {end!r} m leaves the beam: "
                f"must be <= beam length {L!r} m"
            )
        nodes = []
        for name, x in (("start", p.start), ("start + length", end)):
            s = x / self.element_length
            k = round(s)
            if abs(s - k) > _NODE_TOL * max(1.0, n):
                nodes_txt = ", ".join(f"{i * self.element_length:.6g}" for i in range(n + 1))
                raise ValueError(
                    f"{label}PiezoPatch.{name.replace(' ', '')} = {x!r} m does not fall on an element node: "
                    f"it must be one of the node positions {nodes_txt} m ({n} elements)"
                )
            nodes.append(int(k))
        if nodes[1] <= nodes[0]:
            raise ValueError(
                f"{label}PiezoPatch.length = {p.length!r} m is invalid: the patch must cover at least one element "
                f"(element length {self.element_length:.6g} m, {n} elements)"
            )
        return nodes[0], nodes[1]

    # --- flat parameter view (the FMU's parameter names) ---------

    def to_parameters(self) -> dict[str, Any]:
        """The configuration as the flat ``name: value`` set of the beam FMU's parameters.

        Returns
        -------
        dict
            ``{name: value}`` in interface order (``actuator_model`` by item name). With several pairs the
            patch parameters are given per pair, ``piezo_start[1]``, ``piezo_start[2]``, … (the names
            :meth:`from_parameters` takes, and the FMUs' parameters of several pairs).

        Raises
        ------
        ValueError
            For a bare beam (``patch=None``), which has no FMU parameter set.
        """
        if self.patch is None:
            raise ValueError("SmartBeamConfig.patch = None: a bare beam has no FMU parameter set")
        if self.n_pairs == 1:
            return start_values("SmartBeam", self)
        one = start_values("SmartBeam", replace(self, patch=self.patches[0]))
        out = {n: v for n, v in one.items() if _PARAMETER_MAP.get(n, ("",))[0] != "patch"}
        for k, patch in enumerate(self.patches, 1):
            out.update({f"{n}[{k}]": getattr(patch, attr) for n, (g, attr) in _PARAMETER_MAP.items() if g == "patch"})
        return out

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any], base: SmartBeamConfig | None = None) -> SmartBeamConfig:
        """Build a configuration from flat FMU parameter names, starting from ``base``.

        Parameters
        ----------
        params : mapping
            ``{name: value}`` with beam FMU parameter names (those of :meth:`to_parameters`).
        base : SmartBeamConfig, optional
            The configuration that gives every value not in ``params`` (None: ``SmartBeamConfig()``); a bare
            ``base`` given a patch parameter takes the default patch for the others.

        Returns
        -------
        SmartBeamConfig
            The new configuration, validated.

        Raises
        ------
        ValueError
            For an unknown parameter name or an invalid value; the message names
            the parameters by their flat (FMU) names, as the user wrote them.
        """
        try:
            return cls._from_parameters(params, base)
        except ValueError as exc:
            raise ValueError(flat_names(str(exc))) from None

    @classmethod
    def _from_parameters(cls, params, base):
        base = base if base is not None else cls()
        groups: dict[str, dict[str, Any]] = {}
        kwargs: dict[str, Any] = {}
        pairs: dict[int, dict[str, Any]] = {}
        for name, value in params.items():
            indexed = pair_parameter(name)
            if indexed is not None:
                pairs.setdefault(indexed[1], {})[_PARAMETER_MAP[indexed[0]][1]] = value
                if indexed[0] in params:
                    raise ValueError(f"parameters {indexed[0]} and {name} are both given: the unnumbered one is "
                                     f"every pair's, the numbered one pair {indexed[1]}'s; give one of them")
            elif name == "actuator_model":
                kwargs["actuator_model"] = value
            elif name in _PARAMETER_MAP:
                group, attr = _PARAMETER_MAP[name]
                groups.setdefault(group, {})[attr] = value
            else:
                allowed = ", ".join(list(_PARAMETER_MAP) + ["actuator_model"])
                numbered = ", ".join(n for n, (g, _) in _PARAMETER_MAP.items() if g == "patch")
                raise ValueError(f"unknown beam parameter {name!r}: allowed are {allowed}; with several pairs also "
                                 f"{numbered} numbered by pair, e.g. piezo_start[2] (pairs from 1)")
        if pairs:
            return cls._with_pairs(base, pairs, groups.pop("patch", {}), groups, kwargs)
        for group, values in groups.items():
            current = getattr(base, group)
            if group == "patch" and base.n_pairs > 1:
                name = next(n for n, (g, a) in _PARAMETER_MAP.items() if g == "patch" and a in values)
                raise ValueError(f"parameter {name} = {params[name]!r} is invalid for a beam of {base.n_pairs} "
                                 f"sensor/actuator pairs: an unnumbered piezo parameter alone describes one patch; "
                                 f"give it per pair ({name}[1] ... {name}[{base.n_pairs}]), beside numbered ones "
                                 "(then it is every pair's), or in [[beam.patch]] tables")
            if current is None:
                current = PiezoPatch()
            kwargs[group] = replace(current, **values)
        return replace(base, **kwargs)

    @classmethod
    def _with_pairs(cls, base, pairs, shared, groups, kwargs):
        """``base`` with the per-pair patch parameters ``pairs`` (pair -> {attribute: value}) over ``shared``
        ones (every pair's) and the other groups' values."""
        n = max(max(pairs), base.n_pairs)
        old = base.patches or (PiezoPatch(),)
        for k in range(max(len(old), 1) + 1, n + 1):  # a new pair needs its own place, and no pair is skipped
            if k not in pairs:
                later = min(j for j in pairs if j > k)
                raise ValueError(f"parameters of pair {later} are given without pair {k}: number the pairs 1, 2, ... "
                                 f"(the beam has {base.n_pairs})")
            if "start" not in pairs[k]:
                raise ValueError(f"piezo_start[{k}] is missing: pair {k} is new (the beam has {base.n_pairs} "
                                 f"pair(s)) and needs its start")
        patches = []
        for k in range(1, n + 1):
            patch = old[k - 1] if k <= len(old) else old[-1]
            try:
                patches.append(replace(patch, **shared, **pairs.get(k, {})))
            except ValueError as exc:
                raise ValueError(re.sub(r"\bPiezoPatch\.(\w+)", rf"PiezoPatch.\1[{k}]", str(exc))) from None
        for group, values in groups.items():
            kwargs[group] = replace(getattr(base, group), **values)
        return replace(base, patch=tuple(patches), **kwargs)


#: ``(flat name, pair k)`` of a per-pair patch parameter such as ``piezo_start[2]``, else None: the
#: interface's :func:`~.interface.per_pair_name`.
pair_parameter = per_pair_name


_CLASS_OF_GROUP = CONFIG_CLASSES


def flat_names(message: str) -> str:
    """``message`` with ``PiezoPatch.start`` etc. replaced by the flat names ``piezo_start`` etc.

    Parameters
    ----------
    message : str
        A message that names configuration fields as ``Class.field``.

    Returns
    -------
    str
        The message with the beam FMU parameter names instead.
    """
    m = re.match(r"patch\[(\d+)\]: ", message)
    if m:  # every field of that pair's patch
        message = re.sub(r"\bPiezoPatch\.(\w+)\b(?!\[)", rf"PiezoPatch.\1[{m.group(1)}]", message[m.end():])
    message = re.sub(r"\b(?:SmartBeamConfig\.)?patch\[(\d+)\] \(", r"pair \1 (", message)
    flat = {a: n for n, (g, a) in _PARAMETER_MAP.items() if g == "patch"}
    message = re.sub(r"\bPiezoPatch\.(\w+)\[(\d+)\]",
                     lambda m: f"{flat.get(m.group(1), m.group(1))}[{m.group(2)}]", message)
    names = {f"{_CLASS_OF_GROUP[g]}.{a}": n for n, (g, a) in _PARAMETER_MAP.items()}
    names["SmartBeamConfig.actuator_model"] = "actuator_model"
    names["PiezoPatch.start+length"] = "piezo_start + piezo_length"
    return re.sub(r"\b(" + "|".join(re.escape(k) for k in sorted(names, key=len, reverse=True)) + r")\b",
                  lambda m: names[m.group(1)], message)


#: FMU parameter name -> (config group, attribute), from the interface description.
_PARAMETER_MAP: dict[str, tuple[str, str]] = {
    v.name: (v.field.split(".")[0], v.field.split(".")[1]) for v in BEAM if v.field and "." in v.field}

@dataclass(frozen=True)
class ControllerSettings:
    """Design settings of the digital observer-based compensator.

    Parameters
    ----------
    sample_period : float
        ``T_s`` [s].
    target_damping_ratio : float
        ``ζ_d`` of every retained mode in closed loop, in (0, 1).
    observer_speed : float
        The observer's poles decay this many times faster than the
        regulator's at the same natural frequencies (observer damping ratio
        ``observer_speed · target_damping_ratio``, which must stay below 1).
    voltage_limit : float
        Actuator saturation ``V_max`` [V].
    reduction_order : int
        Order ``r`` of the reduced design model (even, >= 2).
    reduction_method : str
        ``balanced`` (the study's method) or ``modal`` (the ``r/2`` lowest modes).
    control_law : str
        The law the controller FMU runs by default (every build designs
        ``pole_placement``, ``lqg`` and ``ppf`` for both reduction methods;
        ``direct`` is ``u[k+1] = sat(-g V_s[k])``): see :data:`CONTROL_LAWS`.
    lqg_state_weight : float
        LQG (:mod:`smartbeam.design.laws`): weight ``q`` of the retained modes'
        energy in ``J = Σ q E/E0 + r (u/V_max)²``, ``E0`` the energy of the
        reference release.
    lqg_input_weight : float
        ``r`` in that cost (the input weight comes from ``voltage_limit``).
    lqg_process_noise : float
        Kalman predictor: standard deviation of a white disturbance on every
        retained mode's energy coordinates, per sample, as a fraction of
        ``√(2 E0)``.
    lqg_sensor_noise : float
        Kalman predictor: standard deviation of the sensor noise as a fraction of
        the reference release's peak ``|V_s|``.
    ppf_damping : float
        PPF: damping ratio ``ζ_f`` of every filter (Fanson & Caughey 1990).
    ppf_gain_fraction : float
        PPF: the filters' total gain as a fraction ``γ`` of the static stability
        bound ``1/P0`` (``P0`` the static gain from voltage to the integrated sensor).
    ppf_washout : float
        PPF: corner of the leaky integrator that turns the strain-rate signal into
        a position signal, as a fraction of the lowest filter frequency.

    Raises
    ------
    ValueError
        If a setting is invalid: the message names it, its value and what is allowed.
    """

    sample_period: float = _D["sample_period"]
    target_damping_ratio: float = _D["target_damping_ratio"]
    observer_speed: float = _D["observer_speed"]
    voltage_limit: float = _D["voltage_limit"]
    reduction_order: int = 6
    reduction_method: str = _D["reduction_method"]
    control_law: str = _D["control_law"]
    lqg_state_weight: float = 10.0
    lqg_input_weight: float = 1.0
    lqg_process_noise: float = 1e-3
    lqg_sensor_noise: float = 1e-2
    ppf_damping: float = 0.3
    ppf_gain_fraction: float = 0.6
    ppf_washout: float = 0.1

    @property
    def observer_damping_ratio(self) -> float:
        """``observer_speed · target_damping_ratio``."""
        return self.observer_speed * self.target_damping_ratio

    def __post_init__(self) -> None:
        _check_positive("ControllerSettings", "sample_period", self.sample_period)
        _check_positive("ControllerSettings", "voltage_limit", self.voltage_limit)
        z = self.target_damping_ratio
        _check_finite("ControllerSettings", "target_damping_ratio", z)
        if not 0 < z < 1:
            raise ValueError(
                f"ControllerSettings.target_damping_ratio = {z!r} is invalid: must lie in (0, 1)"
            )
        _check_number("ControllerSettings", "observer_speed", self.observer_speed)
        if not (self.observer_speed > 1 and self.observer_speed * z < 1):
            raise ValueError(
                f"ControllerSettings.observer_speed = {self.observer_speed!r} is invalid: must be > 1 (an observer "
                f"faster than the regulator) and < 1/target_damping_ratio = {1 / z:.6g} (an underdamped observer)"
            )
        r = self.reduction_order
        if isinstance(r, bool) or not isinstance(r, int) or r < 2 or r % 2:
            raise ValueError(
                f"ControllerSettings.reduction_order = {r!r} is invalid: must be an even integer >= 2"
            )
        if self.reduction_method not in REDUCTION_METHODS:
            raise ValueError(
                f"ControllerSettings.reduction_method = {self.reduction_method!r} is invalid: "
                f"must be one of {', '.join(REDUCTION_METHODS)}"
            )
        if self.control_law not in CONTROL_LAWS:
            raise ValueError(
                f"ControllerSettings.control_law = {self.control_law!r} is invalid: "
                f"must be one of {', '.join(CONTROL_LAWS)}"
            )
        for name in ("lqg_state_weight", "lqg_input_weight", "lqg_process_noise", "lqg_sensor_noise"):
            _check_positive("ControllerSettings", name, getattr(self, name))
        if not 0 < self.ppf_damping < 1:
            raise ValueError(f"ControllerSettings.ppf_damping = {self.ppf_damping!r} is invalid: must lie in (0, 1)")
        _check_positive("ControllerSettings", "ppf_gain_fraction", self.ppf_gain_fraction)
        if self.ppf_gain_fraction >= 1:
            raise ValueError(f"ControllerSettings.ppf_gain_fraction = {self.ppf_gain_fraction!r} is invalid: must lie "
                             "in (0, 1) (1 is PPF's static stability bound)")
        _check_positive("ControllerSettings", "ppf_washout", self.ppf_washout)
        if self.ppf_washout >= 1:
            raise ValueError(f"ControllerSettings.ppf_washout = {self.ppf_washout!r} is invalid: must lie in (0, 1) "
                             "(below the lowest filter frequency)")


def reference_config(patch_element: int = 2, **changes: Any) -> SmartBeamConfig:
    """The reference study's configuration with the patch on element ``patch_element`` (1-based).

    Extra keyword arguments are flat FMU parameter names (see
    :meth:`SmartBeamConfig.from_parameters`).

    Parameters
    ----------
    patch_element : int
        The element the patch covers, ``1 ..`` the default mesh's ``n_elements``.
    **changes
        Beam FMU parameter values applied to that configuration.

    Returns
    -------
    SmartBeamConfig
        The configuration.

    Raises
    ------
    ValueError
        If ``patch_element`` is not an element of the default mesh, or for an unknown name or an invalid
        value in ``changes``.
    """
    base = SmartBeamConfig()
    n = base.mesh.n_elements
    if isinstance(patch_element, bool) or not isinstance(patch_element, int) or not 1 <= patch_element <= n:
        raise ValueError(f"patch_element = {patch_element!r} is invalid: must be an integer in 1..{n}")
    l = base.element_length
    cfg = replace(base, patch=replace(base.patches[0], start=(patch_element - 1) * l, length=l))
    return SmartBeamConfig.from_parameters(changes, cfg) if changes else cfg


#: Named presets of the reference study.
PRESETS: dict[str, SmartBeamConfig] = {
    "element2": reference_config(2),
    "element4": reference_config(4),
}


# Defaults of each parameter group, for validating one FMU parameter on its own.
def _group_defaults() -> dict[str, Any]:
    return {"mesh": Mesh(), "beam": BeamProperties(), "patch": PiezoPatch(), "damping": Damping(),
            "experiment": Experiment()}


def validate_parameter(name: str, value: Any) -> None:
    """Check one beam FMU parameter on its own (cross-field checks come at assembly).

    Parameters
    ----------
    name : str
        A beam FMU parameter name.
    value : object
        Its value (``actuator_model``: an item name).

    Raises
    ------
    ValueError
        Naming the parameter, its value and what is allowed.
    """
    if name == "actuator_model":
        if value not in ACTUATOR_MODELS:
            raise ValueError(f"parameter actuator_model = {value!r} is invalid: must be one of "
                             f"{', '.join(ACTUATOR_MODELS)}")
        return
    indexed = pair_parameter(name)
    if indexed is not None:
        try:
            validate_parameter(indexed[0], value)
        except ValueError as exc:
            raise ValueError(str(exc).replace(f"parameter {indexed[0]} ", f"parameter {name} ", 1)) from None
        return
    if name not in _PARAMETER_MAP:
        raise ValueError(f"unknown beam parameter {name!r}")
    group, attr = _PARAMETER_MAP[name]
    try:
        replace(_group_defaults()[group], **{attr: value})
    except ValueError as exc:
        raise ValueError(f"parameter {name} = {value!r} is invalid: {str(exc).split('is invalid: ', 1)[-1]}") from None
