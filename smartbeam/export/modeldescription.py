"""The one writer of our FMI 2.0 model descriptions, for every kind of FMU.

Both the pythonfmu FMUs and the standalone C FMUs get their
``modelDescription.xml`` from :func:`model_description`, written from the
interface description (:mod:`smartbeam.runtime.interface`): variables in
interface order (value reference = position), their causality, variability,
units and unit definitions, the choices' ranges, the parameters' bounds as
``min``/``max``, start values, output dependencies and ``InitialUnknowns``.
What differs between the kinds -- the model identifier, the GUID, the
capability flags, the log categories and the source files -- is passed in.
For a pythonfmu FMU these come from the description pythonfmu wrote
(:func:`pythonfmu_facts`), which is otherwise replaced.

The standalone C FMUs' FMI 3.0 variants get theirs from
:func:`model_description_fmi3` (the same variables in FMI 3.0's types) and
their ``sources/buildDescription.xml`` from :func:`build_description_fmi3`.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any
from xml.etree import ElementTree as ET

from smartbeam import __version__
from smartbeam.runtime.interface import INTERFACES, PAIR_NAME, UNITS, Variable, enumeration_value, interface

__all__ = ["model_description", "model_description_fmi3", "build_description_fmi3", "pythonfmu_facts", "format_value",
           "start_value"]


def format_value(value: Any) -> str:
    """A start value as FMI 2.0 XML writes it (``true``/``false``, integers, shortest round-trip reals).

    Parameters
    ----------
    value : bool, int or float
        The value.

    Returns
    -------
    str
        Its text in the XML.
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


def start_value(var: Variable, start_values: Mapping[str, Any]) -> Any:
    """``var``'s start value as the FMU declares it: a choice by its Integer value, a Boolean as a bool.

    Parameters
    ----------
    var : Variable
        A parameter of the interface description.
    start_values : mapping
        Start values by name (choices by item name).

    Returns
    -------
    bool, int or float
        The value the model description and the C tables declare.
    """
    value = start_values[var.name]
    if var.type == "Enumeration":
        return enumeration_value(var, value)
    if var.type == "Boolean":
        return bool(value)
    return value


def pythonfmu_facts(xml: bytes) -> dict[str, Any]:
    """What pythonfmu's own description says about its binary and slave, for :func:`model_description`.

    Parameters
    ----------
    xml : bytes
        The ``modelDescription.xml`` pythonfmu wrote.

    Returns
    -------
    dict
        ``guid``, ``generation_tool``, ``generation_date``, ``description``, ``cosimulation`` (the
        ``CoSimulation`` element's attributes), ``log_categories`` (``(name, description)`` pairs) and
        ``value_references`` (``{name: value reference}``).

    Raises
    ------
    ValueError
        If the description lacks its ``CoSimulation`` or ``ModelVariables`` element.
    """
    root = ET.fromstring(xml)
    cs = root.find("CoSimulation")
    if cs is None:
        raise ValueError("pythonfmu's model description has no CoSimulation element")
    cats = root.find("LogCategories")
    variables = root.find("ModelVariables")
    if variables is None:
        raise ValueError("pythonfmu's model description has no ModelVariables element")
    return {
        "guid": root.get("guid"), "generation_tool": root.get("generationTool"),
        "generation_date": root.get("generationDateAndTime"), "description": root.get("description"),
        "cosimulation": dict(cs.attrib),
        "log_categories": [(c.get("name"), c.get("description", "")) for c in (cats if cats is not None else [])],
        "value_references": {sv.get("name"): int(sv.get("valueReference", "-1"))
                             for sv in variables.findall("ScalarVariable")},
    }


