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

import importlib.util
import json
import math
import py_compile
import shutil
import tempfile
import warnings
import zipfile
from dataclasses import asdict
from pathlib import Path
from typing import Any

import control
import numpy as np
import pythonfmu
from pythonfmu import FmuBuilder

import smartbeam.fmu_src as fmu_src
from smartbeam import __version__
from smartbeam.design.compensator import DirectFeedback, closed_loop_poles, direct_gain_interval
from smartbeam.design.laws import DESIGNED_LAWS, design_law
from smartbeam.design.placement import first_mode_decay
from smartbeam.design.reduction import DroppedModeWarning, check_order, reduce_model
from smartbeam.export.container import build_container_fmu
from smartbeam.export.modeldescription import model_description, pythonfmu_facts
from smartbeam.export.records import read_build_info, record_stamp, require_valid, rewrite_zip, sources_digest, validate
from smartbeam.export.ssp import write_mounted_ssp, write_ssp
from smartbeam.export.standalone import build_standalone
from smartbeam.runtime.bounds import DESIGN_ELEMENTS_MAX
from smartbeam.runtime.config import REDUCTION_METHODS, ControllerSettings, SmartBeamConfig
from smartbeam.runtime.model import modal_model
from smartbeam.runtime.interface import interface, start_values
from smartbeam.runtime.slave import BUILD_FILE

__all__ = ["build_fmus", "build_records", "complete_model_description", "runtime_hash",
           "write_build_record", "FMU_NAMES", "validate", "read_build_info", "check_design_size",
           "check_design"]

FMU_NAMES = ("SmartBeam", "AvcController")
#: The disturbance source, built with the SSP (one of its components).
SOURCE_NAME = "TipForce"
#: The support of the mounted beam, built with the SSPs (a component of SmartBeamOnSupport.ssp).
SUPPORT_NAME = "Support"
#: The base-excitation source (a shaker's table), built with the SSPs.
BASE_NAME = "BaseExcitation"
_RUNTIME_DIR = Path(__file__).resolve().parents[1] / "runtime"
_SLAVE_TEMPLATES = {"SmartBeam": ("smartbeam_beam_slave.py", "smartbeam_beam"),
                    "AvcController": ("smartbeam_avc_slave.py", "smartbeam_avc"),
                    "TipForce": ("smartbeam_source_slave.py", "smartbeam_source"),
                    "Support": ("smartbeam_support_slave.py", "smartbeam_support"),
                    "BaseExcitation": ("smartbeam_base_slave.py", "smartbeam_base")}


def _runtime_sources() -> list[Path]:
    return sorted(p for p in _RUNTIME_DIR.glob("*.py"))


def design_code_hash() -> str:
    """A hash of the design code (smartbeam/design) that made a controller's design.

    Returns
    -------
    str
        ``design-<hash>``, 12 hex digits of the hash of its sources.
    """
    return f"design-{sources_digest(sorted((_RUNTIME_DIR.parent / 'design').glob('*.py'))).hexdigest()[:12]}"


def runtime_hash() -> str:
    """``runtime-<hash>``: which runtime the FMUs bundle (a hash of its sources; part of each build record).

    Returns
    -------
    str
        ``runtime-`` and 12 hex digits.
    """
    return f"runtime-{sources_digest(_runtime_sources()).hexdigest()[:12]}"


def _slave_dir() -> Path:
    """fmu_src/ (installed as the package smartbeam.fmu_src)."""
    return Path(fmu_src.__path__[0])


def check_design_size(config: SmartBeamConfig) -> None:
    """ValueError if ``config``'s mesh is beyond what a controller build designs for
    (:data:`smartbeam.runtime.bounds.DESIGN_ELEMENTS_MAX`).

    Parameters
    ----------
    config : SmartBeamConfig
        The beam a controller is to be built for.

    Raises
    ------
    ValueError
        If its ``n_elements`` exceeds that bound.
    """
    n = config.mesh.n_elements
    if n > DESIGN_ELEMENTS_MAX:
        raise ValueError(f"n_elements = {n} is invalid for a controller build: at most {DESIGN_ELEMENTS_MAX} "
                         f"(each design is checked against the full plant's closed-loop eigenvalues, O(n^3) in "
                         f"its {4 * n} states: about a minute at {DESIGN_ELEMENTS_MAX} elements, hours at 1000); "
                         f"the beam FMU itself takes n_elements up to 1000 at run time")


