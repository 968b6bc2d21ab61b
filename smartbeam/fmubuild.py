"""Build SmartBeam.fmu and AvcController.fmu (pythonfmu), complete their model
descriptions (units, InitialUnknowns, descriptions) and validate them; write
the closed loop as the SSP ``SmartBeamAVC.ssp`` and, on request, as the FMPy
container FMU ``SmartBeamAVC.fmu``.

``python build_fmu.py`` and ``smartbeam build`` both call :func:`build_fmus`.
"""
from __future__ import annotations

import json
import shutil
import tempfile
import warnings
import zipfile
from dataclasses import asdict
from pathlib import Path
from xml.etree import ElementTree as ET

from .config import PARAMETER_UNITS, ControllerSettings, SmartBeamConfig

__all__ = ["build_fmus", "complete_model_description", "validate", "FMU_NAMES", "UNITS"]

FMU_NAMES = ("SmartBeam", "AvcController")
_PACKAGE_DIR = Path(__file__).resolve().parent

# FMI unit definitions: name -> SI base-unit exponents.
UNITS = {
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "s": {"s": 1},
    "1/s": {"s": -1},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "kg/m3": {"kg": 1, "m": -3},
    "m/V": {"kg": -1, "m": -1, "s": 3, "A": 1},
    "1": {},
}

VARIABLE_UNITS = {
    "SmartBeam": {**PARAMETER_UNITS, "actuator_voltage": "V", "tip_force": "N", "sensor_voltage": "V",
                  "tip_displacement": "m", "tip_velocity": "m/s"},
    "AvcController": {"sample_period": "s", "voltage_limit": "V", "target_damping_ratio": "1",
                      "observer_speed": "1", "direct_gain": "1", "sensor_voltage": "V", "actuator_voltage": "V"},
}


def _slave_dir() -> Path:
    """fmu_src/ (installed as the package smartbeam.fmu_src)."""
    import smartbeam.fmu_src as fmu_src  # noqa: PLC0415

    return Path(fmu_src.__path__[0])


def complete_model_description(xml: bytes, model: str) -> bytes:
    """Add units, InitialUnknowns and a clean DefaultExperiment to a pythonfmu model description."""
    root = ET.fromstring(xml)
    units = VARIABLE_UNITS[model]
    used = sorted({u for u in units.values()})
    ud = ET.Element("UnitDefinitions")
    for name in used:
        unit = ET.SubElement(ud, "Unit", name=name)
        ET.SubElement(unit, "BaseUnit", {k: str(v) for k, v in UNITS[name].items()})
    children = list(root)
    root.insert(next(i for i, c in enumerate(children) if c.tag != "CoSimulation"), ud)
    variables = root.find("ModelVariables")
    outputs = []
    for index, sv in enumerate(variables.findall("ScalarVariable"), start=1):
        name = sv.get("name")
        if not sv.get("description"):
            raise ValueError(f"{model}: variable {name} has no description")
        real = sv.find("Real")
        if real is not None:
            if name not in units:
                raise ValueError(f"{model}: variable {name} has no unit")
            real.set("unit", units[name])
        if sv.get("causality") == "output":
            outputs.append(index)
    structure = root.find("ModelStructure")
    init = structure.find("InitialUnknowns")
    if init is None:
        init = ET.SubElement(structure, "InitialUnknowns")
    for index in outputs:
        ET.SubElement(init, "Unknown", index=str(index))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def rewrite_zip(path: Path, edit) -> None:
    """Rewrite the zip archive ``path`` member by member (deflated).

    ``edit(name, data)`` returns the member's new bytes, or None to leave the member out.
    """
    tmp = path.with_suffix(".tmp")
    with zipfile.ZipFile(path) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = edit(item.filename, zin.read(item.filename))
            if data is not None:
                zout.writestr(item.filename, data)
    tmp.replace(path)


def _rewrite_model_description(fmu: Path, model: str) -> None:
    rewrite_zip(fmu, lambda name, data: complete_model_description(data, model)
                if name == "modelDescription.xml" else data)


def validate(fmu: Path) -> list[str]:
    """FMPy's validation problems of ``fmu`` (empty list: none)."""
    from fmpy.validation import validate_fmu

    return list(validate_fmu(str(fmu)))


