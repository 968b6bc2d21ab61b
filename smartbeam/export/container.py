"""The closed loop as one FMU: ``SmartBeamAVC.fmu``, an FMPy container FMU.

``fmpy.container_fmu`` packs both FMUs into one FMI 2.0 Co-Simulation FMU
whose binary (FMPy's prebuilt container) instantiates them, exchanges the
connections and steps them at a fixed internal step (the controller's sample
period). Its interface:

================  =========  ===================================================
variable          kind       mapped to
================  =========  ===================================================
tip_force         input      beam.tip_force [N]
voltage_limit     parameter  controller.voltage_limit [V]
controller_on     parameter  controller.enabled
tip_displacement  output     beam.tip_displacement [m]
tip_velocity      output     beam.tip_velocity [m/s]
sensor_voltage    output     beam.sensor_voltage [V]
actuator_voltage  output     controller.actuator_voltage [V]
================  =========  ===================================================

For FMUs of several sensor/actuator pairs ``sensor_voltage`` and ``actuator_voltage`` are one variable per
pair, ``sensor_voltage[k]`` and ``actuator_voltage[k]``, mapped to the components' of the same name.

Built from the pythonfmu FMUs the container inherits their host
requirements (see README, "Using the FMUs in another simulator") and
pythonfmu's exit path, which can abort a C host at exit after a complete
result (heap corruption in the interpreter's finalisation, after every
fmi2FreeInstance has returned). Built from the standalone FMUs
(``smartbeam build --standalone --container``: ``standalone/SmartBeamAVC.fmu``)
it needs no Python and has no such exit path.
"""
from __future__ import annotations

import tempfile
import uuid
from pathlib import Path

from fmpy import read_model_description
from fmpy.container_fmu.cli import create_container_fmu
from fmpy.container_fmu.config import Component, Configuration, Connection
from fmpy.model_description import (
    BaseUnit,
    CoSimulation,
    DefaultExperiment,
    ModelDescription,
    ModelVariable,
    Unit,
    Unknown,
)

from smartbeam.export.archives import ArchiveError, check_archive
from smartbeam.export.records import rewrite_zip, validate
from smartbeam.runtime.interface import COMPONENT_NAMES, PER_PAIR, UNITS, by_name, component_connections, pairs_of

__all__ = ["build_container_fmu", "CONTAINER_NAME", "CONTAINER_VARIABLES", "container_variables"]

CONTAINER_NAME = "SmartBeamAVC"
#: container variable -> (component, component variable); causality, variability and description
#: come from the components' interface description (smartbeam.runtime.interface).
_MAPPING = {
    "tip_force": ("beam", "tip_force"),
    "voltage_limit": ("controller", "voltage_limit"),
    "controller_on": ("controller", "enabled"),
    "tip_displacement": ("beam", "tip_displacement"),
    "tip_velocity": ("beam", "tip_velocity"),
    "sensor_voltage": ("beam", "sensor_voltage"),
    "actuator_voltage": ("controller", "actuator_voltage"),
}
_MODEL = {c: m for m, c in COMPONENT_NAMES.items() if m != "TipForce"}


def _mapping(n_pairs: int = 1) -> dict:
    """:data:`_MAPPING` for ``n_pairs`` pairs: each pair's sensor and command as ``name[k]``."""
    if n_pairs <= 1:
        return _MAPPING
    out = {}
    for name, (comp, var) in _MAPPING.items():
        if var in PER_PAIR[_MODEL[comp]]:
            out.update({f"{name}[{k}]": (comp, f"{var}[{k}]") for k in range(1, n_pairs + 1)})
        else:
            out[name] = (comp, var)
    return out


def container_variables(n_pairs: int = 1) -> dict:
    """The container's variables for ``n_pairs`` pairs: container variable -> (component, component variable,
    causality, variability, description) (:data:`CONTAINER_VARIABLES` for one pair).

    Parameters
    ----------
    n_pairs : int
        The number of sensor/actuator pairs of the FMUs it contains.

    Returns
    -------
    dict
    """
    out = {}
    for name, (comp, var) in _mapping(n_pairs).items():
        v = by_name(_MODEL[comp], n_pairs)[var]
        # the container's own parameters are fixed (FMPy's container applies them at instantiation)
        variability = "fixed" if v.causality == "parameter" else v.variability
        out[name] = (comp, var, v.causality, variability, f"{comp}.{var}: {v.description}")
    return out


#: container variable -> (component, component variable, causality, variability, description)
CONTAINER_VARIABLES = container_variables()


def _float64_view(variable):
    """A copy of an FMI 2 ``Real`` variable typed ``Float64`` for a container connection.

    FMPy 0.3.32's ``write_configuration`` writes a connection's type as the
    component variable's type (``Real`` for FMI 2) while its container binary
    only accepts FMI 3 type names (``Float64``) and fails to instantiate. Only
    the type and value reference of this copy are read.
    """
    if variable.type != "Real":
        raise ValueError(f"container connection {variable.name}: type {variable.type} is not supported here")
    return ModelVariable(name=variable.name, valueReference=variable.valueReference, type="Float64")