def check_design(config: SmartBeamConfig, settings: ControllerSettings) -> None:
    """The design settings' checks that need the beam, made before anything is built or run.

    The mesh must be within a controller build's size (:func:`check_design_size`), and the reduction order an even
    number of states the full model of this beam has (:func:`smartbeam.design.reduction.check_order`).

    Parameters
    ----------
    config : SmartBeamConfig
        The plant's configuration.
    settings : ControllerSettings
        The controller's design settings.

    Raises
    ------
    ValueError
        Naming the setting as a configuration file or ``--param`` gives it (``n_elements = ...``,
        ``reduction_order = ... is invalid for this beam: ...``).
    """
    check_design_size(config)
    n_states = 2 * config.mesh.n_elements * 2  # two degrees of freedom per free node, two states each
    try:
        check_order(settings.reduction_order, n_states)
    except ValueError as exc:
        raise ValueError(f"reduction_order = {settings.reduction_order!r} is invalid for this beam: "
                         f"{str(exc).split(': ', 1)[-1]} ({config.mesh.n_elements} elements)") from None

def _controller_designs(config: SmartBeamConfig, settings: ControllerSettings) -> dict:
    """Every law's design for both reduction methods (made with python-control), each checked against
    the full plant: ``designs[method]["laws"][law]`` holds the compensator, the largest closed-loop
    pole modulus, whether it is stable (the FMU refuses an unstable one) and the closed loop's first-mode
    decay rate (:func:`smartbeam.design.placement.first_mode_decay`). A law that cannot be designed for this beam
    has no compensator and the reason as ``error`` (the FMU refuses it with that reason; the others stay)."""
    check_design_size(config)
    designs = {}
    for method in REDUCTION_METHODS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DroppedModeWarning)  # recorded in the design instead
            red = reduce_model(config, settings.reduction_order, method)
        out: dict[str, dict[str, Any]] = {}
        for law in DESIGNED_LAWS:
            try:
                comp = design_law(law, config, settings, red)
            except ValueError as exc:  # (e.g. a Riccati equation too ill-conditioned to solve for this beam)
                # the FMU refuses this law with the reason; the other laws stay usable
                out[law] = {"compensator": None, "error": " ".join(str(exc).split()), "max_closed_loop_pole": None,
                            "stable": False, "first_mode_decay_per_s": None}
                continue
            radius = float(np.abs(closed_loop_poles(config, comp)).max())
            out[law] = {"compensator": comp.to_design(), "max_closed_loop_pole": radius, "stable": radius < 1.0,
                        "first_mode_decay_per_s": first_mode_decay(config, comp)}
            if law in ("ppf", "pid"):
                out[law]["gain_fraction"] = comp.gain_fraction  # after the back-off (design_ppf, design_pid)
        designs[method] = {
            "reduced_model": red.to_dict(),
            "retained_modes": list(red.retained_modes),
            "dropped_low_modes": list(red.dropped_low_modes),
            "laws": out,
        }
    return designs


def _direct_gain_interval(config: SmartBeamConfig, settings: ControllerSettings) -> list:
    """The direct law's stable gains ``[g_min, g_max]`` with the full plant (None: unbounded on that side)."""
    return [None if math.isinf(g) else g for g in direct_gain_interval(config, settings.sample_period,
                                                                       settings.voltage_limit)]


def _direct_max_pole(config: SmartBeamConfig, settings: ControllerSettings, gain) -> float:
    """The largest closed-loop pole modulus of the direct law at ``gain`` with the full plant."""
    return float(np.abs(closed_loop_poles(config, DirectFeedback(gain, settings.sample_period,
                                                                 settings.voltage_limit))).max())


def _control_version() -> str:
    return control.__version__


