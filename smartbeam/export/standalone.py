"""Standalone FMUs: the beam and the controller as C-source FMI 2.0 Co-Simulation FMUs.

Once a configuration is chosen the model is a small linear system: damped
modal oscillators (the beam) and a discrete compensator (the controller).
:func:`build_standalone` writes both as FMUs that need no Python at the
importer: the modal data and the compensators' matrices, computed here from
the Python model and the build's designs, become constants of a generated
``model_data.h``; the hand-written C (``smartbeam/export/csrc``) steps them
exactly as the Python runtime does (closed-form ZOH per mode, the same
sample handling). Each FMU carries its C sources under ``sources/``
(declared in the model description) and a ``binaries/<platform>`` library
compiled here with the system C compiler.

The contract is the Python FMUs': the same variables (names, value
references, types, causality, variability, units, descriptions and start
values, all from :mod:`smartbeam.runtime.interface`), a distinct
``modelIdentifier`` (``SmartBeam_standalone``, ``AvcController_standalone``)
so both kinds load in one process. Beam parameters other than
``initial_tip_displacement``, ``rayleigh_alpha`` and ``rayleigh_beta`` are
the build's (any other value is refused with fmi2Error and a message), and
so are the controller's design settings, as in the Python controller.
"""
from __future__ import annotations

import json
import os
import platform
import shlex
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path

import fmpy
import numpy as np

from smartbeam import __version__
from smartbeam.design.laws import DESIGNED_LAWS
from smartbeam.export.modeldescription import model_description as write_model_description
from smartbeam.export.modeldescription import start_value
from smartbeam.export.records import record_stamp, require_valid, sources_digest
from smartbeam.runtime.config import CONTROL_LAWS, REDUCTION_METHODS, SmartBeamConfig
from smartbeam.runtime.interface import INTERFACES
from smartbeam.runtime.laws import ObserverCompensator
from smartbeam.runtime.model import initial_state, modal_model

__all__ = ["build_standalone", "model_data", "STANDALONE_DIR", "MODEL_IDENTIFIERS", "TUNABLE_BEAM",
           "compile_flags", "find_compiler", "C_SOURCES", "platform_binary"]

#: Subfolder of the build folder that holds the standalone FMUs.
STANDALONE_DIR = "standalone"
MODEL_IDENTIFIERS = {"SmartBeam": "SmartBeam_standalone", "AvcController": "AvcController_standalone"}
#: Beam parameters the standalone beam honours (the others are the build's).
TUNABLE_BEAM = ("rayleigh_alpha", "rayleigh_beta", "initial_tip_displacement")
CSRC = Path(__file__).resolve().parent / "csrc"
#: The hand-written C of each model (the generated model_data.h and the FMI headers come with it).
C_SOURCES = {"SmartBeam": "beam.c", "AvcController": "controller.c"}
_FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
#: Flags of the build (and of an importer's build from the sources): C99, warnings on, optimised,
#: only the fmi2 functions exported.
_FLAGS = ["-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra", "-pedantic"]



def compile_flags() -> list[str]:
    """The C compiler flags of the standalone build (and of an importer's build from the sources).

    Returns
    -------
    list of str
        A new list: C99, warnings on, optimised, only the fmi2 functions exported (a Windows ``.dll`` is
        compiled without ``-fPIC`` and ``-fvisibility=hidden``).
    """
    return list(_FLAGS)


def find_compiler() -> list[str] | None:
    """The C compiler command: ``$CC`` (split like a shell, so ``CC="ccache gcc"`` works), else ``cc``,
    ``gcc`` or ``clang`` on the PATH; None if there is none.

    Returns
    -------
    list of str or None
        The command's words, or None.
    """
    cc = os.environ.get("CC")
    if cc:
        return shlex.split(cc)
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return [path]
    return None


def platform_binary() -> tuple[str, str]:
    """``(platform folder, library suffix)`` of this machine in FMI 2.0 terms.

    FMI 2.0 names x86 platforms only (``linux64`` is x86-64 Linux); macOS folders are ``darwin64``
    whatever the CPU, as FMPy and most tools use them.

    Returns
    -------
    folder : str
        ``darwin64``, ``linux32``/``linux64`` or ``win32``/``win64``.
    suffix : str
        ``.dylib``, ``.so`` or ``.dll``.

    Raises
    ------
    RuntimeError
        On a platform FMI 2.0 has no folder for (an importer there compiles the FMU's sources).
    """
    system, machine = platform.system(), platform.machine().lower()
    bits = "64" if sys.maxsize > 2**32 else "32"
    x86 = machine in ("x86_64", "amd64", "i386", "i686", "x86")
    if system == "Darwin" and bits == "64":
        return "darwin64", ".dylib"
    if system == "Linux" and x86:
        return f"linux{bits}", ".so"
    if system == "Windows" and x86:
        return f"win{bits}", ".dll"
    raise RuntimeError(f"FMI 2.0 defines no binaries folder for {system} on {machine}: the FMU's C sources "
                       "(sources/) compile there")