def _unit_definitions(root: ET.Element, spec: Sequence[Variable], extra: Sequence[str] = ()) -> None:
    """The ``UnitDefinitions`` element: every unit a Real variable of ``spec`` uses, in first-use order, then
    ``extra``'s."""
    used: list[str] = []
    for v in spec:
        if v.unit and v.type == "Real" and v.unit not in used:
            used.append(v.unit)
    used += [u for u in extra if u not in used]
    ud = ET.SubElement(root, "UnitDefinitions")
    for name in used:
        ET.SubElement(ET.SubElement(ud, "Unit", name=name), "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})


def _value_attributes(v: Variable, start_values: Mapping[str, Any]) -> dict[str, str]:
    """``v``'s start, unit and bounds as both FMI versions write them (a choice's range is ``1..len(items)``)."""
    attrs = {}
    if v.causality == "parameter":
        attrs["start"] = format_value(start_value(v, start_values))
    elif v.causality == "input":
        attrs["start"] = format_value(0.0)
    if v.type == "Real":
        attrs["unit"] = v.unit or "1"
    if v.type == "Enumeration":
        attrs["min"], attrs["max"] = "1", str(len(v.items or ()))
    elif v.bounds is not None and v.type in ("Real", "Integer"):
        lo, hi, _ = v.bounds
        attrs["min"] = format_value(int(lo) if v.type == "Integer" else float(lo))
        attrs["max"] = format_value(int(hi) if v.type == "Integer" else float(hi))
    return attrs


def _structure(spec: Sequence[Variable], local_variables: Sequence[Mapping[str, Any]]) -> dict[str, list]:
    """The model structure by variable names, for either FMI version to write with its own references:
    ``outputs``, ``derivatives`` and ``initial`` as ``(name, dependency names)`` pairs. An output depends on
    the states it is made from (tip displacement on the displacements, the loads on the support on all, the
    others on the velocities) and on the inputs it feeds through; a
    state's initial value on the parameters the tip displacement's initial value depends on, a derivative's
    also on the loads and the damping."""
    states = [v["name"] for v in local_variables if v["derivative_of"] is None]
    half = len(states) // 2

    def on_states(v: Variable) -> list[str]:
        if not states:
            return []
        if v.name.startswith("clamp_") or v.name == "acceleration":  # elastic and damping forces
            return states
        return states[:half] if v.name in ("tip_displacement", "displacement") else states[half:]

    names = {v.name for v in spec}
    outputs = [v for v in spec if v.causality == "output"]
    # the modal states start in the initial shape, the build's shape scaled by the initial tip displacement
    shape = sorted({d for v in outputs if v.name == "tip_displacement" for d in v.initial_depends_on})
    initial = [(v.name, list(v.initial_depends_on)) for v in spec if v.causality in ("output", "calculatedParameter")]
    for local in local_variables:
        extra = () if local["derivative_of"] is None else ("actuator_voltage", "tip_force", "base_acceleration",
                                                           "rayleigh_alpha", "rayleigh_beta", "support_mass",
                                                           "support_stiffness", "support_damping", "attached_mass",
                                                           "drive_force", "beam_force", "ground_acceleration")
        # (a variable of one per pair: all its pairs', name[1] ... name[p])
        initial.append((local["name"], [*shape, *(n for e in extra for n in ([e] if e in names else sorted(
            (x for x in names if x.startswith(e + "[")), key=lambda x: int(x[len(e) + 1:-1]))))]))
    return {"outputs": [(v.name, [*v.depends_on, *on_states(v)]) for v in outputs],
            "derivatives": [(d["name"], list(d["depends_on"])) for d in local_variables
                            if d["derivative_of"] is not None],
            "initial": initial}


def model_description(model: str, *, guid: str, description: str, cosimulation: Mapping[str, str],
                      start_values: Mapping[str, Any], default_step: float, generation_tool: str,
                      log_categories: Sequence[tuple[str, str]], generation_date: str | None = None,
                      source_files: Sequence[str] = (), model_exchange: Mapping[str, str] | None = None,
                      local_variables: Sequence[Mapping[str, Any]] = (), n_pairs: int = 1) -> bytes:
    """The ``modelDescription.xml`` of ``model``'s FMU (FMI 2.0 Co-Simulation, and Model Exchange if asked).

    Parameters
    ----------
    model : str
        ``SmartBeam``, ``AvcController`` or ``TipForce``: the interface description it is written from.
    guid, description, generation_tool : str
        The root element's attributes.
    cosimulation : mapping
        The ``CoSimulation`` element's attributes (``modelIdentifier`` and the capability flags).
    start_values : mapping
        Every parameter's start value by name (choices by item name).
    default_step : float
        The default experiment's step size [s] (0 to 10 s).
    log_categories : sequence of (str, str)
        ``(name, description)`` of each log category.
    generation_date : str, optional
        ``generationDateAndTime``.
    source_files : sequence of str
        The C sources listed under ``SourceFiles`` (none for a binary-only FMU).
    model_exchange : mapping, optional
        The ``ModelExchange`` element's attributes, for an FMU that also implements Model Exchange.
    local_variables : sequence of mapping
        Model Exchange's continuous states and their derivatives, after the interface's variables:
        ``name``, ``description``, ``derivative_of`` (None for a state) and ``depends_on`` (a derivative's
        dependencies). The outputs then depend on the states (tip displacement on the displacements, the
        others on the velocities), as the model structure lists them.
    n_pairs : int
        The number of sensor/actuator pairs the FMU is built for: its variables of one per pair are
        ``name[1]`` … ``name[p]`` (:func:`smartbeam.runtime.interface.interface`; the structured naming
        convention's array elements).

    Returns
    -------
    bytes
        The UTF-8 XML document.
    """
    spec = interface(model, n_pairs)
    attrs = {"fmiVersion": "2.0", "modelName": model, "guid": guid, "description": description,
             "author": "smartbeam developers", "version": __version__, "generationTool": generation_tool}
    if generation_date:
        attrs["generationDateAndTime"] = generation_date
    attrs.update(variableNamingConvention="structured", numberOfEventIndicators="0")
    root = ET.Element("fmiModelDescription", attrs)
    interfaces = ([("ModelExchange", model_exchange)] if model_exchange is not None else []) \
        + [("CoSimulation", cosimulation)]
    for tag, interface_attrs in interfaces:
        element = ET.SubElement(root, tag, dict(interface_attrs))
        if source_files:
            files = ET.SubElement(element, "SourceFiles")
            for name in source_files:
                ET.SubElement(files, "File", name=name)
    _unit_definitions(root, spec)
    cats = ET.SubElement(root, "LogCategories")
    for name, text in log_categories:
        ET.SubElement(cats, "Category", name=name, description=text)
    ET.SubElement(root, "DefaultExperiment", startTime="0.0", stopTime="10.0", stepSize=format_value(default_step))
    mv = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(spec):
        sv_attrs = {"name": v.name, "valueReference": str(vr), "description": v.description,
                    "causality": v.causality, "variability": v.variability}
        if v.initial:
            sv_attrs["initial"] = v.initial
        sv = ET.SubElement(mv, "ScalarVariable", sv_attrs)
        # a choice is an Integer here (libcosim ignores FMI 2.0 Enumerations)
        ET.SubElement(sv, {"Enumeration": "Integer"}.get(v.type, v.type), _value_attributes(v, start_values))
    for vr, local in enumerate(local_variables, start=len(spec)):
        sv = ET.SubElement(mv, "ScalarVariable", {"name": local["name"], "valueReference": str(vr),
                                                   "description": local["description"], "causality": "local",
                                                   "variability": "continuous", "initial": "calculated"})
        real = ET.SubElement(sv, "Real")
        if local["derivative_of"] is not None:
            real.set("derivative", str(len(spec) + 1 + [v["name"] for v in local_variables].index(
                local["derivative_of"])))
    index = {v.name: i for i, v in enumerate(spec, start=1)}
    index.update({v["name"]: i for i, v in enumerate(local_variables, start=len(spec) + 1)})
    structure = _structure(spec, local_variables)

    def joined(names) -> str:
        return " ".join(str(i) for i in sorted(index[d] for d in names))

    ms = ET.SubElement(root, "ModelStructure")
    outs = ET.SubElement(ms, "Outputs")
    for name, deps in structure["outputs"]:  # no input among the dependencies: no direct feedthrough
        ET.SubElement(outs, "Unknown", index=str(index[name]), dependencies=joined(deps))
    if structure["derivatives"]:
        ders = ET.SubElement(ms, "Derivatives")
        for name, deps in structure["derivatives"]:
            ET.SubElement(ders, "Unknown", index=str(index[name]), dependencies=joined(deps))
    init = ET.SubElement(ms, "InitialUnknowns")
    for name, deps in structure["initial"]:
        ET.SubElement(init, "Unknown", index=str(index[name]), dependencies=joined(deps))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def model_description_fmi3(model: str, *, token: str, description: str, cosimulation: Mapping[str, str],
                           model_exchange: Mapping[str, str], start_values: Mapping[str, Any], default_step: float,
                           generation_tool: str, log_categories: Sequence[tuple[str, str]],
                           local_variables: Sequence[Mapping[str, Any]] = (), n_pairs: int = 1) -> bytes:
    """The ``modelDescription.xml`` of ``model``'s FMI 3.0 FMU (Co-Simulation and Model Exchange).

    The same variables as the FMI 2.0 description (names, value references, causality, variability,
    units, descriptions, start values, bounds) in FMI 3.0's types: ``Float64`` for reals, ``Int32`` for
    integers, ``Enumeration`` (with an ``EnumerationType`` named after the variable) for the choices,
    ``Boolean``; the independent variable ``time`` takes the value reference after the last variable.
    Dependencies are value references, as FMI 3.0 has them.

    Parameters
    ----------
    model : str
        ``SmartBeam``, ``AvcController`` or ``TipForce``.
    token, description, generation_tool : str
        The root element's ``instantiationToken``, ``description`` and ``generationTool``.
    cosimulation, model_exchange : mapping
        The ``CoSimulation`` and ``ModelExchange`` elements' attributes.
    start_values : mapping
        Every parameter's start value by name (choices by item name).
    default_step : float
        The default experiment's step size [s].
    log_categories : sequence of (str, str)
        ``(name, description)`` of each log category.
    local_variables : sequence of mapping
        Model Exchange's continuous states and their derivatives (as :func:`model_description` takes them).
    n_pairs : int
        The number of sensor/actuator pairs: with several, each variable of one per pair is one FMI 3.0 array
        of ``n_pairs`` elements (``<Dimension start="p"/>``, its one pair's name and description, the elements'
        start values in order) whose value reference is its first element's scalar index (the next variable's
        follows its last element's: the C tables stay those of FMI 2.0's scalars).

    Returns
    -------
    bytes
        The UTF-8 XML document.
    """
    spec = interface(model, n_pairs)
    base = {v.name: v for v in INTERFACES[model]}
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": model, "instantiationToken": token, "description": description,
        "author": "smartbeam developers", "version": __version__, "generationTool": generation_tool,
        "variableNamingConvention": "structured"})
    ET.SubElement(root, "ModelExchange", dict(model_exchange))
    ET.SubElement(root, "CoSimulation", dict(cosimulation))
    _unit_definitions(root, spec, ("s",))  # time's
    choices = [v for v in spec if v.type == "Enumeration"]
    if choices:
        types = ET.SubElement(root, "TypeDefinitions")
        for v in choices:
            et = ET.SubElement(types, "EnumerationType", name=v.name)
            for i, item in enumerate(v.items or (), start=1):
                ET.SubElement(et, "Item", name=item, value=str(i))
    cats = ET.SubElement(root, "LogCategories")
    for name, text in log_categories:
        ET.SubElement(cats, "Category", name=name, description=text)
    ET.SubElement(root, "DefaultExperiment", startTime="0.0", stopTime="10.0", stepSize=format_value(default_step))
    mv = ET.SubElement(root, "ModelVariables")
    time_vr = len(spec) + len(local_variables)
    ET.SubElement(mv, "Float64", name="time", valueReference=str(time_vr), causality="independent",
                  variability="continuous", description="simulation time", unit="s")
    vrs: dict[str, int] = {}  # every scalar's name -> its variable's value reference (an array's: its first's)
    for vr, v in enumerate(spec):
        pair = PAIR_NAME.match(v.name)
        if pair is not None:
            vrs[v.name] = vrs[f"{pair.group(1)}[1]"] if pair.group(2) != "1" else vr
            if pair.group(2) != "1":
                continue
            one = base[pair.group(1)]  # the array: its one pair's variable, n_pairs elements
            elements = [x for x in spec if x.name.startswith(one.name + "[")]
            values = _value_attributes(elements[0], start_values)  # unit and bounds (the elements' own)
            if one.causality in ("parameter", "input"):
                values["start"] = " ".join(_value_attributes(x, start_values)["start"] for x in elements)
        else:
            vrs[v.name] = vr
            one, values = v, _value_attributes(v, start_values)
        tag = {"Real": "Float64", "Integer": "Int32", "Enumeration": "Enumeration", "Boolean": "Boolean"}[one.type]
        attrs = {"name": one.name, "valueReference": str(vr), "description": one.description,
                 "causality": one.causality, "variability": one.variability}
        if one.type == "Enumeration":
            attrs["declaredType"] = one.name
        if one.initial:
            attrs["initial"] = one.initial
        element = ET.SubElement(mv, tag, {**attrs, **values})
        if pair is not None:
            ET.SubElement(element, "Dimension", start=str(n_pairs))
    vrs.update({v["name"]: i for i, v in enumerate(local_variables, start=len(spec))})
    for local in local_variables:
        attrs = {"name": local["name"], "valueReference": str(vrs[local["name"]]),
                 "description": local["description"], "causality": "local", "variability": "continuous",
                 "initial": "calculated"}
        if local["derivative_of"] is not None:
            attrs["derivative"] = str(vrs[local["derivative_of"]])
        ET.SubElement(mv, "Float64", attrs)
    structure = _structure(spec, local_variables)

    def joined(names) -> str:
        return " ".join(str(i) for i in sorted({vrs[d] for d in names}))

    ms = ET.SubElement(root, "ModelStructure")
    for tag, key in (("Output", "outputs"), ("ContinuousStateDerivative", "derivatives"),
                     ("InitialUnknown", "initial")):
        listed: dict[int, set[str]] = {}  # an array's elements are one unknown: the union of their dependencies
        for name, deps in structure[key]:
            listed.setdefault(vrs[name], set()).update(deps)
        for vr, deps in listed.items():
            ET.SubElement(ms, tag, valueReference=str(vr), dependencies=joined(deps))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def build_description_fmi3(model_identifier: str, source_files: Sequence[str]) -> bytes:
    """``sources/buildDescription.xml`` of an FMI 3.0 source FMU: the C sources to compile, as C99.

    Parameters
    ----------
    model_identifier : str
        The FMU's model identifier.
    source_files : sequence of str
        The translation units under ``sources/``.

    Returns
    -------
    bytes
        The UTF-8 XML document.
    """
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    config = ET.SubElement(root, "BuildConfiguration", modelIdentifier=model_identifier)
    files = ET.SubElement(config, "SourceFileSet", language="C99")
    for name in source_files:
        ET.SubElement(files, "SourceFile", name=name)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)