def build_records(config: SmartBeamConfig | None = None, settings: ControllerSettings | None = None) -> dict:
    """The ``build.json`` records of both FMUs for ``config`` and ``settings`` (with their stamps).

    Parameters
    ----------
    config : SmartBeamConfig, optional
        The beam (None: the reference case, ``SmartBeamConfig()``).
    settings : ControllerSettings, optional
        The controller's design settings (None: ``ControllerSettings()``).

    Returns
    -------
    dict
        ``{"SmartBeam": ..., "AvcController": ..., "TipForce": ...}``: each FMU's record, the controller's with
        its designs made here, and each with its ``stamp``.

    Raises
    ------
    ValueError
        If ``config`` is a bare beam, its mesh is beyond what a controller build designs
        for (:func:`check_design_size`), or a design cannot be made for it.
    """
    config = config or SmartBeamConfig()
    settings = settings or ControllerSettings()
    runtime = runtime_hash()
    step = settings.sample_period  # every FMU's default experiment steps at the controller's sample period
    p = config.n_pairs
    pairs = {"n_pairs": p} if p > 1 else {}  # (one pair: the record as before several pairs existed)
    beam = {"model": "SmartBeam", "smartbeam_version": __version__, "runtime": runtime, "default_step": step,
            **pairs, "start_values": start_values("SmartBeam", config)}
    ctrl_start = start_values("AvcController", settings, n_pairs=p)
    ctrl: dict[str, Any] = {
            "model": "AvcController", "smartbeam_version": __version__, "runtime": runtime, "default_step": step,
            **pairs, "start_values": ctrl_start,
            "beam_parameters": config.to_parameters(), "design_settings": asdict(settings),
            "design_code": design_code_hash(), "python_control": _control_version(),
            "designs": _controller_designs(config, settings)}
    if p == 1:  # several pairs' gains are checked together at run time (runtime.plant.direct_feedback_radius)
        ctrl["direct_gain_interval"] = _direct_gain_interval(config, settings)
    # the direct law's loop at the FMU's start values of direct_gain (what a run that does not set it gets)
    gains = ctrl_start["direct_gain"] if p == 1 else [ctrl_start[f"direct_gain[{k}]"] for k in range(1, p + 1)]
    ctrl["direct_max_closed_loop_pole"] = _direct_max_pole(config, settings, gains)
    source = {"model": "TipForce", "smartbeam_version": __version__, "runtime": runtime, "default_step": step,
              "start_values": start_values("TipForce")}
    support = {"model": "Support", "smartbeam_version": __version__, "runtime": runtime, "default_step": step,
               "start_values": start_values("Support")}
    base = {"model": "BaseExcitation", "smartbeam_version": __version__, "runtime": runtime, "default_step": step,
            "start_values": start_values("BaseExcitation")}
    for rec in (beam, ctrl, source, support, base):
        rec["stamp"] = record_stamp(rec)
    return {"SmartBeam": beam, "AvcController": ctrl, "TipForce": source, "Support": support, "BaseExcitation": base}


def _mounted(config: SmartBeamConfig, settings: ControllerSettings) -> tuple[float, float, float]:
    """SmartBeamOnSupport.ssp's step (a tenth of the sample period: the coupling's error is first order in it,
    3 % of range at 0.25 ms for the reference pair), the beam's clamp_mass and its first natural frequency
    (the drive's)."""
    mm = modal_model(config)
    return settings.sample_period / 10, mm.clamp_mass, float(np.sqrt(mm.w2[0]) / (2 * np.pi))


def _pythonfmu_sources() -> list[Path]:
    """The Python files pythonfmu bundles into every FMU (its own package)."""
    return sorted(Path(pythonfmu.__file__).parent.glob("*.py"))


