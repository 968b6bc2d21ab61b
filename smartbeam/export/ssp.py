"""The closed loop as an SSP 1.0 system, ``SmartBeamAVC.ssp``, and the mounted beam, ``SmartBeamOnSupport.ssp``.

The archive holds three FMUs under ``resources/`` and one
``SystemStructure.ssd`` with

* the components ``beam`` (SmartBeam.fmu), ``controller`` (AvcController.fmu)
  and ``disturbance`` (TipForce.fmu, a sine-burst tip-force source, zero by
  default), each with its connectors and an inline parameter set
  ``reference`` (every parameter of the FMU at the value it was built with);
* the connections ``beam.sensor_voltage -> controller.sensor_voltage``,
  ``controller.actuator_voltage -> beam.actuator_voltage`` and
  ``disturbance.tip_force -> beam.tip_force``: every connection joins two
  components (libcosim's SSD reader cannot read a system connector, and
  FMPy's ``simulate_ssp`` delays a system input by one step);
* a default experiment 0..10 s with the annotations engines read to pick a
  fixed-step master at the controller's sample period: OSP's
  ``osp:FixedStepAlgorithm baseStepSize`` (libcosim) and OpenModelica's
  ``oms:SimulationInformation/oms:FixedStepMaster`` (OMSimulator).

``SmartBeamOnSupport.ssp`` (:data:`SYSTEMS`) adds the component ``support``
(Support.fmu) under the beam: ``support.acceleration -> beam.base_acceleration``,
``beam.clamp_force_dynamic -> support.beam_force`` (with the support's
``attached_mass`` set to the beam's ``clamp_mass``: no algebraic loop), and
the sources drive the support (``disturbance.tip_force -> support.drive_force``, and
``ground.base_acceleration -> support.ground_acceleration`` from BaseExcitation.fmu).

The same archive loads as it is in libcosim, FMPy's ``simulate_ssp`` and
OMSimulator. libcosim's SSD reader is not namespace-aware: it looks for the
literal prefixes ``ssd:``, ``ssc:``, ``ssv:`` and ``osp:``, so exactly those
are used. Enumerations are written as their Integer values in the parameter
sets (libcosim and OMSimulator read Real, Integer and Boolean values).
"""
from __future__ import annotations

import re
import tempfile
from typing import Any
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from fmpy import read_model_description
from fmpy.ssp.ssd import read_ssd

from smartbeam.export.archives import ArchiveError, check_archive, member_name_problem, safe_extract
from smartbeam.runtime.interface import COMPONENT_NAMES, MOUNT, UNITS, component_connections, expand_wiring, pairs_of

__all__ = ["write_ssp", "write_mounted_ssp", "validate_ssp", "read_parameter_sets", "read_base_step",
           "SSP_NAME", "MOUNTED_SSP_NAME", "COMPONENTS", "CONNECTIONS", "LOOP", "NS", "SYSTEMS"]

SSP_NAME = "SmartBeamAVC"
#: The mounted beam: beam, controller, support and the source driving the support.
MOUNTED_SSP_NAME = "SmartBeamOnSupport"
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)

#: component name -> FMU file name inside resources/ (the closed loop's)
COMPONENTS = {COMPONENT_NAMES[m]: f"{m}.fmu" for m in ("SmartBeam", "AvcController", "TipForce")}
#: The feedback loop: without both of these the system is not the closed loop.
LOOP = component_connections(feedback_only=True)
#: (start component, start connector, end component, end connector): the interface's loop wiring
CONNECTIONS = component_connections()
_MOUNT = tuple((COMPONENT_NAMES[a], av, COMPONENT_NAMES[b], bv) for a, av, b, bv in MOUNT)