def _controller_resource(config: SmartBeamConfig, settings: ControllerSettings) -> dict:
    from .reduction import DroppedModeWarning, reduce_model

    models = {}
    for method in ("balanced", "modal"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DroppedModeWarning)  # recorded in the resource instead
            models[method] = reduce_model(config, settings.reduction_order, method).to_dict()
    return {
        "description": "Reduced actuator->sensor models of the smart beam the controller designs itself on",
        "beam_parameters": config.to_parameters(),
        "design_settings": asdict(settings),
        "models": models,
    }


def build_fmus(out_dir: str | Path = "build/fmus", config: SmartBeamConfig | None = None,
               settings: ControllerSettings | None = None, check: bool = True, verbose: bool = True,
               ssp: bool = True, container: bool = False) -> dict[str, Path]:
    """Build both FMUs into ``out_dir`` for ``config`` (default: the reference case).

    The beam FMU's parameter start values are the configuration's; the
    controller FMU carries the reduced models of the configuration and the
    design settings as parameter start values.

    With ``ssp`` also ``SmartBeamAVC.ssp`` (key ``"ssp"``), with ``container``
    also the container FMU ``SmartBeamAVC.fmu`` (key ``"container"``), both
    with the controller's sample period as fixed step; both are validated.

    Raises
    ------
    RuntimeError
        If validation reports any problem (``check=True``).
    """
    from pythonfmu import FmuBuilder

    if not FmuBuilder.has_binary():
        import pythonfmu

        raise RuntimeError(f"pythonfmu imported from {Path(pythonfmu.__file__).parent} has no binary for this "
                           "platform (an FMU's bundled copy shadows the installed one?)")
    config = config or SmartBeamConfig()
    settings = settings or ControllerSettings()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    slaves = _slave_dir()
    built = {}
    with tempfile.TemporaryDirectory(prefix="smartbeam_build_") as tmp:
        tmp = Path(tmp)
        pkg = tmp / "smartbeam"
        shutil.copytree(_PACKAGE_DIR, pkg, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "fmu_src"))
        resource = tmp / "reduced_plant.json"
        resource.write_text(json.dumps(_controller_resource(config, settings), indent=1))
        beam_args = {"params": config.to_parameters()}
        ctrl_args = {"params": {"sample_period": settings.sample_period, "voltage_limit": settings.voltage_limit,
                                "target_damping_ratio": settings.target_damping_ratio,
                                "observer_speed": settings.observer_speed,
                                "reduction_method": settings.reduction_method}}
        jobs = [("SmartBeam", "smartbeam_beam_slave.py", [pkg], beam_args),
                ("AvcController", "smartbeam_avc_slave.py", [pkg, resource], ctrl_args)]
        for model, script, files, args in jobs:
            src = tmp / script
            src.write_text((slaves / script).read_text() + _start_values_code(args["params"]))
            if verbose:
                print(f"building {model}.fmu ...", flush=True)
            fmu = Path(FmuBuilder.build_FMU(src, dest=out / f"{model}.fmu", project_files=files,
                                            canGetAndSetFMUstate=True, canSerializeFMUstate=True))
            _rewrite_model_description(fmu, model)
            if check:
                problems = validate(fmu)
                if problems:
                    raise RuntimeError(f"{fmu.name} failed validation:\n" + "\n".join(map(str, problems)))
            built[model] = fmu
    if ssp:
        from .ssp import write_ssp

        if verbose:
            print("writing SmartBeamAVC.ssp ...", flush=True)
        built["ssp"] = write_ssp(out / "SmartBeamAVC.ssp", built["SmartBeam"], built["AvcController"],
                                 settings.sample_period)
    if container:
        from .container import build_container_fmu

        if verbose:
            print("building the container SmartBeamAVC.fmu ...", flush=True)
        built["container"] = build_container_fmu(out / "SmartBeamAVC.fmu", built["SmartBeam"],
                                                 built["AvcController"], settings.sample_period)
    if verbose:
        for model, fmu in built.items():
            print(f"  {fmu}  (validated: no problems)" if check or model in ("ssp", "container") else f"  {fmu}")
    return built


def _start_values_code(params: dict) -> str:
    """Code appended to a slave script to set the configuration's parameter start values."""
    return ("\n\n# Start values of this build (written by smartbeam.fmubuild)\n"
            f"BUILD_START_VALUES = {params!r}\n")