def _add_bytecode(fmu: Path, sources: list[tuple[Path, str]]) -> None:
    """Add hash-checked bytecode for the FMU's Python files ``(source, path in the FMU)``.

    An FMU is extracted afresh for every load, so without it every load compiles the slave, the
    runtime and pythonfmu's own package again (about 15 ms per FMU here, and the heap churn of
    compiling at load made pythonfmu's exit path crash more often in a C host). Hash-checked
    ``.pyc`` files (PEP 552) stay valid whatever the extracted files' times are, and are ignored
    by other Python versions and when a source is edited.
    """
    with zipfile.ZipFile(fmu, "a") as z, tempfile.TemporaryDirectory() as tmp:
        for src, arc in sources:
            cached = Path(importlib.util.cache_from_source(str(Path(tmp) / arc)))
            cached.parent.mkdir(parents=True, exist_ok=True)
            py_compile.compile(str(src), cfile=str(cached), dfile=arc, doraise=True,
                               invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
            z.write(cached, cached.relative_to(tmp).as_posix())


def write_build_record(folder: str | Path, record: dict) -> Path:
    """Write ``record`` as ``folder/build.json`` (a resources folder for the slave classes).

    Parameters
    ----------
    folder : str or Path
        An existing folder.
    record : dict
        A build record (one of :func:`build_records`).

    Returns
    -------
    Path
        The file written.
    """
    path = Path(folder) / BUILD_FILE
    path.write_text(json.dumps(record, indent=1))
    return path


def complete_model_description(xml: bytes, model: str, record: dict) -> bytes:
    """The model description of a pythonfmu FMU of ``model``, written by our one writer.

    pythonfmu's own description (``xml``) is read only for what its binary and
    slave fix -- the GUID, the capability flags, the log categories -- and
    checked against the interface description: the same variables with the
    same descriptions and value references. Everything else comes from the
    interface (:func:`smartbeam.export.modeldescription.model_description`) and
    the build ``record`` (start values, default step).

    Parameters
    ----------
    xml : bytes
        pythonfmu's ``modelDescription.xml``.
    model : str
        ``SmartBeam``, ``AvcController`` or ``TipForce``.
    record : dict
        The FMU's build record (:func:`build_records`).

    Returns
    -------
    bytes
        The completed ``modelDescription.xml``.

    Raises
    ------
    ValueError
        If pythonfmu's variables differ from the interface's.
    """
    facts = pythonfmu_facts(xml)
    n_pairs = record.get("n_pairs", 1)
    spec = interface(model, n_pairs)
    refs = facts["value_references"]
    if set(refs) != {v.name for v in spec}:
        raise ValueError(f"{model}: the slave's variables {sorted(refs)} are not the interface's "
                         f"{sorted(v.name for v in spec)}")
    wrong = [v.name for vr, v in enumerate(spec) if refs[v.name] != vr]
    if wrong:
        raise ValueError(f"{model}: the slave registered {', '.join(wrong)} out of the interface's order")
    return model_description(model, guid=facts["guid"], description=facts["description"],
                             cosimulation=facts["cosimulation"], start_values=record["start_values"],
                             default_step=record["default_step"], generation_tool=facts["generation_tool"],
                             generation_date=facts["generation_date"], log_categories=facts["log_categories"],
                             n_pairs=n_pairs)


def build_fmus(out_dir: str | Path = "build/fmus", config: SmartBeamConfig | None = None,
               settings: ControllerSettings | None = None, check: bool = True, verbose: bool = True,
               ssp: bool = True, container: bool = False, standalone: bool = False,
               fmi_versions: tuple[str, ...] = ("2.0", "3.0"), windows: bool | None = None) -> dict[str, Path]:
    """Build both FMUs into ``out_dir`` for ``config`` (default: the reference case).

    The beam FMU's parameter start values are the configuration's; the
    controller FMU carries its two designs (balanced and modal truncation,
    made here with python-control for ``settings``) and the design settings
    as its start values.

    With ``ssp`` also the disturbance source ``TipForce.fmu`` and
    ``SmartBeamAVC.ssp`` (keys ``"TipForce"``, ``"ssp"``), with ``container``
    also the container FMU ``SmartBeamAVC.fmu`` (key ``"container"``), both
    with the controller's sample period as fixed step; both are validated. With
    ``standalone`` also the C-source FMUs ``standalone/SmartBeam.fmu``,
    ``standalone/AvcController.fmu`` and ``standalone/TipForce.fmu`` (keys
    ``"standalone/SmartBeam"``, ... ; :mod:`.standalone`; Co-Simulation and
    Model Exchange), compiled with the system C compiler and validated, and
    their closed-loop SSP ``standalone/SmartBeamAVC.ssp`` (key
    ``"standalone/ssp"``), and the same three FMUs as FMI 3.0 in
    ``standalone/fmi3/`` (keys ``"standalone/fmi3/SmartBeam"`` ...); with
    ``container`` also their container ``standalone/SmartBeamAVC.fmu`` (key
    ``"standalone/container"``). None of these needs Python.

    Parameters
    ----------
    out_dir : str or Path
        The folder the FMUs go in (created if missing).
    config : SmartBeamConfig, optional
        The beam (None: the reference case, ``SmartBeamConfig()``).
    settings : ControllerSettings, optional
        The controller's design settings (None: ``ControllerSettings()``).
    check : bool
        Validate each Python and standalone FMU with FMPy (the SSP and the containers are validated always).
    verbose : bool
        Print the progress and the files built.
    ssp : bool
        Also build ``TipForce.fmu`` and write ``SmartBeamAVC.ssp``.
    container : bool
        Also build the container FMU(s).
    standalone : bool
        Also build the C-source FMUs.
    fmi_versions : tuple of str
        Which standards of the C-source FMUs: ``2.0`` (with their SSP and container) and/or ``3.0``.
    windows : bool, optional
        Whether the C-source FMUs carry a 64-bit Windows library too (None: when the MinGW-w64 cross compiler is
        installed; see :func:`~smartbeam.export.standalone.build_standalone`).

    Returns
    -------
    dict of str to Path
        The files built, by the keys above (``"SmartBeam"`` and ``"AvcController"`` always).

    Raises
    ------
    RuntimeError
        If validation reports any problem (``check=True``), if the pythonfmu imported has no binary for
        this platform, or (``standalone``) if no C compiler is found, compiling fails, or ``windows`` is
        True and MinGW-w64 is not installed.
    ValueError
        If no controller can be built for ``config`` (:func:`build_records`).
    """
    if not FmuBuilder.has_binary():
        raise RuntimeError(f"pythonfmu imported from {Path(pythonfmu.__file__).parent} has no binary for this "
                           "platform (an FMU's bundled copy shadows the installed one?)")
    config = config or SmartBeamConfig()
    settings = settings or ControllerSettings()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    records = build_records(config, settings)
    slaves = _slave_dir()
    built = {}
    with tempfile.TemporaryDirectory(prefix="smartbeam_build_") as tmp_name:
        tmp = Path(tmp_name)
        for model in FMU_NAMES + ((SOURCE_NAME, SUPPORT_NAME, BASE_NAME) if ssp else ()):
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
            rewrite_zip(fmu, lambda name, data, m=model, r=record: complete_model_description(data, m, r)
                        if name == "modelDescription.xml" else data)
            _add_bytecode(fmu, [(src, f"resources/{src.name}")]
                          + [(p, f"resources/{runtime}/{p.name}") for p in sorted(pkg.glob("*.py"))]
                          + [(p, f"resources/pythonfmu/{p.name}") for p in _pythonfmu_sources()])
            if check:
                require_valid(fmu)
            built[model] = fmu
    if ssp:
        if verbose:
            print("writing SmartBeamAVC.ssp ...", flush=True)
        built["ssp"] = write_ssp(out / "SmartBeamAVC.ssp", built["SmartBeam"], built["AvcController"],
                                 built[SOURCE_NAME], settings.sample_period)
        if config.n_pairs > 1:  # (the support's coupling, smartbeam.design.mounted, is of one pair so far)
            if verbose:
                print(f"not writing SmartBeamOnSupport.ssp: the mounted beam has one pair so far (this beam has "
                      f"{config.n_pairs})", flush=True)
        else:
            if verbose:
                print("writing SmartBeamOnSupport.ssp ...", flush=True)
            built["mounted_ssp"] = write_mounted_ssp(out / "SmartBeamOnSupport.ssp", built["SmartBeam"],
                                                     built["AvcController"], built[SUPPORT_NAME],
                                                     built[SOURCE_NAME], built[BASE_NAME], *_mounted(config, settings))
    if container:
        if verbose:
            print("building the container SmartBeamAVC.fmu ...", flush=True)
        built["container"] = build_container_fmu(out / "SmartBeamAVC.fmu", built["SmartBeam"],
                                                 built["AvcController"], settings.sample_period)
    if standalone:
        if verbose:
            print("compiling the standalone FMUs ...", flush=True)
        for model, fmu in build_standalone(out, records, check=check, verbose=False, standards=fmi_versions,
                                           windows=windows).items():
            built[f"standalone/{model}"] = fmu
    if standalone and "2.0" in fmi_versions:  # the closed loop of the C FMUs as an SSP: no Python at all
        built["standalone/ssp"] = write_ssp(out / "standalone" / "SmartBeamAVC.ssp", built["standalone/SmartBeam"],
                                            built["standalone/AvcController"], built["standalone/TipForce"],
                                            settings.sample_period)
        if config.n_pairs == 1:  # (the mounted beam has one pair so far, as above)
            built["standalone/mounted_ssp"] = write_mounted_ssp(
                out / "standalone" / "SmartBeamOnSupport.ssp", built["standalone/SmartBeam"],
                built["standalone/AvcController"], built["standalone/Support"], built["standalone/TipForce"],
                built["standalone/BaseExcitation"], *_mounted(config, settings))
        if container:  # the closed loop with no Python at all (the pythonfmu container inherits their exit path)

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