#: Each system we write: its components (component -> FMU file), connections, the connections without which it
#: would run as another system in silence, and its descriptions.
SYSTEMS: dict[str, dict[str, Any]] = {
    SSP_NAME: {"components": COMPONENTS, "connections": CONNECTIONS, "required": LOOP,
               "description": "Smart cantilever beam (piezo sensor/actuator) with its active vibration controller, "
                              "closed loop",
               "wiring": "beam.sensor_voltage -> controller -> beam.actuator_voltage; "
                         "disturbance.tip_force -> beam.tip_force"},
    MOUNTED_SSP_NAME: {"components": {COMPONENT_NAMES[m]: f"{m}.fmu" for m in ("SmartBeam", "AvcController", "Support",
                                                                               "TipForce", "BaseExcitation")},
                       "connections": _MOUNT, "required": _MOUNT[:4],
                       "description": "The smart beam and its controller clamped to a support (a mass on a spring "
                                      "and damper), the support driven by a force and by the ground's motion",
                       "wiring": "closed loop; support.acceleration -> beam.base_acceleration; "
                                 "beam.clamp_force_dynamic -> support.beam_force (the support carries "
                                 "beam.clamp_mass); disturbance.tip_force -> support.drive_force; "
                                 "ground.base_acceleration -> support.ground_acceleration"},
}


_MODEL_OF = {c: m for m, c in COMPONENT_NAMES.items()}


def system_spec(name: str, n_pairs: int = 1) -> dict[str, Any]:
    """:data:`SYSTEMS`' entry ``name`` for a beam of ``n_pairs`` sensor/actuator pairs: each pair's measurement and
    command its own connection (``beam.sensor_voltage[k] -> controller.sensor_voltage[k]``, ...).

    Parameters
    ----------
    name : str
        A key of :data:`SYSTEMS`.
    n_pairs : int
        The number of pairs of the beam and controller FMUs.

    Returns
    -------
    dict
    """
    spec = SYSTEMS[name]
    if n_pairs <= 1:
        return spec
    return {**spec, "connections": expand_wiring(spec["connections"], n_pairs, _MODEL_OF),
            "required": expand_wiring(spec["required"], n_pairs, _MODEL_OF),
            "wiring": spec["wiring"].replace("sensor_voltage", "sensor_voltage[k]")
            .replace("actuator_voltage", "actuator_voltage[k]") + f" (k = 1 .. {n_pairs})"}


#: The system structure every SSP holds at its root.
SSD = "SystemStructure.ssd"
#: A URI scheme (``file:``, ``http:`` ...): such a source is not a member of the archive.
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


def _source_problems(root, names: set[str]) -> list[str]:
    """Problems of the ``source`` attributes in an SSD (components, parameter sets, mappings, dictionaries).

    Every source must be a member of the archive, named by a relative path that stays inside
    it: no URI (``file:``, ``http:``), no absolute path, no ``..``. The SSD is read as
    written, before FMPy resolves anything of it.
    """
    problems = []
    for el in root.iter():
        source = el.get("source")
        if source is None:
            continue
        tag = el.tag.rpartition("}")[2]
        who = f"component {el.get('name')}" if tag == "Component" else \
            (f"{tag} {el.get('name')!r}" if el.get("name") else tag)
        why = "is a URI" if _SCHEME.match(source) else member_name_problem(source)
        if why is not None:
            problems.append(f"{who}: source {source!r} points outside the archive (it {why}); "
                            "a source must be a relative path to a member of the SSP")
        elif el.get("sourceBase", "SSD") == "SSD" and source not in names:  # else: inside the component
            problems.append(f"{who}: source {source!r} is not in the archive")
    return problems


def _why(exc: Exception) -> str:
    """An exception's message on one line (a KeyError's without its quotes)."""
    text = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
    return " ".join(str(text).split()) or type(exc).__name__


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _sub(parent, prefix, tag, **attrib):
    return ET.SubElement(parent, _q(prefix, tag), {k: str(v) for k, v in attrib.items()})


def _fmt(value: float) -> str:
    return repr(float(value))


def _model_variables(fmu: Path):
    problems = check_archive(fmu, f"FMU {fmu}")
    if problems:
        raise ArchiveError(problems)
    return read_model_description(str(fmu)).modelVariables


def _connectors(parent, variables, units: dict, fed: set[str]):
    """Every output, and the inputs in ``fed`` (those a connection feeds)."""
    conns = _sub(parent, "ssd", "Connectors")
    for v in variables:
        if v.causality not in ("input", "output") or (v.causality == "input" and v.name not in fed):
            continue
        c = _sub(conns, "ssd", "Connector", name=v.name, kind=v.causality)
        kwargs = {"unit": v.unit} if v.unit else {}
        _sub(c, "ssc", v.type, **kwargs)
        if v.unit:
            units.setdefault(v.unit, None)