def _unknowns(variables, Unknown, n_pairs: int = 1):
    """The container's Outputs and InitialUnknowns, with the components' dependencies (from the interface
    description) on the container's own knowns. A component's dependency that the container does not
    expose is one of its fixed parameters: a constant for the container's importer, left out. None of the
    components' outputs depends on an input, so none depends on one through a connection either."""
    mapping = _mapping(n_pairs)
    own = {mapping[v.name]: v for v in variables if v.name in mapping}
    outputs, initial = [], []
    for comp, var in mapping.values():
        spec = by_name(_MODEL[comp], n_pairs)[var]
        if spec.causality != "output":
            continue
        inputs = {v.name for v in by_name(_MODEL[comp], n_pairs).values() if v.causality == "input"}
        if inputs & {*spec.depends_on, *spec.initial_depends_on}:
            raise ValueError(f"{comp}.{var} depends on an input: its dependencies through the container's "
                             "connections are not derived here")
        v = own[(comp, var)]
        outputs.append(Unknown(variable=v, dependencies=[own[(comp, d)] for d in spec.depends_on
                                                         if (comp, d) in own]))
        initial.append(Unknown(variable=v, dependencies=[own[(comp, d)] for d in spec.initial_depends_on
                                                         if (comp, d) in own]))
    return outputs, initial


def build_container_fmu(out: str | Path, beam_fmu: str | Path, controller_fmu: str | Path,
                        step_size: float, stop_time: float = 10.0) -> Path:
    """Build ``SmartBeamAVC.fmu`` (the closed loop in one FMU) and validate it with FMPy.

    Parameters
    ----------
    out : path-like
        The container FMU to write.
    beam_fmu, controller_fmu : path-like
        The FMUs to embed (``SmartBeam.fmu`` and ``AvcController.fmu``).
    step_size : float
        The container's fixed internal step [s] (the controller's sample period);
        ``doStep`` accepts multiples of it.
    stop_time : float, optional
        Default experiment stop time [s].

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    RuntimeError
        If ``fmpy validate`` reports a problem.
    ValueError
        (:class:`~smartbeam.export.archives.ArchiveError`) If an FMU to embed fails the archive checks.
    """
    out = Path(out)
    paths = {"beam": Path(beam_fmu), "controller": Path(controller_fmu)}
    problems = [p for name, path in paths.items() for p in check_archive(path, f"{name} FMU {path}")]
    if problems:  # FMPy's container builder extracts them: untrusted files are refused first
        raise ArchiveError(problems)
    mds = {name: read_model_description(str(p)) for name, p in paths.items()}
    comps = {name: Component(name=name, filename=paths[name], modelDescription=mds[name]) for name in paths}
    cvars = {name: {v.name: v for v in md.modelVariables} for name, md in mds.items()}
    n_pairs = pairs_of(cvars["beam"])

    # The container binary reads value reference 0 as the time and k >= 1 as the k-th mapped
    # variable, so the independent variable comes first (as in FMPy's own container examples).
    time_var = ModelVariable(name="time", type="Real", causality="independent", variability="continuous",
                             description="Simulation time")
    time_var.unit = "s"
    variables, mappings, used_units = [time_var], {}, ["s"]
    for name, (comp, var, causality, variability, description) in container_variables(n_pairs).items():
        src = cvars[comp][var]
        v = ModelVariable(name=name, type=src.type, causality=causality, variability=variability,
                          description=description, start=src.start if causality != "output" else None)
        v.unit = src.unit
        if src.unit and src.unit not in used_units:
            used_units.append(src.unit)
        variables.append(v)
        mappings[v] = [(comps[comp], src)]
    outputs, initial = _unknowns(variables, Unknown, n_pairs)
    md = ModelDescription(
        fmiVersion="2.0", modelName=CONTAINER_NAME, instantiationToken="{" + str(uuid.uuid4()) + "}",  # the FMI 2 guid
        description="Smart beam + active vibration controller, closed loop (FMPy container of "
                    f"{paths['beam'].name} and {paths['controller'].name})",
        generationTool="smartbeam (fmpy.container_fmu)",
        coSimulation=CoSimulation(modelIdentifier=CONTAINER_NAME, fixedInternalStepSize=step_size),
        defaultExperiment=DefaultExperiment(startTime="0.0", stopTime=repr(stop_time), stepSize=repr(step_size)),
        unitDefinitions=[Unit(name=u, baseUnit=BaseUnit(**UNITS[u])) for u in used_units],
        modelVariables=variables,
    )
    md.outputs = outputs
    md.initialUnknowns = initial
    connections = [Connection(startElement=comps[a], startConnectors=[_float64_view(cvars[a][av])],
                              endElement=comps[b], endConnectors=[_float64_view(cvars[b][bv])])
                   for a, av, b, bv in component_connections(feedback_only=True, n_pairs=n_pairs)]
    config = Configuration(parallelDoStep=False, modelDescription=md, components=list(comps.values()),
                           connections=connections, variableMappings=mappings)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="smartbeam_container_") as tmp:
        staged = Path(tmp) / "container.fmu"
        unzipped = Path(tmp) / "unzipped"
        unzipped.mkdir()  # create_container_fmu starts by removing it
        create_container_fmu(config, unzipped, staged)
        problems = validate(staged)
        if problems:
            raise RuntimeError(f"{out.name} failed validation:\n" + "\n".join(map(str, problems)))
        # FMPy 0.3.32's create_container_fmu writes its archive inside the folder it is archiving,
        # so the FMU holds a stray partial Container.zip: leave it out.
        rewrite_zip(staged, lambda name, data: None if name == "Container.zip" else data)
        staged.replace(out)
    return out
