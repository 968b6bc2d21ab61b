"""Build SmartBeam.fmu and AvcController.fmu (pythonfmu), complete their model
descriptions from the one interface description, validate them, and write the
closed loop as the SSP ``SmartBeamAVC.ssp`` and, on request, as the FMPy
container FMU ``SmartBeamAVC.fmu``.

Each FMU bundles only :mod:`smartbeam.runtime` (numpy only), and both the
runtime and its slave under names of its own build
(``smartbeam_runtime_<stamp>``, ``smartbeam_beam_<stamp>``): pythonfmu
imports the slave module by name and Python caches modules by name, so two
differently built FMUs in one process each run their own code and start
values, and no FMU depends on modules cached from another FMU's (possibly
deleted) extraction folder. Start values, the controller's design and the
build stamp travel in ``resources/build.json`` (:func:`build_records`).

``python build_fmu.py`` and ``smartbeam build`` both call :func:`build_fmus`.
"""
from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
import warnings
from dataclasses import asdict
from pathlib import Path
from xml.etree import ElementTree as ET

from smartbeam import __version__
from smartbeam.runtime.config import ControllerSettings, SmartBeamConfig
from smartbeam.runtime.interface import INTERFACES, UNITS, initial_dependencies
from smartbeam.runtime.slave import BUILD_FILE
from smartbeam.export.records import read_build_info, require_valid, rewrite_zip, validate

__all__ = ["build_fmus", "build_records", "complete_model_description", "runtime_hash",
           "write_build_record", "FMU_NAMES", "validate", "read_build_info"]

FMU_NAMES = ("SmartBeam", "AvcController")
#: The disturbance source, built with the SSP (one of its components).
SOURCE_NAME = "TipForce"
_RUNTIME_DIR = Path(__file__).resolve().parents[1] / "runtime"
_SLAVE_TEMPLATES = {"SmartBeam": ("smartbeam_beam_slave.py", "smartbeam_beam"),
                    "AvcController": ("smartbeam_avc_slave.py", "smartbeam_avc"),
                    "TipForce": ("smartbeam_source_slave.py", "smartbeam_source")}


def _runtime_sources() -> list[Path]:
    return sorted(p for p in _RUNTIME_DIR.glob("*.py"))


def sources_digest(files, h=None, label=lambda p: p.name):
    """``h`` (default a new sha256) updated with each file's ``label`` and bytes, in the order given."""
    h = hashlib.sha256() if h is None else h
    for p in files:
        h.update(label(p).encode())
        h.update(p.read_bytes())
    return h


def design_code_hash() -> str:
    """A hash of the design code (smartbeam/design) that made a controller's design."""
    return f"design-{sources_digest(sorted((_RUNTIME_DIR.parent / 'design').glob('*.py'))).hexdigest()[:12]}"


def runtime_hash() -> str:
    """``runtime-<hash>``: which runtime the FMUs bundle (a hash of its sources; part of each build record)."""
    return f"runtime-{sources_digest(_runtime_sources()).hexdigest()[:12]}"


def _slave_dir() -> Path:
    """fmu_src/ (installed as the package smartbeam.fmu_src)."""
    import smartbeam.fmu_src as fmu_src  # noqa: PLC0415

    return Path(fmu_src.__path__[0])