def _parameter_binding(parent, variables, set_name: str, description: str, values_: dict[str, float]):
    """The inline parameter set: every parameter at its FMU's start value, or at ``values_``'s."""
    bindings = _sub(parent, "ssd", "ParameterBindings")
    binding = _sub(bindings, "ssd", "ParameterBinding")
    values = _sub(binding, "ssd", "ParameterValues")
    pset = _sub(values, "ssv", "ParameterSet", version="1.0", name=set_name, description=description)
    params = _sub(pset, "ssv", "Parameters")
    for v in variables:
        if v.causality != "parameter":
            continue
        p = _sub(params, "ssv", "Parameter", name=v.name)
        if v.type == "Real":
            _sub(p, "ssv", "Real", value=_fmt(values_.get(v.name, v.start)), **({"unit": v.unit} if v.unit else {}))
        elif v.type == "Boolean":
            _sub(p, "ssv", "Boolean", value=str(v.start).lower())
        else:  # Integer, and Enumeration as its Integer value (libcosim and OMSimulator read
            # Real, Integer, Boolean and String parameter values, not ssv:Enumeration)
            _sub(p, "ssv", "Integer", value=v.start)
    used = sorted({v.unit for v in variables if v.causality == "parameter" and v.type == "Real" and v.unit})
    if used:  # the units the parameter values name are defined in the parameter set itself
        ud = _sub(pset, "ssv", "Units")
        for unit in used:
            _sub(_sub(ud, "ssc", "Unit", name=unit), "ssc", "BaseUnit", **UNITS[unit])