# --- data ----------------------------------------------------------------------------------------

def _c_array(name: str, values, ctype: str = "double") -> str:
    vals = [repr(float(v)) for v in np.ravel(values)]
    if not vals:
        vals = ["0.0"]
    lines = []
    for i in range(0, len(vals), 4):
        lines.append("    " + ", ".join(vals[i:i + 4]) + ",")
    return f"static const {ctype} {name}[{len(vals)}] = {{\n" + "\n".join(lines) + "\n};\n"


def _c_string(text: str) -> str:
    """A C string literal of ``text``: printable ASCII as is, every other byte of its UTF-8 as an octal
    escape, and ``?`` escaped (no trigraphs under -std=c99)."""
    out = []
    for byte in text.encode("utf-8"):
        ch = chr(byte)
        if ch in '"\\?':
            out.append("\\" + ch)
        elif 0x20 <= byte < 0x7F:
            out.append(ch)
        else:
            out.append(f"\\{byte:03o}")
    return '"' + "".join(out) + '"'




def _var_table(model: str, start_values: dict, structural: set[str]) -> str:
    """The VarInfo table and the VR_ macros of ``model`` (value reference = position in the interface)."""
    rows, macros = [], []
    for vr, var in enumerate(INTERFACES[model]):
        macros.append(f"#define VR_{var.name} {vr}")
        ftype = {"Real": "R", "Integer": "I", "Enumeration": "I", "Boolean": "B"}[var.type]
        start = float(start_value(var, start_values)) if var.causality == "parameter" else 0.0
        lo, hi, why = -np.inf, np.inf, ""
        if var.bounds is not None and var.name not in structural:  # a structural value is checked for equality
            lo, hi, why = var.bounds
        elif var.type == "Enumeration":
            lo, hi = 1, len(var.items or ())
        elif var.type == "Boolean":
            lo, hi = 0, 1
        items = ", ".join(f"{i + 1} = {n}" for i, n in enumerate(var.items or ()))

        def num(x):
            return "HUGE_VAL" if x == np.inf else "-HUGE_VAL" if x == -np.inf else repr(float(x))

        rows.append(f'    {{{_c_string(var.name)}, \'{ftype}\', \'{var.causality[0]}\', \'{var.variability[0]}\', '
                    f'{1 if var.name in structural else 0}, {repr(start)}, {num(lo)}, {num(hi)}, '
                    f'{_c_string(var.unit or "")}, {_c_string(items)}, {_c_string(why)}}},')
    n = len(INTERFACES[model])
    return ("\n".join(macros) + f"\n#define NV {n}\n\n"
            "typedef struct {\n    const char *name;\n    char type;        /* R(eal), I(nteger), B(oolean) */\n"
            "    char causality;   /* p(arameter), i(nput), o(utput) */\n"
            "    char variability; /* f(ixed), t(unable), c(ontinuous), d(iscrete) */\n"
            "    int structural;   /* fixed to its start value by this build */\n"
            "    double start, min, max;\n    const char *unit, *items, *bound_reason;\n} VarInfo;\n\n"
            f"static const VarInfo VARS[NV] = {{\n" + "\n".join(rows) + "\n};\n")


def _beam_arrays(config: SmartBeamConfig) -> dict[str, np.ndarray]:
    modal = modal_model(config)
    n = modal.w2.shape[0]
    unit = SmartBeamConfig.from_parameters({**config.to_parameters(), "initial_tip_displacement": 1.0})
    eta0 = modal.to_modal(initial_state(modal_model(unit).model))[:n]
    return {"W2": modal.w2, "B_ACT": modal.b[:, 0], "B_TIP": modal.b[:, 1], "C_SENSOR": modal.C[0, n:],
            "C_TIP": modal.C[1, :n], "ETA0": eta0}