def _stamp(record: dict) -> str:
    text = json.dumps(record, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def check_design_size(config: SmartBeamConfig) -> None:
    """ValueError if ``config``'s mesh is beyond what a controller build designs for
    (:data:`smartbeam.runtime.bounds.DESIGN_ELEMENTS_MAX`)."""
    from smartbeam.runtime.bounds import DESIGN_ELEMENTS_MAX

    n = config.mesh.n_elements
    if n > DESIGN_ELEMENTS_MAX:
        raise ValueError(f"n_elements = {n} is invalid for a controller build: at most {DESIGN_ELEMENTS_MAX} "
                         f"(each design is checked against the full plant's closed-loop eigenvalues, O(n^3) in "
                         f"its {4 * n} states: about a minute at {DESIGN_ELEMENTS_MAX} elements, hours at 1000); "
                         f"the beam FMU itself takes n_elements up to 1000 at run time")


def _controller_designs(config: SmartBeamConfig, settings: ControllerSettings) -> dict:
    """Every law's design for both reduction methods (made with python-control), each checked against
    the full plant: ``designs[method]["laws"][law]`` holds the compensator, the largest closed-loop
    pole modulus, whether it is stable (the FMU refuses an unstable one) and the closed loop's first-mode
    decay rate (:func:`smartbeam.design.placement.first_mode_decay`)."""
    import numpy as np

    from smartbeam.design.compensator import closed_loop_poles
    from smartbeam.design.laws import DESIGNED_LAWS, design_law
    from smartbeam.design.placement import first_mode_decay
    from smartbeam.design.reduction import DroppedModeWarning, reduce_model

    check_design_size(config)
    designs = {}
    for method in ("balanced", "modal"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DroppedModeWarning)  # recorded in the design instead
            red = reduce_model(config, settings.reduction_order, method)
        laws = {law: design_law(law, config, settings, red) for law in DESIGNED_LAWS}
        out = {}
        for law, comp in laws.items():
            radius = float(np.abs(closed_loop_poles(config, comp)).max())
            out[law] = {"compensator": comp.to_design(), "max_closed_loop_pole": radius, "stable": radius < 1.0,
                        "first_mode_decay_per_s": first_mode_decay(config, comp)}
            if law == "ppf":
                out[law]["gain_fraction"] = comp.gain_fraction  # after the back-off (design.laws.design_ppf)
        designs[method] = {
            "reduced_model": red.to_dict(),
            "retained_modes": list(red.retained_modes),
            "dropped_low_modes": list(red.dropped_low_modes),
            "laws": out,
        }
    return designs


def _direct_gain_interval(config: SmartBeamConfig, settings: ControllerSettings) -> list:
    """The direct law's stable gains ``[g_min, g_max]`` with the full plant (None: unbounded on that side)."""
    import math

    from smartbeam.design.compensator import direct_gain_interval

    return [None if math.isinf(g) else g for g in direct_gain_interval(config, settings.sample_period,
                                                                       settings.voltage_limit)]


def _direct_max_pole(config: SmartBeamConfig, settings: ControllerSettings, gain: float) -> float:
    """The largest closed-loop pole modulus of the direct law at ``gain`` with the full plant."""
    import numpy as np

    from smartbeam.design.compensator import DirectFeedback, closed_loop_poles

    return float(np.abs(closed_loop_poles(config, DirectFeedback(gain, settings.sample_period,
                                                                 settings.voltage_limit))).max())


def _control_version() -> str:
    import control

    return control.__version__


def build_records(config: SmartBeamConfig | None = None, settings: ControllerSettings | None = None) -> dict:
    """The ``build.json`` records of both FMUs for ``config`` and ``settings`` (with their stamps)."""
    config = config or SmartBeamConfig()
    settings = settings or ControllerSettings()
    runtime = runtime_hash()
    step = settings.sample_period  # every FMU's default experiment steps at the controller's sample period
    beam = {"model": "SmartBeam", "smartbeam_version": __version__, "runtime": runtime, "default_step": step,
            "start_values": config.to_parameters()}
    ctrl = {"model": "AvcController", "smartbeam_version": __version__, "runtime": runtime, "default_step": step,
            "start_values": {"sample_period": settings.sample_period, "voltage_limit": settings.voltage_limit,
                             "target_damping_ratio": settings.target_damping_ratio,
                             "observer_speed": settings.observer_speed, "direct_gain": 1.0e7, "enabled": True,
                             "control_law": settings.control_law, "reduction_method": settings.reduction_method},
            "beam_parameters": config.to_parameters(), "design_settings": asdict(settings),
            "design_code": design_code_hash(), "python_control": _control_version(),
            "designs": _controller_designs(config, settings),
            "direct_gain_interval": _direct_gain_interval(config, settings)}
    # the direct law's loop at the FMU's start value of direct_gain (what a run that does not set it gets)
    ctrl["direct_max_closed_loop_pole"] = _direct_max_pole(config, settings, ctrl["start_values"]["direct_gain"])
    source = {"model": "TipForce", "smartbeam_version": __version__, "runtime": runtime, "default_step": step,
              "start_values": {"amplitude": 0.0, "frequency": 0.0, "start_time": 0.0, "duration": 1e9}}
    for rec in (beam, ctrl, source):
        rec["stamp"] = _stamp(rec)
    return {"SmartBeam": beam, "AvcController": ctrl, "TipForce": source}


def _pythonfmu_sources() -> list[Path]:
    """The Python files pythonfmu bundles into every FMU (its own package)."""
    import pythonfmu

    return sorted(Path(pythonfmu.__file__).parent.glob("*.py"))


def _add_bytecode(fmu: Path, sources: list[tuple[Path, str]]) -> None:
    """Add hash-checked bytecode for the FMU's Python files ``(source, path in the FMU)``.

    An FMU is extracted afresh for every load, so without it every load compiles the slave, the
    runtime and pythonfmu's own package again (about 15 ms per FMU here, and the heap churn of
    compiling at load made pythonfmu's exit path crash more often in a C host). Hash-checked
    ``.pyc`` files (PEP 552) stay valid whatever the extracted files' times are, and are ignored
    by other Python versions and when a source is edited.
    """
    import importlib.util
    import py_compile
    import tempfile
    import zipfile

    with zipfile.ZipFile(fmu, "a") as z, tempfile.TemporaryDirectory() as tmp:
        for src, arc in sources:
            cached = Path(importlib.util.cache_from_source(str(Path(tmp) / arc)))
            cached.parent.mkdir(parents=True, exist_ok=True)
            py_compile.compile(str(src), cfile=str(cached), dfile=arc, doraise=True,
                               invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
            z.write(cached, cached.relative_to(tmp).as_posix())


def write_build_record(folder: str | Path, record: dict) -> Path:
    """Write ``record`` as ``folder/build.json`` (a resources folder for the slave classes)."""
    path = Path(folder) / BUILD_FILE
    path.write_text(json.dumps(record, indent=1))
    return path


def complete_model_description(xml: bytes, model: str) -> bytes:
    """Units, the choices' ranges, InitialUnknowns and output dependencies from the interface description."""
    root = ET.fromstring(xml)
    spec = {v.name: v for v in INTERFACES[model]}
    variables = root.find("ModelVariables")
    svs = variables.findall("ScalarVariable")
    index = {sv.get("name"): i for i, sv in enumerate(svs, start=1)}
    if set(index) != set(spec):
        raise ValueError(f"{model}: the slave's variables {sorted(index)} are not the interface's {sorted(spec)}")
    used_units = []
    for sv in svs:
        v = spec[sv.get("name")]
        if sv.get("description") != v.description:
            raise ValueError(f"{model}: variable {v.name}'s description differs from the interface")
        if v.type == "Real":
            sv.find("Real").set("unit", v.unit)
            if v.unit not in used_units:
                used_units.append(v.unit)
        elif v.type == "Enumeration":  # an Integer choice (libcosim ignores FMI Enumerations)
            el = sv.find("Integer")
            el.set("min", "1")
            el.set("max", str(len(v.items)))
    children = list(root)
    at = next(i for i, c in enumerate(children) if c.tag not in ("CoSimulation", "ModelExchange"))
    ud = ET.Element("UnitDefinitions")
    for name in used_units:
        ET.SubElement(ET.SubElement(ud, "Unit", name=name), "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
    root.insert(at, ud)
    structure = root.find("ModelStructure")
    outputs = structure.find("Outputs")
    for unknown in outputs.findall("Unknown"):
        v = spec[svs[int(unknown.get("index")) - 1].get("name")]
        unknown.set("dependencies", " ".join(str(index[d]) for d in v.depends_on))  # "": no direct feedthrough
    init = structure.find("InitialUnknowns")
    if init is None:
        init = ET.SubElement(structure, "InitialUnknowns")
    for unknown in list(init):
        init.remove(unknown)
    for v in INTERFACES[model]:
        if v.causality == "output":
            ET.SubElement(init, "Unknown", index=str(index[v.name]), dependencies=initial_dependencies(v, index))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def build_fmus(out_dir: str | Path = "build/fmus", config: SmartBeamConfig | None = None,
               settings: ControllerSettings | None = None, check: bool = True, verbose: bool = True,
               ssp: bool = True, container: bool = False, standalone: bool = False) -> dict[str, Path]:
    """Build both FMUs into ``out_dir`` for ``config`` (default: the reference case).

    The beam FMU's parameter start values are the configuration's; the
    controller FMU carries its two designs (balanced and modal truncation,
    made here with python-control for ``settings``) and the design settings
    as its start values.

    With ``ssp`` also the disturbance source ``TipForce.fmu`` and
    ``SmartBeamAVC.ssp`` (keys ``"TipForce"``, ``"ssp"``), with ``container``
    also the container FMU ``SmartBeamAVC.fmu`` (key ``"container"``), both
    with the controller's sample period as fixed step; both are validated. With
    ``standalone`` also the C-source FMUs ``standalone/SmartBeam.fmu`` and
    ``standalone/AvcController.fmu`` (keys ``"standalone/SmartBeam"``,
    ``"standalone/AvcController"``; :mod:`.standalone`), compiled with the
    system C compiler and validated; with both, also their container
    ``standalone/SmartBeamAVC.fmu`` (key ``"standalone/container"``), which
    needs no Python.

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
    records = build_records(config, settings)
    slaves = _slave_dir()
    built = {}
    with tempfile.TemporaryDirectory(prefix="smartbeam_build_") as tmp:
        tmp = Path(tmp)
        for model in FMU_NAMES + ((SOURCE_NAME,) if ssp else ()):
            record = records[model]
            template, prefix = _SLAVE_TEMPLATES[model]
            work = tmp / model
            runtime = f"smartbeam_runtime_{record['stamp']}"
            pkg = work / runtime  # beside the slave script: pythonfmu imports it from there at build time
            pkg.mkdir(parents=True)
            for src in _runtime_sources():
                shutil.copy2(src, pkg / src.name)
            resource = write_build_record(work, record)
            src = work / f"{prefix}_{record['stamp']}.py"
            src.write_text((slaves / template).read_text().replace("smartbeam.runtime", runtime))
            if verbose:
                print(f"building {model}.fmu ...", flush=True)
            fmu = Path(FmuBuilder.build_FMU(src, dest=out / f"{model}.fmu", project_files=[pkg, resource],
                                            canGetAndSetFMUstate=True, canSerializeFMUstate=True))
            rewrite_zip(fmu, lambda name, data, m=model: complete_model_description(data, m)
                        if name == "modelDescription.xml" else data)
            _add_bytecode(fmu, [(src, f"resources/{src.name}")]
                          + [(p, f"resources/{runtime}/{p.name}") for p in sorted(pkg.glob("*.py"))]
                          + [(p, f"resources/pythonfmu/{p.name}") for p in _pythonfmu_sources()])
            if check:
                require_valid(fmu)
            built[model] = fmu
    if ssp:
        from smartbeam.export.ssp import write_ssp

        if verbose:
            print("writing SmartBeamAVC.ssp ...", flush=True)
        built["ssp"] = write_ssp(out / "SmartBeamAVC.ssp", built["SmartBeam"], built["AvcController"],
                                 built[SOURCE_NAME], settings.sample_period)
    if container:
        from smartbeam.export.container import build_container_fmu

        if verbose:
            print("building the container SmartBeamAVC.fmu ...", flush=True)
        built["container"] = build_container_fmu(out / "SmartBeamAVC.fmu", built["SmartBeam"],
                                                 built["AvcController"], settings.sample_period)
    if standalone:
        from smartbeam.export.standalone import build_standalone

        for model, fmu in build_standalone(out, records, check=check, verbose=False).items():
            built[f"standalone/{model}"] = fmu
        if container:  # the closed loop with no Python at all (the pythonfmu container inherits their exit path)
            from smartbeam.export.container import build_container_fmu

            if verbose:
                print("building the container standalone/SmartBeamAVC.fmu ...", flush=True)
            built["standalone/container"] = build_container_fmu(
                out / "standalone" / "SmartBeamAVC.fmu", built["standalone/SmartBeam"],
                built["standalone/AvcController"], settings.sample_period)
    if verbose:
        for model, fmu in built.items():
            print(f"  {fmu}  (validated: no problems)" if check or model.endswith(("ssp", "container"))
                  else f"  {fmu}")
    return built
