"""The closed loop as an SSP 1.0 system: ``SmartBeamAVC.ssp``.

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

The same archive loads as it is in libcosim, FMPy's ``simulate_ssp`` and
OMSimulator. libcosim's SSD reader is not namespace-aware: it looks for the
literal prefixes ``ssd:``, ``ssc:``, ``ssv:`` and ``osp:``, so exactly those
are used. Enumerations are written as their Integer values in the parameter
sets (libcosim and OMSimulator read Real, Integer and Boolean values).
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

__all__ = ["write_ssp", "validate_ssp", "read_parameter_sets", "read_base_step",
           "SSP_NAME", "COMPONENTS", "CONNECTIONS", "LOOP", "NS"]

SSP_NAME = "SmartBeamAVC"
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)

#: component name -> FMU file name inside resources/
COMPONENTS = {"beam": "SmartBeam.fmu", "controller": "AvcController.fmu", "disturbance": "TipForce.fmu"}
#: The feedback loop: without both of these the system is not the closed loop.
LOOP = (
    ("beam", "sensor_voltage", "controller", "sensor_voltage"),
    ("controller", "actuator_voltage", "beam", "actuator_voltage"),
)
#: (start component, start connector, end component, end connector)
CONNECTIONS = LOOP + (("disturbance", "tip_force", "beam", "tip_force"),)


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _sub(parent, prefix, tag, **attrib):
    return ET.SubElement(parent, _q(prefix, tag), {k: str(v) for k, v in attrib.items()})


def _fmt(value: float) -> str:
    return repr(float(value))


def _model_variables(fmu: Path):
    from fmpy import read_model_description

    return read_model_description(str(fmu)).modelVariables


def _connectors(parent, variables, units: dict):
    conns = _sub(parent, "ssd", "Connectors")
    for v in variables:
        if v.causality not in ("input", "output"):
            continue
        c = _sub(conns, "ssd", "Connector", name=v.name, kind=v.causality)
        kwargs = {"unit": v.unit} if v.unit else {}
        _sub(c, "ssc", v.type, **kwargs)
        if v.unit:
            units.setdefault(v.unit, None)


def _parameter_binding(parent, variables, set_name: str, description: str):
    from ..runtime.interface import UNITS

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
            _sub(p, "ssv", "Real", value=_fmt(v.start), **({"unit": v.unit} if v.unit else {}))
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


def system_structure(fmus: dict[str, Path], step_size: float, stop_time: float = 10.0) -> bytes:
    """The ``SystemStructure.ssd`` document (bytes, UTF-8) for the FMUs ``{component: path}``."""
    from ..runtime.interface import UNITS

    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0", name=SSP_NAME,
                      description="Smart cantilever beam (piezo sensor/actuator) with its active vibration "
                                  "controller, closed loop",
                      generationTool="smartbeam")
    system = _sub(root, "ssd", "System", name=SSP_NAME,
                  description="beam.sensor_voltage -> controller -> beam.actuator_voltage; "
                              "disturbance.tip_force -> beam.tip_force")
    units: dict[str, None] = {}
    elements = _sub(system, "ssd", "Elements")
    for name, fmu_name in COMPONENTS.items():
        variables = _model_variables(fmus[name])
        comp = _sub(elements, "ssd", "Component", name=name, type="application/x-fmu-sharedlibrary",
                    source=f"resources/{fmu_name}", implementation="CoSimulation")
        _connectors(comp, variables, units)
        _parameter_binding(comp, variables, "reference", f"the parameters {fmu_name} was built with")
    connections = _sub(system, "ssd", "Connections")
    for start_el, start_c, end_el, end_c in CONNECTIONS:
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

    Raises
    ------
    RuntimeError
        If the archive fails :func:`validate_ssp`.
    """
    path = Path(path)
    fmus = {"beam": Path(beam_fmu), "controller": Path(controller_fmu), "disturbance": Path(source_fmu)}
    ssd = system_structure(fmus, step_size, stop_time)
    tmp = path.with_suffix(".ssp.tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        for name, fmu_name in COMPONENTS.items():
            z.write(fmus[name], f"resources/{fmu_name}")
    problems = validate_ssp(tmp)
    if problems:
        tmp.unlink()
        raise RuntimeError(f"{path.name} failed SSP validation: " + "; ".join(problems))
    tmp.replace(path)
    return path


def validate_ssp(path: str | Path) -> list[str]:
    """Problems of an SSP archive of the closed loop (empty list: none).

    ``SystemStructure.ssd`` is validated against the SSP 1.0 schema FMPy
    ships; in addition every component source must be in the archive, every
    component connector must be a variable of its FMU with the same
    causality, every connection must name existing connectors, every input
    connector must be fed by exactly one connection (two would leave it to
    the engine which one wins: FMPy's ``simulate_ssp`` runs such a file, in
    silence, as an open loop when the feedback loses), and both loop connections (:data:`LOOP`)
    must be there -- without them an engine runs an open loop in silence.
    """
    import tempfile

    from fmpy import read_model_description
    from fmpy.ssp.ssd import read_ssd

    path = Path(path)
    try:
        ssd = read_ssd(str(path), validate=True)
    except Exception as exc:  # noqa: BLE001 - FMPy raises a bare Exception with the schema's messages
        return [" ".join(str(exc).split())]
    problems = []
    inputs = set()
    with zipfile.ZipFile(path) as z, tempfile.TemporaryDirectory() as tmp:
        names = set(z.namelist())
        connectors = {(None, c.name) for c in ssd.system.connectors}
        for element in ssd.system.elements:
            source = getattr(element, "source", None)
            if source not in names:
                problems.append(f"component {element.name}: source {source!r} is not in the archive")
                continue
            z.extract(source, tmp)
            fmu_vars = {v.name: v for v in read_model_description(str(Path(tmp) / source)).modelVariables}
            for c in element.connectors:
                v = fmu_vars.get(c.name)
                if v is None or v.causality != c.kind:
                    problems.append(f"connector {element.name}.{c.name} ({c.kind}): {source} has "
                                    + ("no such variable" if v is None else f"it as {v.causality}"))
                if c.kind == "input":
                    inputs.add((element.name, c.name))
            connectors |= {(element.name, c.name) for c in element.connectors}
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
        if n == 0:
            problems.append(f"input {el}.{con} is connected to nothing")
        elif n > 1:
            problems.append(f"input {el}.{con} is fed by {n} connections ({', '.join(feeds[el, con])}); "
                            "an input must be fed by exactly one")
    for loop in LOOP:
        if loop not in present:
            problems.append(f"the loop connection {loop[0]}.{loop[1]} -> {loop[2]}.{loop[3]} is missing "
                            "(the system would run open loop)")
    return problems


def read_parameter_sets(path: str | Path) -> dict[str, dict[str, tuple[str, str]]]:
    """The inline parameter sets of an SSP: ``{component: {name: (type, value text)}}``."""
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(path), validate=False)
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
    """The OSP ``FixedStepAlgorithm baseStepSize`` [s] of an SSP's default experiment (None: absent)."""
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    alg = root.find(f"{_q('ssd', 'DefaultExperiment')}//{_q('osp', 'FixedStepAlgorithm')}")
    return None if alg is None else float(alg.get("baseStepSize"))