def _design_arrays(design: dict) -> dict:  # design: one law's record (its "compensator")
    """A compensator's fused update and its regimes' data (see controller.c)."""
    comp = ObserverCompensator.from_design(design["compensator"])
    r = comp.Phi.shape[0]
    regimes = comp.regimes()
    (A_u, sup_u), (F, sup_s) = regimes["u"], regimes["s"]
    eye = np.eye(r)
    L, G = comp.L[:, 0], comp.Gamma[:, 0]
    return {"r": r, "W": comp.W[: r + 1], "A_u": A_u, "F": F, "K": comp.K[0],
            "XL_u": np.linalg.solve(eye - A_u, L), "XL_s": np.linalg.solve(eye - F, L),
            "XG_s": np.linalg.solve(eye - F, G), "sup_u": sup_u, "sup_s": sup_s,
            "kn": float(np.linalg.norm(comp.K[0]))}


def model_data(model: str, record: dict, guid: str, stamp: str) -> str:
    """The generated ``model_data.h`` of ``model`` for its build record.

    Parameters
    ----------
    model : str
        ``SmartBeam`` or ``AvcController``.
    record : dict
        Its standalone build record: the start values, and for the controller the designs and the direct
        law's stable gains.
    guid : str
        The FMU's GUID.
    stamp : str
        The build's stamp.

    Returns
    -------
    str
        The C header.

    Raises
    ------
    ValueError
        If the beam's start values are no valid configuration, or the designed laws are not the first
        ``control_law`` choices.
    """
    head = (f"/* Generated by smartbeam {__version__} for the build {stamp}: do not edit. */\n"
            "#include <math.h> /* HUGE_VAL */\n\n"
            f"#define MODEL_IDENTIFIER {_c_string(MODEL_IDENTIFIERS[model])}\n"
            f"#define MODEL_GUID {_c_string(guid)}\n#define BUILD_STAMP {_c_string(stamp)}\n\n")
    if model == "SmartBeam":
        params = record["start_values"]
        config = SmartBeamConfig.from_parameters(params)
        arrays = _beam_arrays(config)
        structural = {v.name for v in INTERFACES[model] if v.causality == "parameter"} - set(TUNABLE_BEAM)
        data = f"#define NM {arrays['W2'].shape[0]}\n\n" + "".join(_c_array(k, v) for k, v in arrays.items())
        return head + _var_table(model, params, structural) + "\n" + data
    structural = {v.name for v in INTERFACES[model] if v.structural}
    laws = DESIGNED_LAWS
    designs = [[(_design_arrays(record["designs"][m]["laws"][law]), record["designs"][m]["laws"][law])
                for law in laws] for m in REDUCTION_METHODS]
    rmax = max(d["r"] for row in designs for d, _ in row)
    body: list[str] = [f"#define RMAX {rmax}\n#define NLAWS {len(laws)}\n\n"
            "typedef struct {\n    int r;\n    const double *W, *A_u, *F, *K, *XL_u, *XL_s, *XG_s;\n"
            "    double sup_u, sup_s, kn; /* sup_j ||A^j|| of each regime (< 0: not certifiable) and ||K|| */\n"
            "    int stable;              /* its closed loop with the full plant is stable */\n"
            "    double max_pole;         /* the largest closed-loop pole modulus with the full plant */\n"
            "} Design;\n\n"]
    rows = []
    for i, row in enumerate(designs):
        entries = []
        for j, (d, rec) in enumerate(row):
            tag = f"D{i}{j}"
            for key in ("W", "A_u", "F", "K", "XL_u", "XL_s", "XG_s"):
                body.append(_c_array(f"{tag}_{key}", d[key]))
            sups = [repr(float(s)) if np.isfinite(s) else "-1.0" for s in (d["sup_u"], d["sup_s"])]
            entries.append(f"        {{{d['r']}, {tag}_W, {tag}_A_u, {tag}_F, {tag}_K, {tag}_XL_u, {tag}_XL_s, "
                           f"{tag}_XG_s, {sups[0]}, {sups[1]}, {repr(d['kn'])}, {1 if rec['stable'] else 0}, "
                           f"{repr(float(rec['max_closed_loop_pole']))}}},")
        rows.append("    {\n" + "\n".join(entries) + "\n    },")
    if tuple(laws) != CONTROL_LAWS[:len(laws)]:
        raise ValueError(f"the designed laws {laws} are not the first control_law choices {CONTROL_LAWS}")
    body.append("/* the choices' item names, in the order of their values 1, 2, ... */\n"
                f"static const char *const REDUCTION_METHOD_NAMES[{len(REDUCTION_METHODS)}] = "
                f"{{{', '.join(_c_string(m) for m in REDUCTION_METHODS)}}};\n"
                f"static const char *const CONTROL_LAW_NAMES[{len(CONTROL_LAWS)}] = "
                f"{{{', '.join(_c_string(m) for m in CONTROL_LAWS)}}};\n\n")
    body.append(f"/* [reduction_method - 1][control_law - 1]: {', '.join(REDUCTION_METHODS)} x {', '.join(laws)} */\n"
                f"static const Design DESIGNS[{len(REDUCTION_METHODS)}][NLAWS] = {{\n" + "\n".join(rows) + "\n};\n")
    lo, hi = record["direct_gain_interval"]
    body.append("/* the direct law's stable gains with the full plant (open interval) */\n"
                f"#define DIRECT_GAIN_MIN {'-HUGE_VAL' if lo is None else repr(float(lo))}\n"
                f"#define DIRECT_GAIN_MAX {'HUGE_VAL' if hi is None else repr(float(hi))}\n\n")
    dropped = [", ".join(str(m) for m in record["designs"][m]["dropped_low_modes"]) for m in REDUCTION_METHODS]
    body.append("/* per reduction_method: the modes below the highest kept that its design model drops */\n"
                f"static const char *const DROPPED_LOW_MODES[{len(dropped)}] = "
                f"{{{', '.join(_c_string(d) for d in dropped)}}};\n")
    return head + _var_table(model, record["start_values"], structural) + "\n" + "".join(body)


