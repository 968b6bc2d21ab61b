"""The closed loop as an SSP 1.0 system: ``SmartBeamAVC.ssp`` (MODEL.md §8).

The archive holds both FMUs under ``resources/``, and one
``SystemStructure.ssd`` with

* the components ``beam`` (SmartBeam.fmu) and ``controller`` (AvcController.fmu),
  each with its connectors and an inline parameter set ``reference`` (every
  parameter of the FMU at the value the FMU was built with);
* the connections ``beam.sensor_voltage -> controller.sensor_voltage`` and
  ``controller.actuator_voltage -> beam.actuator_voltage``;
* a system input ``tip_force`` [N] wired to ``beam.tip_force``;
* a default experiment 0..10 s with the annotations engines read to pick a
  fixed-step master at the controller's sample period: OSP's
  ``osp:FixedStepAlgorithm baseStepSize`` (libcosim) and OpenModelica's
  ``oms:SimulationInformation/oms:FixedStepMaster`` (OMSimulator).

libcosim's SSD reader is not namespace-aware: it looks for the literal
prefixes ``ssd:``, ``ssc:``, ``ssv:`` and ``osp:``, so exactly those are used.
libcosim also requires every connection to start and end at a component: the
system-level ``tip_force`` connection makes its reader fail ("No such node
(<xmlattr>.startElement)"). The archive therefore carries a second SSD,
``SmartBeamAVC_osp.ssd``: the same system without the system connector (in
libcosim the disturbance is set on ``beam.tip_force`` directly). libcosim
loads a named ``.ssd`` file given its path: extract the archive and pass that
file (:func:`extract_osp_variant`).
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

__all__ = ["write_ssp", "validate_ssp", "read_parameter_sets", "read_base_step", "extract_osp_variant",
           "SSP_NAME", "OSP_VARIANT", "COMPONENTS", "CONNECTIONS", "NS"]

SSP_NAME = "SmartBeamAVC"
OSP_VARIANT = f"{SSP_NAME}_osp.ssd"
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
COMPONENTS = {"beam": "SmartBeam.fmu", "controller": "AvcController.fmu"}
#: (start component, start connector, end component, end connector); None = the system
CONNECTIONS = (
    ("beam", "sensor_voltage", "controller", "sensor_voltage"),
    ("controller", "actuator_voltage", "beam", "actuator_voltage"),
    (None, "tip_force", "beam", "tip_force"),
)
_SYSTEM_INPUTS = {"tip_force": "N"}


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


def system_structure(beam_fmu: Path, controller_fmu: Path, step_size: float, stop_time: float = 10.0,
                     system_connector: bool = True) -> bytes:
    """The ``SystemStructure.ssd`` document (bytes, UTF-8) for the two FMUs."""
    from ..runtime.interface import UNITS

    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0", name=SSP_NAME,
                      description="Smart cantilever beam (piezo sensor/actuator) with its active vibration "
                                  "controller, closed loop",
                      generationTool="smartbeam")
    system = _sub(root, "ssd", "System", name=SSP_NAME,
                  description="beam.sensor_voltage -> controller -> beam.actuator_voltage; "
                              "tip_force: disturbance at the beam tip")
    units: dict[str, None] = {}
    if system_connector:
        sc = _sub(system, "ssd", "Connectors")
        for name, unit in _SYSTEM_INPUTS.items():
            _sub(_sub(sc, "ssd", "Connector", name=name, kind="input"), "ssc", "Real", unit=unit)
            units.setdefault(unit, None)
    elements = _sub(system, "ssd", "Elements")
    sources = {"beam": beam_fmu, "controller": controller_fmu}
    for name, fmu_name in COMPONENTS.items():
        variables = _model_variables(sources[name])
        comp = _sub(elements, "ssd", "Component", name=name, type="application/x-fmu-sharedlibrary",
                    source=f"resources/{fmu_name}", implementation="CoSimulation")
        _connectors(comp, variables, units)
        _parameter_binding(comp, variables, "reference", f"the parameters {fmu_name} was built with")
    connections = _sub(system, "ssd", "Connections")
    for start_el, start_c, end_el, end_c in CONNECTIONS:
        if start_el is None and not system_connector:
            continue
        attrib = {"startConnector": start_c, "endElement": end_el, "endConnector": end_c}
        if start_el is not None:
            attrib["startElement"] = start_el
        _sub(connections, "ssd", "Connection", **attrib)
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


def write_ssp(path: str | Path, beam_fmu: str | Path, controller_fmu: str | Path, step_size: float,
              stop_time: float = 10.0) -> Path:
    """Write ``SmartBeamAVC.ssp`` (the two FMUs and the system structure) and validate it.

    Parameters
    ----------
    path : path-like
        The ``.ssp`` file to write.
    beam_fmu, controller_fmu : path-like
        The built FMUs; their parameter start values become the ``reference`` parameter sets.
    step_size : float
        The fixed master step [s] the annotations ask for (the controller's sample period).
    stop_time : float
        Default experiment stop time [s].

    Raises
    ------
    RuntimeError
        If the system structure fails validation against FMPy's SSP 1.0 schema.
    """
    path = Path(path)
    beam_fmu, controller_fmu = Path(beam_fmu), Path(controller_fmu)
    ssd = system_structure(beam_fmu, controller_fmu, step_size, stop_time)
    osp = system_structure(beam_fmu, controller_fmu, step_size, stop_time, system_connector=False)
    tmp = path.with_suffix(".ssp.tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        z.writestr(OSP_VARIANT, osp)
        z.write(beam_fmu, f"resources/{COMPONENTS['beam']}")
        z.write(controller_fmu, f"resources/{COMPONENTS['controller']}")
    problems = validate_ssp(tmp)
    if problems:
        tmp.unlink()
        raise RuntimeError(f"{path.name} failed SSP validation: " + "; ".join(problems))
    tmp.replace(path)
    return path


def validate_ssp(path: str | Path) -> list[str]:
    """Problems of an SSP archive (empty list: none).

    ``SystemStructure.ssd`` (and the libcosim variant, if present) are
    validated against the SSP 1.0 schema FMPy ships; in addition every
    component source must be in the archive, every component connector must
    be a variable of its FMU with the same causality, and every connection
    must name existing connectors.
    """
    import tempfile

    from fmpy import read_model_description
    from fmpy.ssp.ssd import read_ssd, validate_tree
    from lxml import etree

    path = Path(path)
    try:
        ssd = read_ssd(str(path), validate=True)
    except Exception as exc:  # noqa: BLE001 - FMPy raises a bare Exception with the schema's messages
        return [" ".join(str(exc).split())]
    problems = []
    with zipfile.ZipFile(path) as z, tempfile.TemporaryDirectory() as tmp:
        names = set(z.namelist())
        if OSP_VARIANT in names:
            try:
                validate_tree(etree.fromstring(z.read(OSP_VARIANT)), "SystemStructureDescription.xsd")
            except Exception as exc:  # noqa: BLE001
                problems.append(f"{OSP_VARIANT}: " + " ".join(str(exc).split()))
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
            connectors |= {(element.name, c.name) for c in element.connectors}
    for c in ssd.system.connections:
        for el, con in ((c.startElement, c.startConnector), (c.endElement, c.endConnector)):
            if (el, con) not in connectors:
                problems.append(f"connection {c.startElement}.{c.startConnector} -> {c.endElement}."
                                f"{c.endConnector}: no connector {el or ssd.system.name}.{con}")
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


def extract_osp_variant(ssp: str | Path, directory: str | Path) -> Path:
    """Extract ``ssp`` into ``directory``; return the path of its libcosim variant SSD.

    ``libcosimpy.CosimExecution.from_ssp_file`` accepts that path (libcosim
    resolves the FMU sources relative to the SSD's folder).
    """
    directory = Path(directory)
    with zipfile.ZipFile(ssp) as z:
        if OSP_VARIANT not in z.namelist():
            raise ValueError(f"{Path(ssp).name} has no {OSP_VARIANT} (not written by smartbeam?)")
        z.extractall(directory)
    return directory / OSP_VARIANT