def system_structure(fmus: dict[str, Path], step_size: float, stop_time: float = 10.0,
                     name: str = SSP_NAME, parameters: dict[str, dict[str, float]] | None = None) -> bytes:
    """The ``SystemStructure.ssd`` document (bytes, UTF-8) for the FMUs ``{component: path}``.

    Parameters
    ----------
    fmus : dict of str to Path
        The component FMUs (for :data:`SSP_NAME`: ``beam``, ``controller``, ``disturbance``).
    step_size : float
        The fixed master step [s] the annotations ask for.
    stop_time : float, optional
        Default experiment stop time [s].
    name : str, optional
        Which of :data:`SYSTEMS`.
    parameters : dict, optional
        ``{component: {parameter: value}}``: values that replace the FMUs' start values in the parameter sets.

    Returns
    -------
    bytes
    """
    system_spec_ = system_spec(name, pairs_of(v.name for v in _model_variables(fmus["beam"])))
    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0", name=name,
                      description=system_spec_["description"], generationTool="smartbeam")
    system = _sub(root, "ssd", "System", name=name, description=system_spec_["wiring"])
    units: dict[str, None] = {}
    elements = _sub(system, "ssd", "Elements")
    for comp_name, fmu_name in system_spec_["components"].items():
        variables = _model_variables(fmus[comp_name])
        comp = _sub(elements, "ssd", "Component", name=comp_name, type="application/x-fmu-sharedlibrary",
                    source=f"resources/{fmu_name}", implementation="CoSimulation")
        _connectors(comp, variables, units, {c for _, _, e, c in system_spec_["connections"] if e == comp_name})
        _parameter_binding(comp, variables, "reference", f"the parameters {fmu_name} was built with",
                           (parameters or {}).get(comp_name, {}))
    connections = _sub(system, "ssd", "Connections")
    for start_el, start_c, end_el, end_c in system_spec_["connections"]:
        _sub(connections, "ssd", "Connection", startElement=start_el, startConnector=start_c,
             endElement=end_el, endConnector=end_c)
    # OpenModelica (OMSimulator): fixed-step master at the controller's sample period.
    ann = _sub(_sub(system, "ssd", "Annotations"), "ssc", "Annotation", type="org.openmodelica")
    info = _sub(_sub(ann, "oms", "Annotations"), "oms", "SimulationInformation")
    _sub(info, "oms", "FixedStepMaster", description="oms-ma", stepSize=_fmt(step_size))
    ud = _sub(root, "ssd", "Units")
    for unit in units:
        u = _sub(ud, "ssc", "Unit", name=unit)
        _sub(u, "ssc", "BaseUnit", **UNITS[unit])
    de = _sub(root, "ssd", "DefaultExperiment", startTime="0.0", stopTime=_fmt(stop_time))
    # OSP (libcosim): the fixed-step algorithm; without it libcosim's SSP loader has no algorithm.
    ann = _sub(_sub(de, "ssd", "Annotations"), "ssc", "Annotation", type="com.opensimulationplatform")
    _sub(_sub(ann, "osp", "Algorithm"), "osp", "FixedStepAlgorithm", baseStepSize=_fmt(step_size))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _write(path: Path, name: str, fmus: dict[str, Path], step_size: float, stop_time: float,
           parameters: dict[str, dict[str, float]] | None = None) -> Path:
    ssd = system_structure(fmus, step_size, stop_time, name, parameters)
    tmp = path.with_suffix(".ssp.tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        for comp_name, fmu_name in SYSTEMS[name]["components"].items():
            z.write(fmus[comp_name], f"resources/{fmu_name}")
    problems = validate_ssp(tmp)
    if problems:
        tmp.unlink()
        raise RuntimeError(f"{path.name} failed SSP validation: " + "; ".join(problems))
    tmp.replace(path)
    return path


def write_ssp(path: str | Path, beam_fmu: str | Path, controller_fmu: str | Path, source_fmu: str | Path,
              step_size: float, stop_time: float = 10.0) -> Path:
    """Write ``SmartBeamAVC.ssp`` (the three FMUs and the system structure) and validate it.

    Parameters
    ----------
    path : path-like
        The ``.ssp`` file to write.
    beam_fmu, controller_fmu, source_fmu : path-like
        The built FMUs; their parameter start values become the ``reference`` parameter sets.
    step_size : float
        The fixed master step [s] the annotations ask for (the controller's sample period).
    stop_time : float
        Default experiment stop time [s].

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    RuntimeError
        If the archive fails :func:`validate_ssp`.
    """
    fmus = {"beam": Path(beam_fmu), "controller": Path(controller_fmu), "disturbance": Path(source_fmu)}
    return _write(Path(path), SSP_NAME, fmus, step_size, stop_time)


def write_mounted_ssp(path: str | Path, beam_fmu: str | Path, controller_fmu: str | Path, support_fmu: str | Path,
                      source_fmu: str | Path, ground_fmu: str | Path, step_size: float, clamp_mass: float,
                      drive_frequency: float, stop_time: float = 2.0) -> Path:
    """Write ``SmartBeamOnSupport.ssp``: the closed loop clamped to the support, the source's force driving the
    support, and validate it.

    The parameter sets differ from the FMUs' start values in: the support's ``attached_mass`` = the beam's
    ``clamp_mass`` (the clamp's force reaches the support as ``clamp_force_dynamic``, without an algebraic
    loop); the beam at rest (``initial_tip_displacement`` = 0: every connector starts at 0, as FMPy's
    ``simulate_ssp`` assumes); the source a 0.1 N sine burst at ``drive_frequency`` for 1 s. The ground
    (BaseExcitation.fmu) stays still (amplitude 0): set its parameters for a prescribed motion of the ground.

    Parameters
    ----------
    path : path-like
        The ``.ssp`` file to write.
    beam_fmu, controller_fmu, support_fmu, source_fmu, ground_fmu : path-like
        The built FMUs (the ground: BaseExcitation.fmu).
    step_size : float
        The fixed master step [s] the annotations ask for.
    clamp_mass : float
        The beam's ``clamp_mass`` [kg].
    drive_frequency : float
        The burst's frequency [Hz] (the reference: the beam's first natural frequency).
    stop_time : float
        Default experiment stop time [s].

    Returns
    -------
    Path

    Raises
    ------
    RuntimeError
        If the archive fails :func:`validate_ssp`.
    """
    fmus = {"beam": Path(beam_fmu), "controller": Path(controller_fmu), "support": Path(support_fmu),
            "disturbance": Path(source_fmu), "ground": Path(ground_fmu)}
    return _write(Path(path), MOUNTED_SSP_NAME, fmus, step_size, stop_time,
                  {"support": {"attached_mass": float(clamp_mass)}, "beam": {"initial_tip_displacement": 0.0},
                   "disturbance": {"amplitude": 0.1, "frequency": float(drive_frequency), "duration": 1.0}})


def validate_ssp(path: str | Path) -> list[str]:
    """Problems of an SSP archive of the closed loop (empty list: none); never raises for a bad file.

    The archive is an untrusted file: it must pass
    :func:`~smartbeam.export.archives.check_archive` (a zip, within the size
    bounds, no member that could leave its folder, no corrupt member), hold
    ``SystemStructure.ssd`` as XML, and every ``source`` the SSD names must be
    a member of the archive (no URI, absolute path or ``..``); each component
    FMU must pass the same archive checks and hold a readable modelDescription.
    ``SystemStructure.ssd`` is then validated against the SSP 1.0 schema FMPy
    ships; in addition every component source must be in the archive, every
    component connector must be a variable of its FMU with the same
    causality, every connection must name existing connectors, every input
    connector must be fed by exactly one connection (two would leave it to
    the engine which one wins: FMPy's ``simulate_ssp`` runs such a file, in
    silence, as an open loop when the feedback loses; none, and FMPy 0.3.32's
    ``simulate_ssp`` feeds it from the connection it resolved before), and the loop's
    connections (:data:`LOOP`) must be there -- without them an engine runs an open
    loop in silence. An input the system does not feed is therefore no connector
    (the beam's ``base_acceleration`` in the clamped loop: it keeps its start value).

    Parameters
    ----------
    path : path-like
        The ``.ssp`` archive.

    Returns
    -------
    list of str
    """
    path = Path(path)
    what = f"SSP {path.name}"
    problems = check_archive(path, what, verify=True)
    if problems:
        return problems
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        if SSD not in names:
            return [f"{what}: no {SSD} in the archive (it has: {', '.join(sorted(names)) or 'nothing'})"]
        ssd_bytes = z.read(SSD)
    try:
        root = ET.fromstring(ssd_bytes)
    except ET.ParseError as exc:
        return [f"{what}: {SSD} is not XML ({exc})"]
    problems = _source_problems(root, names)
    if problems:
        return problems
    try:
        ssd = read_ssd(str(path), validate=True)
    except Exception as exc:  # noqa: BLE001 - FMPy raises a bare Exception with the schema's messages
        return [" ".join(str(exc).split())]
    inputs = set()
    n_pairs = 1
    with tempfile.TemporaryDirectory() as tmp:
        connectors = {(None, c.name) for c in ssd.system.connectors}
        for element in ssd.system.elements:
            # the connectors the SSD declares (checked against the FMU below, where it can be read)
            connectors |= {(element.name, c.name) for c in element.connectors}
            inputs |= {(element.name, c.name) for c in element.connectors if c.kind == "input"}
            source = getattr(element, "source", None)
            if source not in names:
                problems.append(f"component {element.name}: source {source!r} is not in the archive")
                continue
            fmu = f"component {element.name} ({source})"
            try:
                safe_extract(path, tmp, what, members={source})
            except ArchiveError as exc:
                problems += exc.problems
                continue
            found = check_archive(Path(tmp) / source, fmu, verify=True)
            if found:
                problems += found
                continue
            try:
                md = read_model_description(str(Path(tmp) / source))
            except Exception as exc:  # noqa: BLE001 - no modelDescription.xml, not XML, not FMI ...
                problems.append(f"{fmu}: not an FMU ({_why(exc)})")
                continue
            if md.coSimulation is None:
                problems.append(f"{fmu}: not a Co-Simulation FMU")
                continue
            fmu_vars = {v.name: v for v in md.modelVariables}
            if element.name == "beam":
                n_pairs = pairs_of(fmu_vars)
            for c in element.connectors:
                v = fmu_vars.get(c.name)
                if v is None or v.causality != c.kind:
                    problems.append(f"connector {element.name}.{c.name} ({c.kind}): {source} has "
                                    + ("no such variable" if v is None else f"it as {v.causality}"))
    present = set()
    feeds: dict[tuple, list[str]] = {}
    for c in ssd.system.connections:
        present.add((c.startElement, c.startConnector, c.endElement, c.endConnector))
        feeds.setdefault((c.endElement, c.endConnector), []).append(f"{c.startElement or ssd.system.name}."
                                                                    f"{c.startConnector}")
        for el, con in ((c.startElement, c.startConnector), (c.endElement, c.endConnector)):
            if (el, con) not in connectors:
                problems.append(f"connection {c.startElement}.{c.startConnector} -> {c.endElement}."
                                f"{c.endConnector}: no connector {el or ssd.system.name}.{con}")
    for el, con in sorted(inputs):
        n = len(feeds.get((el, con), []))
        if n == 0:  # FMPy's simulate_ssp would feed it from the connection it resolved last
            problems.append(f"input {el}.{con} is connected to nothing")
        elif n > 1:
            problems.append(f"input {el}.{con} is fed by {n} connections ({', '.join(feeds[el, con])}); "
                            "an input must be fed by exactly one")
    for loop in system_spec(ssd.system.name if ssd.system.name in SYSTEMS else SSP_NAME, n_pairs)["required"]:
        if loop not in present:
            problems.append(f"the loop connection {loop[0]}.{loop[1]} -> {loop[2]}.{loop[3]} is missing "
                            "(the system would run open loop)")
    return problems


def _checked_ssd(path: str | Path):
    """The SSD of the SSP ``path`` as an XML element, after the archive checks; ValueError naming the problems."""
    path = Path(path)
    what = f"SSP {path.name}"
    problems = check_archive(path, what)
    if not problems:
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
            if SSD not in names:
                raise ValueError(f"{what}: no {SSD} in the archive")
            try:
                root = ET.fromstring(z.read(SSD))
            except (ET.ParseError, zipfile.BadZipFile, EOFError) as exc:
                raise ValueError(f"{what}: {SSD} is not readable XML ({exc})") from None
        problems = _source_problems(root, names)
    if problems:
        raise ValueError("; ".join(problems))
    return root


def read_parameter_sets(path: str | Path) -> dict[str, dict[str, tuple[str, str]]]:
    """The inline parameter sets of an SSP: ``{component: {name: (type, value text)}}``.

    Parameters
    ----------
    path : path-like
        The ``.ssp`` archive.

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        If the archive fails the checks of :func:`validate_ssp`'s first steps or its SSD cannot be read.
    """
    _checked_ssd(path)
    try:
        ssd = read_ssd(str(path), validate=False)
    except Exception as exc:  # noqa: BLE001 - FMPy raises what lxml and zipfile raise
        raise ValueError(f"SSP {Path(path).name}: {SSD} cannot be read ({' '.join(str(exc).split())})") from None
    out = {}
    for element in ssd.system.elements:
        params = {}
        for binding in element.parameterBindings:
            for pset in binding.parameterValues:
                for p in pset.parameters:
                    params[p.name] = (p.type, p.value)
        out[element.name] = params
    return out


def read_base_step(path: str | Path) -> float | None:
    """The OSP ``FixedStepAlgorithm baseStepSize`` [s] of an SSP's default experiment (None: absent).

    Parameters
    ----------
    path : path-like
        The ``.ssp`` archive.

    Returns
    -------
    float or None

    Raises
    ------
    ValueError
        If the archive fails the archive checks, has no readable SSD, or the step is not a number.
    """
    root = _checked_ssd(path)
    alg = root.find(f"{_q('ssd', 'DefaultExperiment')}//{_q('osp', 'FixedStepAlgorithm')}")
    if alg is None:
        return None
    text = alg.get("baseStepSize")
    try:
        return float(text)
    except (TypeError, ValueError):
        raise ValueError(f"SSP {Path(path).name}: osp:FixedStepAlgorithm baseStepSize = {text!r} is not a "
                         "number of seconds") from None