# --- model description ------------------------------------------------------------------------------

_LOG_CATEGORIES = (("logStatusWarning", "a design that cannot damp every low mode (fmi2OK)"),
                   ("logStatusError", "refused values and calls (fmi2Error)"),
                   ("logStatusDiscard", "steps the model cannot take (fmi2Discard)"))


def model_description(model: str, record: dict, guid: str, description: str) -> bytes:
    """The standalone ``model``'s ``modelDescription.xml`` for its build ``record`` (by the one writer,
    :func:`smartbeam.export.modeldescription.model_description`).

    Parameters
    ----------
    model : str
        ``SmartBeam`` or ``AvcController``.
    record : dict
        Its build record: the start values and the default step (1e-3 s if it has none).
    guid : str
        The FMU's GUID.
    description : str
        The model's description.

    Returns
    -------
    bytes
        The ``modelDescription.xml``.
    """
    cosimulation = {
        "modelIdentifier": MODEL_IDENTIFIERS[model], "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "false",
        "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true", "providesDirectionalDerivative": "false"}
    return write_model_description(model, guid=guid, description=description, cosimulation=cosimulation,
                                   start_values=record["start_values"],
                                   default_step=record.get("default_step", 1e-3),
                                   generation_tool=f"smartbeam {__version__} (standalone C)",
                                   log_categories=_LOG_CATEGORIES, source_files=(C_SOURCES[model],))


# --- build -----------------------------------------------------------------------------------------

def csource_hash() -> str:
    """``csource-<hash>``: which hand-written C the standalone FMUs carry (part of their build records).

    Returns
    -------
    str
        ``csource-`` and 12 hex digits of the hash of ``smartbeam/export/csrc``'s files.
    """

    return f"csource-{sources_digest(p for p in sorted(CSRC.glob('*')) if p.is_file()).hexdigest()[:12]}"


def _fmi_headers() -> Path:
    return Path(fmpy.__file__).parent / "c-code"


def compile_sources(sources: Path, model: str, out: Path, cc: str | list[str] | None = None,
                    extra: list[str] | None = None) -> Path:
    """Compile an FMU's ``sources`` folder into the shared library ``out`` (raises on any compiler error).

    Parameters
    ----------
    sources : Path
        The FMU's ``sources`` folder: the C of ``model``, ``model_data.h`` and the FMI headers.
    model : str
        ``SmartBeam`` or ``AvcController``.
    out : Path
        The library to write (its folder is created; a ``.dll`` is compiled without ``-fPIC`` and
        ``-fvisibility=hidden``).
    cc : str or list of str, optional
        The compiler: a program, or a command's words (None: :func:`find_compiler`).
    extra : list of str, optional
        More compiler arguments, after the flags of :func:`compile_flags`.

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    RuntimeError
        If no C compiler is found, or compiling fails (with the command and the compiler's messages).
    """
    cmd0 = [cc] if isinstance(cc, str) else (cc or find_compiler())
    if not cmd0:
        raise RuntimeError("no C compiler found (set CC, or install cc/gcc/clang) to build the standalone FMUs")
    out.parent.mkdir(parents=True, exist_ok=True)
    flags = _FLAGS if out.suffix != ".dll" else [f for f in _FLAGS if f not in ("-fPIC", "-fvisibility=hidden")]
    cmd = [*cmd0, *flags, *(extra or []), f"-I{sources}", str(sources / C_SOURCES[model]), "-o", str(out), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling {model}'s standalone FMU failed:\n{' '.join(cmd)}\n{proc.stderr}")
    return out


def build_standalone(out_dir: str | Path, records: dict, check: bool = True, verbose: bool = True,
                     cc: str | list[str] | None = None) -> dict[str, Path]:
    """Write ``out_dir/standalone/SmartBeam.fmu`` and ``AvcController.fmu`` for the build ``records``.

    ``records``: the build records of the Python FMUs (:func:`~smartbeam.export.pythonfmus.build_records`); each
    standalone FMU carries its own (with ``"kind": "standalone"``, the C sources' hash and a stamp
    of its own) in ``resources/build.json``. A win64 library is added when the MinGW cross
    compiler ``x86_64-w64-mingw32-gcc`` is installed.

    Parameters
    ----------
    out_dir : str or Path
        The build folder: the FMUs go in its subfolder :data:`STANDALONE_DIR`.
    records : dict
        The Python FMUs' build records, by model name.
    check : bool
        Validate each FMU with FMPy.
    verbose : bool
        Print the progress and the files built.
    cc : str or list of str, optional
        The C compiler (see :func:`compile_sources`; None: :func:`find_compiler`).

    Returns
    -------
    dict of str to Path
        ``{"SmartBeam": ..., "AvcController": ...}``: the FMUs.

    Raises
    ------
    RuntimeError
        If no C compiler is found, compiling fails, or validation reports a problem (``check``).
    """

    out = Path(out_dir) / STANDALONE_DIR
    out.mkdir(parents=True, exist_ok=True)
    descriptions = {"SmartBeam": "Smart flexible cantilever beam with piezoelectric sensor/actuator pair "
                                 "(modal model exported as C)",
                    "AvcController": "Vibration controller of the smart beam: pole placement with an observer, LQG, "
                                     "PPF or direct feedback (discrete time, saturated; exported as C)"}
    built = {}

    for model in ("SmartBeam", "AvcController"):
        rec = {k: v for k, v in records[model].items() if k != "stamp"}
        rec.update(kind="standalone", csource=csource_hash(), python_stamp=records[model]["stamp"],
                   model_identifier=MODEL_IDENTIFIERS[model])
        rec["stamp"] = stamp = record_stamp(rec)
        guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"smartbeam:{model}:{stamp}")) + "}"
        with tempfile.TemporaryDirectory(prefix="smartbeam_c_") as tmp:
            root = Path(tmp)
            src = root / "sources"
            src.mkdir()
            for name in ("smartbeam_fmu.h", C_SOURCES[model]):
                shutil.copy2(CSRC / name, src / name)
            for name in _FMI_HEADERS:
                shutil.copy2(_fmi_headers() / name, src / name)
            (src / "model_data.h").write_text(model_data(model, rec, guid, stamp))
            (root / "modelDescription.xml").write_bytes(model_description(model, rec, guid, descriptions[model]))
            (root / "resources").mkdir()
            (root / "resources" / "build.json").write_text(json.dumps(rec, indent=1))
            plat, suffix = platform_binary()
            if verbose:
                print(f"compiling standalone {model}.fmu ...", flush=True)
            compile_sources(src, model, root / "binaries" / plat / (MODEL_IDENTIFIERS[model] + suffix), cc)
            mingw = shutil.which("x86_64-w64-mingw32-gcc")
            if mingw and plat != "win64":
                compile_sources(src, model, root / "binaries" / "win64" / (MODEL_IDENTIFIERS[model] + ".dll"),
                                mingw)
            fmu = out / f"{model}.fmu"
            tmp_fmu = root / f"{model}.fmu"  # written whole, then moved into place
            with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as z:
                for p in sorted(root.rglob("*")):
                    if p.is_file() and p != tmp_fmu:
                        z.write(p, p.relative_to(root).as_posix())
            shutil.move(str(tmp_fmu), str(fmu))
        if check:
            require_valid(fmu, "standalone ")
        built[model] = fmu
    if verbose:
        for fmu in built.values():
            print(f"  {fmu}  (validated: no problems)" if check else f"  {fmu}")
    return built
