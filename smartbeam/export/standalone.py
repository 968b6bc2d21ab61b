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
from smartbeam.export import compilecache
from smartbeam.export.modeldescription import build_description_fmi3
from smartbeam.export.modeldescription import model_description as write_model_description
from smartbeam.export.modeldescription import model_description_fmi3 as write_model_description_fmi3
from smartbeam.export.modeldescription import start_value
from smartbeam.export.records import record_stamp, require_valid, sources_digest
from smartbeam.runtime.config import CONTROL_LAWS, REDUCTION_METHODS, SmartBeamConfig
from smartbeam.runtime.interface import PAIR_NAME, interface, per_pair_names
from smartbeam.runtime.laws import ObserverCompensator
from smartbeam.runtime.model import initial_state, modal_model
from smartbeam.runtime.plant import DiscretePlant

__all__ = ["build_standalone", "model_data", "STANDALONE_DIR", "MODELS", "MODEL_IDENTIFIERS", "TUNABLE_BEAM",
           "compile_flags", "find_compiler", "C_SOURCES", "platform_binary", "hand_written_sources",
           "state_variables", "state_nominals", "compile_sources", "csource_hash", "fmi_header",
           "C_SOURCES_FMI3", "FMI3_DIR", "platform_binary_fmi3", "model_description_fmi3_of"]

#: Subfolder of the build folder that holds the standalone FMUs.
STANDALONE_DIR = "standalone"
MODELS = ("SmartBeam", "AvcController", "TipForce", "Support", "BaseExcitation")
MODEL_IDENTIFIERS = {"SmartBeam": "SmartBeam_standalone", "AvcController": "AvcController_standalone",
                     "TipForce": "TipForce_standalone", "Support": "Support_standalone",
                     "BaseExcitation": "BaseExcitation_standalone"}
#: Beam parameters the standalone beam honours (the others are the build's).
TUNABLE_BEAM = ("rayleigh_alpha", "rayleigh_beta", "initial_tip_displacement")
CSRC = Path(__file__).resolve().parent / "csrc"
_MODEL_FILES = {"SmartBeam": "beam", "AvcController": "controller", "TipForce": "source", "Support": "support",
                "BaseExcitation": "source"}
#: The signal sources' outputs (source.c's VR_OUTPUT).
_SOURCE_OUTPUTS = {"TipForce": "tip_force", "BaseExcitation": "base_acceleration"}
#: The models that step damped oscillators (oscillator.c, oscillator.h).
_OSCILLATORS = ("SmartBeam", "Support")
#: The C translation units of each model's FMU, as its model description lists them: the FMI 2.0 layer,
#: the shared core, the model file (with the oscillator's, for the beam and the support) and the generated
#: tables (``model_data.c``).
C_SOURCES = {model: ("fmi2.c", "core.c", f"{stem}.c", *(("oscillator.c",) if model in _OSCILLATORS else ()),
                     "model_data.c") for model, stem in _MODEL_FILES.items()}
#: The same for the FMI 3.0 variants (listed in their ``sources/buildDescription.xml``).
C_SOURCES_FMI3 = {model: ("fmi3.c", *units[1:]) for model, units in C_SOURCES.items()}
#: Subfolder of :data:`STANDALONE_DIR` that holds the FMI 3.0 variants.
FMI3_DIR = "fmi3"
#: The hand-written headers every FMU carries (with its model's own ``<model>.h`` and the generated
#: ``model_data.h``).
_C_HEADERS = ("smartbeam_types.h", "model.h")
_FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
_FMI3_HEADERS = ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")
#: Flags of the build (and of an importer's build from the sources): C99, warnings on, optimised,
#: only the fmi2 functions exported.
_FLAGS = ["-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra", "-pedantic"]


def hand_written_sources(model: str, fmi_version: str = "2.0") -> list[str]:
    """The hand-written C files of ``model``'s FMU (its ``sources/`` adds the generated ``model_data.*``
    and the FMI headers).

    Parameters
    ----------
    model : str
        ``SmartBeam``, ``AvcController`` or ``TipForce``.
    fmi_version : str
        ``2.0`` or ``3.0``: which FMI layer.

    Returns
    -------
    list of str
        File names in ``smartbeam/export/csrc``.
    """
    stem = _MODEL_FILES[model]
    layer = "fmi3.c" if fmi_version == "3.0" else "fmi2.c"
    osc = ["oscillator.h", "oscillator.c"] if model in _OSCILLATORS else []
    return [*_C_HEADERS, f"{stem}.h", layer, "core.c", f"{stem}.c", *osc]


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


def platform_binary_fmi3() -> tuple[str, str]:
    """``(platform folder, library suffix)`` of this machine in FMI 3.0 terms (``<arch>-<sys>``).

    Returns
    -------
    folder : str
        E.g. ``x86_64-linux``, ``aarch64-darwin``, ``x86_64-windows``.
    suffix : str
        ``.so``, ``.dylib`` or ``.dll``.
    """
    system, machine = platform.system(), platform.machine().lower()
    arch = {"amd64": "x86_64", "x86_64": "x86_64", "arm64": "aarch64", "aarch64": "aarch64",
            "i386": "x86", "i686": "x86", "x86": "x86"}.get(machine, machine)
    sys_name = {"Linux": "linux", "Darwin": "darwin", "Windows": "windows"}.get(system, system.lower())
    return f"{arch}-{sys_name}", {"darwin": ".dylib", "windows": ".dll"}.get(sys_name, ".so")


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




def _me_states(model: str, nm: int) -> list[tuple[str, str]]:
    """Model Exchange's continuous states of ``model`` (``(name, description)``; the beam's and the support's),
    in the order of the C state vector: the displacements, then the velocities."""
    if model == "Support":
        return [("z", "displacement z of the support from the ground (m)"),
                ("z_velocity", "velocity dz/dt of the support relative to the ground (m/s)")]
    if model != "SmartBeam":
        return []
    unit = "mass-normalised mode shapes: m kg^0.5"
    return ([(f"modal_displacement[{i}]", f"modal coordinate eta of mode {i} ({unit})") for i in range(1, nm + 1)]
            + [(f"modal_velocity[{i}]", f"modal velocity d(eta)/dt of mode {i} ({unit}/s)")
               for i in range(1, nm + 1)])


def state_variables(model: str, record: dict) -> list[dict]:
    """The local variables the standalone ``model`` adds for Model Exchange: its continuous states and
    their derivatives, after the interface's variables (value references go on from there).

    Parameters
    ----------
    model : str
        ``SmartBeam``, ``AvcController`` or ``TipForce``.
    record : dict
        Its build record (the beam's start values fix the number of modes).

    Returns
    -------
    list of dict
        ``name``, ``description``, ``derivative_of`` (the state's name, for a derivative) and ``depends_on``
        (the names a derivative depends on, as the model structure lists them).
    """
    if model not in ("SmartBeam", "Support"):
        return []
    loads: tuple[str, ...] = ("drive_force", "beam_force", "ground_acceleration")
    nm = 1
    if model == "SmartBeam":
        nm = int(modal_model(SmartBeamConfig.from_parameters(record["start_values"])).w2.shape[0])
        loads = (*per_pair_names("actuator_voltage", record.get("n_pairs", 1)), "tip_force", "base_acceleration")
    states = _me_states(model, nm)
    out: list[dict] = [{"name": n, "description": d, "derivative_of": None, "depends_on": ()} for n, d in states]
    for i, (name, _) in enumerate(states):
        if i < nm:  # d(eta_i)/dt = eta'_i
            deps: tuple[str, ...] = (states[nm + i][0],)
        else:  # the equation of motion: both of the mode's states and the three loads
            deps = (states[i - nm][0], name, *loads)
        out.append({"name": f"der({name})", "description": f"derivative of {name}", "derivative_of": name,
                    "depends_on": deps})
    return out


def _c_num(x: float) -> str:
    return "HUGE_VAL" if x == np.inf else "-HUGE_VAL" if x == -np.inf else repr(float(x))


def _var_table(model: str, start_values: dict, structural: set[str], locals_: list[dict],
               n_pairs: int = 1) -> tuple[str, str]:
    """The VR_ macros (for model_data.h) and the VARS table (for model_data.c) of ``model``: the interface's
    variables (value reference = position in the interface), then Model Exchange's local states and
    derivatives. A variable of one per pair (``name[k]``, contiguous) has one macro, ``VR_name``, its first
    pair's: pair ``k`` is at ``VR_name + k - 1``."""
    rows, macros = [], []
    spec = interface(model, n_pairs)
    for vr, var in enumerate(spec):
        pair = PAIR_NAME.match(var.name)
        if pair is None:
            macros.append(f"#define VR_{var.name} {vr}")
        elif pair.group(2) == "1":
            macros.append(f"#define VR_{pair.group(1)} {vr} /* pair k: VR_{pair.group(1)} + k - 1 */")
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
        rows.append(f'    {{{_c_string(var.name)}, \'{ftype}\', \'{var.causality[0]}\', \'{var.variability[0]}\', '
                    f'{1 if var.name in structural else 0}, {repr(start)}, {_c_num(lo)}, {_c_num(hi)}, '
                    f'{_c_string(var.unit or "")}, {_c_string(items)}, {_c_string(why)}}},')
    n_iface = len(spec)
    for local in locals_:
        rows.append(f'    {{{_c_string(local["name"])}, \'R\', \'l\', \'c\', 0, 0.0, -HUGE_VAL, HUGE_VAL, '
                    '"", "", ""},')
    n_states = sum(1 for v in locals_ if v["derivative_of"] is None)
    macros.append(f"#define VR_STATES {n_iface} /* Model Exchange: the states' values, then their derivatives */")
    macros.append(f"#define VR_DERIVATIVES {n_iface + n_states}")
    n = n_iface + len(locals_)
    return ("\n".join(macros) + f"\n#define NV {n}\n",
            "const VarInfo VARS[NV] = {\n" + "\n".join(rows) + "\n};\n")


def _beam_arrays(config: SmartBeamConfig) -> dict[str, np.ndarray]:
    """The beam's tables; with ``p`` pairs B_ACT and C_SENSOR hold one row of NM per pair (pair-major), and
    D_CLAMP's two rows ``p + 2`` columns (the commands, the tip force, the base acceleration)."""
    modal = modal_model(config)
    n = modal.w2.shape[0]
    p = modal.n_channels
    unit = SmartBeamConfig.from_parameters({**config.to_parameters(), "initial_tip_displacement": 1.0})
    eta0 = modal.to_modal(initial_state(modal_model(unit).model))[:n]
    return {"W2": modal.w2, "B_ACT": modal.b[:, :p].T, "B_TIP": modal.b[:, p], "B_BASE": modal.b[:, p + 1],
            "C_SENSOR": modal.C[:p, n:], "C_TIP": modal.C[p, :n], "L_FORCE": modal.l_force,
            "L_MOMENT": modal.l_moment, "D_CLAMP": modal.D_clamp.ravel(), "ETA0": eta0,
            "NOMINAL": state_nominals(modal.w2, modal.b, eta0, p)}


def state_nominals(w2: np.ndarray, b: np.ndarray, eta0: np.ndarray, n_pairs: int = 1) -> np.ndarray:
    """Model Exchange's nominal values of the beam's modal states ``[eta; eta']``.

    A mode's displacement scale is the largest of its static responses to 1 % of the reference
    experiment's release (0.1 mm at the tip), to 10 mV of actuator voltage and to 10 mN of tip force
    (``|b| / omega^2``); its velocity scale is ``omega`` times that. Solvers scale their absolute tolerance
    by these (FMPy's CVode: ``rtol * nominal``): every mode keeps the solver's relative accuracy down to
    the small amplitudes settling is judged at (the 2 % band of a 1 cm release), not only at the release.
    With the full 1 cm as nominal CVode at ``rtol = 1e-10`` stays 3.6e-7 of range from the exact
    solution over the 10 s release, with 1 % of it 1.2e-8 (measured; the global error of a long
    oscillating run is far above the local tolerance).

    Parameters
    ----------
    w2 : ndarray
        ``omega_i^2`` of the modes [1/s²].
    b : ndarray
        The modal loads per volt and per newton (columns: the actuators, the tip force).
    eta0 : ndarray
        The modal initial shape per metre of tip displacement.
    n_pairs : int
        The number of actuators (the largest of their loads counts).

    Returns
    -------
    ndarray
        ``2 n`` positive nominal values.
    """
    act = np.abs(b[:, :n_pairs]).max(axis=1)
    disp = np.maximum.reduce([np.abs(eta0) * 1e-4, act * 1e-2 / w2, np.abs(b[:, n_pairs]) * 1e-2 / w2])
    disp = np.where(disp > 0.0, disp, 1.0)
    return np.concatenate([disp, disp * np.sqrt(w2)])


def _no_design(p: int) -> dict:
    """The arrays of a law that could not be designed (never run: stable 0, max_pole -1 says why)."""
    z = np.zeros(1)
    out = {"r": 1, "W": np.zeros((1 + p, 1 + 2 * p)), "A_u": z, "F": z, "K": np.zeros(p), "XL_u": z, "XL_s": z,
           "XG_s": z, "sup_u": -1.0, "sup_s": -1.0, "kn": 0.0}
    if p > 1:
        out.update(A_m=np.zeros(2 ** p), XL_m=np.zeros(2 ** p * p), XG_m=np.zeros(2 ** p * p),
                   sup_m=-np.ones(2 ** p), kn_m=np.zeros(p))
    return out


def _design_arrays(design: dict, n_pairs: int = 1) -> dict:  # design: one law's record (its "compensator")
    """A compensator's fused update and its regimes' data (see controller.c).

    With ``p > 1`` pairs also, per set of unsaturated channels (bit ``k`` of the mask: channel ``k`` free;
    ``2^p`` masks), the regime's ``A = F − Γ_U K_U``, ``(I − A)⁻¹ L`` and ``(I − A)⁻¹ Γ`` (``r × p`` each),
    ``sup_j ‖Aʲ‖`` (``-1``: not certifiable) and each row's ``‖K_k‖``: the data of the ``3^p``-regime jump of
    :meth:`~smartbeam.runtime.laws.ObserverCompensator.run`."""
    if design.get("compensator") is None:
        return _no_design(n_pairs)
    comp = ObserverCompensator.from_design(design["compensator"])
    r = comp.Phi.shape[0]
    p = comp.n_channels
    eye = np.eye(r)
    if p > 1:
        A_m, XL_m, XG_m, sup_m = [], [], [], []
        for mask in range(2 ** p):
            A, sup = comp.regime([bool(mask >> k & 1) for k in range(p)])  # the runtime's own regime
            A_m.append(A)
            sup_m.append(sup if np.isfinite(sup) else -1.0)
            if np.isfinite(sup):
                XL_m.append(np.linalg.solve(eye - A, comp.L))
                XG_m.append(np.linalg.solve(eye - A, comp.Gamma))
            else:  # (no certificate: never used)
                XL_m.append(np.zeros((r, p)))
                XG_m.append(np.zeros((r, p)))
        zero = np.zeros(1)
        return {"r": r, "W": comp.W[: r + p], "A_u": zero, "F": zero, "K": comp.K, "XL_u": zero, "XL_s": zero,
                "XG_s": zero, "sup_u": -1.0, "sup_s": -1.0, "kn": 0.0, "A_m": np.array(A_m),
                "XL_m": np.array(XL_m), "XG_m": np.array(XG_m), "sup_m": np.array(sup_m),
                "kn_m": np.linalg.norm(comp.K, axis=1)}
    regimes = comp.regimes()
    (A_u, sup_u), (F, sup_s) = regimes["u"], regimes["s"]
    L, G = comp.L[:, 0], comp.Gamma[:, 0]
    return {"r": r, "W": comp.W[: r + 1], "A_u": A_u, "F": F, "K": comp.K[0],
            "XL_u": np.linalg.solve(eye - A_u, L), "XL_s": np.linalg.solve(eye - F, L),
            "XG_s": np.linalg.solve(eye - F, G), "sup_u": sup_u, "sup_s": sup_s,
            "kn": float(np.linalg.norm(comp.K[0]))}


def _direct_loop_arrays(record: dict) -> dict[str, np.ndarray]:
    """The sampled full plant the controller of several pairs checks a direct-gain vector against (controller.c,
    ``direct_loop_stable``): per mode the exact ZOH's 2×2 block at the sample period (PHI11, PHI12, PHI21, PHI22),
    each actuator's held-load response (GAM_D, GAM_V: displacement and velocity rows, one row of NM per pair) and
    each sensor's velocity row (CS)."""
    config = SmartBeamConfig.from_parameters(record["beam_parameters"])
    plant = DiscretePlant(modal_model(config))
    Phi, Gam = plant.discretisation(record["start_values"]["sample_period"])
    n = plant.n_states // 2
    p = plant.modal.n_channels
    i = np.arange(n)
    return {"PHI11": Phi[i, i], "PHI12": Phi[i, n + i], "PHI21": Phi[n + i, i], "PHI22": Phi[n + i, n + i],
            "GAM_D": Gam[:n, :p].T, "GAM_V": Gam[n:, :p].T, "CS": plant.C[:p, n:]}


def model_data(model: str, record: dict, guid: str, stamp: str) -> dict[str, str]:
    """The generated ``model_data.h`` (sizes, identifiers, value references) and ``model_data.c`` (the
    tables) of ``model`` for its build record: numbers only, the types are the hand-written headers'.

    Parameters
    ----------
    model : str
        ``SmartBeam``, ``AvcController`` or ``TipForce``.
    record : dict
        Its standalone build record: the start values, and for the controller the designs and the direct
        law's stable gains.
    guid : str
        The FMU's GUID.
    stamp : str
        The build's stamp.

    Returns
    -------
    dict of str to str
        ``{"model_data.h": ..., "model_data.c": ...}``.

    Raises
    ------
    ValueError
        If the beam's start values are no valid configuration, or the designed laws are not the first
        ``control_law`` choices.
    """
    note = f"/* Generated by smartbeam {__version__} for the build {stamp}: do not edit. */\n"
    head = (note + "#ifndef SMARTBEAM_MODEL_DATA_H\n#define SMARTBEAM_MODEL_DATA_H\n\n"
            f"#define MODEL_IDENTIFIER {_c_string(MODEL_IDENTIFIERS[model])}\n"
            f"#define MODEL_GUID {_c_string(guid)}\n#define BUILD_STAMP {_c_string(stamp)}\n"
            f'#ifndef MODEL_HEADER /* the model file\'s header (a benchmark\'s null model brings its own) */\n'
            f'#define MODEL_HEADER "{_MODEL_FILES[model]}.h"\n#endif\n\n')
    body = note + '#include <math.h> /* HUGE_VAL */\n\n#include "model.h"\n\n'
    params = record["start_values"]
    locals_ = state_variables(model, record)
    n_pairs = record.get("n_pairs", 1)
    spec = interface(model, n_pairs)
    if model == "SmartBeam":
        structural = {v.name for v in spec if v.causality == "parameter"} - set(TUNABLE_BEAM)
    else:
        structural = {v.name for v in spec if v.structural}
    macros, table = _var_table(model, params, structural, locals_, n_pairs)
    if model in ("SmartBeam", "AvcController"):
        head += f"#define NP {n_pairs} /* sensor/actuator pairs (structural) */\n"
    if n_pairs > 1 and model in ("SmartBeam", "AvcController"):  # FMI 3.0's arrays (fmi3.c)
        sizes_ = [0 if (m := PAIR_NAME.match(v.name)) and m.group(2) != "1" else n_pairs if m else 1 for v in spec]
        sizes_ += [1] * len(locals_)
        head += "#define HAS_ARRAYS 1 /* VAR_SIZE: the scalars of the variable that starts at each index */\n"
        table += ("const int VAR_SIZE[NV] = {" + ", ".join(map(str, sizes_)) + "};\n")
    if model == "SmartBeam":
        arrays = _beam_arrays(SmartBeamConfig.from_parameters(params))
        sizes = f"#define NM {arrays['W2'].shape[0]}\n"
        data = "".join(_c_array(k, v).replace("static const", "const", 1) for k, v in arrays.items())
        return {"model_data.h": head + sizes + macros + "\n#endif\n", "model_data.c": body + table + "\n" + data}
    if model in _SOURCE_OUTPUTS:
        out = f"#define VR_OUTPUT VR_{_SOURCE_OUTPUTS[model]}\n"
        return {"model_data.h": head + macros + out + "\n#endif\n", "model_data.c": body + table}
    if model == "Support":
        return {"model_data.h": head + macros + "\n#endif\n", "model_data.c": body + table}
    laws = DESIGNED_LAWS
    if tuple(laws) != tuple(c for c in CONTROL_LAWS if c != "direct"):
        raise ValueError(f"the designed laws {laws} are not the control_law choices {CONTROL_LAWS} but direct, "
                         "in their order")
    designs = [[(_design_arrays(record["designs"][m]["laws"][law], n_pairs), record["designs"][m]["laws"][law])
                for law in laws] for m in REDUCTION_METHODS]
    rmax = max(d["r"] for row in designs for d, _ in row)
    lo, hi = record.get("direct_gain_interval") or [None, None]  # (several pairs: direct_loop_stable instead)
    sizes = (f"#define RMAX {rmax}\n#define NLAWS {len(laws)} /* the designed laws: every control_law but direct */\n"
             f"#define LAW_DIRECT {CONTROL_LAWS.index('direct') + 1} /* control_law's value of direct feedback */\n"
             f"#define NMETHODS {len(REDUCTION_METHODS)}\n#define NCHOICES {len(CONTROL_LAWS)}\n"
             "/* the direct law's stable gains with the full plant (open interval; one pair) */\n"
             f"#define DIRECT_GAIN_MIN {'-HUGE_VAL' if lo is None else repr(float(lo))}\n"
             f"#define DIRECT_GAIN_MAX {'HUGE_VAL' if hi is None else repr(float(hi))}\n")
    parts: list[str] = [table, "\n"]
    if n_pairs > 1:
        loop = _direct_loop_arrays(record)
        sizes += f"#define NM {loop['PHI11'].shape[0]} /* the full plant's modes (the direct law's check) */\n"
        parts += [_c_array(k, v).replace("static const", "const", 1) for k, v in loop.items()]
    mimo_keys = ("A_m", "XL_m", "XG_m", "sup_m", "kn_m")
    rows = []
    for i, row in enumerate(designs):
        entries = []
        for j, (d, rec) in enumerate(row):
            tag = f"D{i}{j}"
            for key in ("W", "A_u", "F", "K", "XL_u", "XL_s", "XG_s", *(mimo_keys if n_pairs > 1 else ())):
                parts.append(_c_array(f"{tag}_{key}", d[key]))
            sups = [repr(float(x)) if np.isfinite(x) else "-1.0" for x in (d["sup_u"], d["sup_s"])]
            mimo = (", " + ", ".join(f"{tag}_{key}" for key in mimo_keys)) if n_pairs > 1 else ""
            entries.append(f"        {{{d['r']}, {tag}_W, {tag}_A_u, {tag}_F, {tag}_K, {tag}_XL_u, {tag}_XL_s, "
                           f"{tag}_XG_s, {sups[0]}, {sups[1]}, {repr(d['kn'])}, {1 if rec['stable'] else 0}, "
                           f"{repr(float(rec['max_closed_loop_pole'] if rec.get('compensator') else -1.0))}"
                           f"{mimo}}},")
        rows.append("    {\n" + "\n".join(entries) + "\n    },")
    parts.append(f"const char *const REDUCTION_METHOD_NAMES[NMETHODS] = "
                 f"{{{', '.join(_c_string(m) for m in REDUCTION_METHODS)}}};\n"
                 "const char *const CONTROL_LAW_NAMES[NCHOICES] = "
                 f"{{{', '.join(_c_string(m) for m in CONTROL_LAWS)}}};\n\n")
    parts.append(f"/* {', '.join(REDUCTION_METHODS)} x {', '.join(laws)} */\n"
                 "const Design DESIGNS[NMETHODS][NLAWS] = {\n" + "\n".join(rows) + "\n};\n")
    dropped = [", ".join(str(m) for m in record["designs"][m]["dropped_low_modes"]) for m in REDUCTION_METHODS]
    parts.append(f"const char *const DROPPED_LOW_MODES[NMETHODS] = {{{', '.join(_c_string(d) for d in dropped)}}};\n")
    return {"model_data.h": head + sizes + macros + "\n#endif\n", "model_data.c": body + "".join(parts)}


# --- model description ------------------------------------------------------------------------------

_LOG_CATEGORIES = (("logStatusWarning", "a design that cannot damp every low mode (fmi2OK)"),
                   ("logStatusError", "refused values and calls (fmi2Error)"),
                   ("logStatusDiscard", "steps, events and derivatives the model cannot take (fmi2Discard)"))

#: The models whose FMUs provide directional derivatives (the beam: a linear model's constant Jacobian).
_JACOBIAN = ("SmartBeam",)
#: The capability flags both interfaces share.
_CAPABILITIES = {"needsExecutionTool": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
                 "canNotUseMemoryManagementFunctions": "false", "canGetAndSetFMUstate": "true",
                 "canSerializeFMUstate": "true", "providesDirectionalDerivative": "false"}


def model_description(model: str, record: dict, guid: str, description: str) -> bytes:
    """The standalone ``model``'s ``modelDescription.xml`` for its build ``record`` (by the one writer,
    :func:`smartbeam.export.modeldescription.model_description`): Co-Simulation and Model Exchange in one
    FMU, one binary for both.

    Parameters
    ----------
    model : str
        ``SmartBeam``, ``AvcController`` or ``TipForce``.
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
    ident = {"modelIdentifier": MODEL_IDENTIFIERS[model], **_CAPABILITIES,
             "providesDirectionalDerivative": "true" if model in _JACOBIAN else "false"}
    cosimulation = {**ident, "canHandleVariableCommunicationStepSize": "true",
                    "canInterpolateInputs": "false", "maxOutputDerivativeOrder": "0",
                    "canRunAsynchronuously": "false"}
    model_exchange = {**ident, "completedIntegratorStepNotNeeded": "true"}
    return write_model_description(model, guid=guid, description=description, cosimulation=cosimulation,
                                   model_exchange=model_exchange, start_values=record["start_values"],
                                   default_step=record.get("default_step", 1e-3),
                                   generation_tool=f"smartbeam {__version__} (standalone C)",
                                   log_categories=_LOG_CATEGORIES, source_files=C_SOURCES[model],
                                   local_variables=state_variables(model, record),
                                   n_pairs=record.get("n_pairs", 1))


def model_description_fmi3_of(model: str, record: dict, token: str, description: str) -> bytes:
    """The FMI 3.0 variant's ``modelDescription.xml``: the same capabilities as the FMI 2.0 one, in FMI 3.0's
    attribute names (by :func:`~smartbeam.export.modeldescription.model_description_fmi3`).

    Parameters
    ----------
    model : str
        ``SmartBeam``, ``AvcController`` or ``TipForce``.
    record : dict
        Its build record.
    token : str
        The instantiation token.
    description : str
        The model's description.

    Returns
    -------
    bytes
        The ``modelDescription.xml``.
    """
    n_pairs = record.get("n_pairs", 1)
    common = {"modelIdentifier": MODEL_IDENTIFIERS[model], "needsExecutionTool": "false",
              "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "true",
              "canSerializeFMUState": "true",  # (arrays' directional derivatives: not yet)
              "providesDirectionalDerivatives": "true" if model in _JACOBIAN and n_pairs == 1 else "false",
              "providesAdjointDerivatives": "false", "providesPerElementDependencies": "false"}
    cosimulation = {**common, "canHandleVariableCommunicationStepSize": "true", "maxOutputDerivativeOrder": "0",
                    "providesIntermediateUpdate": "false", "mightReturnEarlyFromDoStep": "false",
                    "canReturnEarlyAfterIntermediateUpdate": "false", "hasEventMode": "false",
                    "providesEvaluateDiscreteStates": "false"}
    model_exchange = {**common, "needsCompletedIntegratorStep": "false", "providesEvaluateDiscreteStates": "false"}
    return write_model_description_fmi3(model, token=token, description=description, cosimulation=cosimulation,
                                        model_exchange=model_exchange, start_values=record["start_values"],
                                        default_step=record.get("default_step", 1e-3),
                                        generation_tool=f"smartbeam {__version__} (standalone C)",
                                        log_categories=_LOG_CATEGORIES, local_variables=state_variables(model, record),
                                        n_pairs=n_pairs)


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


#: FMPy's copy of fmi2Functions.h ignores FMI2_FUNCTION_PREFIX ("changed to add no prefix"); the FMUs
#: ship the standard's definition, so that an importer can compile several FMUs into one binary.
_NO_PREFIX = "#define fmi2FullName(name) name\n"
_STANDARD_PREFIX = ("#ifdef FMI2_FUNCTION_PREFIX\n#define fmi2Paste(a,b)     a ## b\n"
                    "#define fmi2PasteB(a,b)    fmi2Paste(a,b)\n"
                    "#define fmi2FullName(name) fmi2PasteB(FMI2_FUNCTION_PREFIX, name)\n"
                    "#else\n#define fmi2FullName(name) name\n#endif\n")


def fmi_header(name: str) -> bytes:
    """The FMI 2.0 header ``name`` as the standalone FMUs ship it: FMPy's copy, with the standard's
    ``FMI2_FUNCTION_PREFIX`` rule in ``fmi2Functions.h``.

    Parameters
    ----------
    name : str
        ``fmi2Functions.h``, ``fmi2FunctionTypes.h`` or ``fmi2TypesPlatform.h``.

    Returns
    -------
    bytes
        The header's text.

    Raises
    ------
    RuntimeError
        If FMPy's ``fmi2Functions.h`` defines ``fmi2FullName`` neither way.
    """
    text = (_fmi_headers() / name).read_text()
    if name == "fmi2Functions.h" and "FMI2_FUNCTION_PREFIX, name" not in text:
        if text.count(_NO_PREFIX) != 1:
            raise RuntimeError(f"{_fmi_headers() / name}: no fmi2FullName definition to restore the prefix rule in")
        text = text.replace(_NO_PREFIX, _STANDARD_PREFIX)
    return text.encode()


def compile_sources(sources: Path, model: str, out: Path, cc: str | list[str] | None = None,
                    extra: list[str] | None = None, fmi_version: str = "2.0") -> Path:
    """Compile an FMU's ``sources`` folder into the shared library ``out`` (raises on any compiler error).

    Parameters
    ----------
    sources : Path
        The FMU's ``sources`` folder: the C of ``model`` (:data:`C_SOURCES` and the headers), the generated
        ``model_data.*`` and the FMI headers.
    model : str
        ``SmartBeam``, ``AvcController`` or ``TipForce``.
    out : Path
        The library to write (its folder is created; a ``.dll`` is compiled without ``-fPIC`` and
        ``-fvisibility=hidden``).
    cc : str or list of str, optional
        The compiler: a program, or a command's words (None: :func:`find_compiler`).
    extra : list of str, optional
        More compiler arguments, after the flags of :func:`compile_flags`.
    fmi_version : str
        ``2.0`` (:data:`C_SOURCES`) or ``3.0`` (:data:`C_SOURCES_FMI3`).

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    RuntimeError
        If no C compiler is found, or compiling fails (with the command and the compiler's messages).
    """
    return _compile_all([_compile_command(sources, model, out, cc, extra, fmi_version)], model, sources)[0]


def _compile_command(sources: Path, model: str, out: Path, cc: str | list[str] | None, extra: list[str] | None,
                     fmi_version: str) -> list[str]:
    cmd0 = [cc] if isinstance(cc, str) else (cc or find_compiler())
    if not cmd0:
        raise RuntimeError("no C compiler found (set CC, or install cc/gcc/clang) to build the standalone FMUs")
    out.parent.mkdir(parents=True, exist_ok=True)
    flags = _FLAGS if out.suffix != ".dll" else [f for f in _FLAGS if f not in ("-fPIC", "-fvisibility=hidden")]
    units = (C_SOURCES_FMI3 if fmi_version == "3.0" else C_SOURCES)[model]
    return [*cmd0, *flags, *(extra or []), f"-I{sources}", *(str(sources / f) for f in units), "-o", str(out), "-lm"]


def _compile_all(commands: list[list[str]], model: str, sources: Path) -> list[Path]:
    """Run the compiler commands of the files in ``sources`` side by side (one per platform); their outputs,
    or RuntimeError with the first failing command and its messages. With a compile cache
    (:mod:`.compilecache`) a library compiled before from the same inputs is copied instead."""
    outs = [Path(cmd[cmd.index("-o") + 1]) for cmd in commands]
    cache = compilecache.cache_folder()
    keys = [compilecache.compile_key(cmd, sources, out) if cache else None for cmd, out in zip(commands, outs)]
    todo = [(cmd, out, key) for cmd, out, key in zip(commands, outs, keys)
            if not (cache and key and compilecache.fetch(cache, key, out))]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for cmd, _, _ in todo]
    results = [(cmd, out, key, *proc.communicate(), proc.returncode) for (cmd, out, key), proc in zip(todo, procs)]
    for cmd, _, _, _, err, rc in results:
        if rc != 0:
            raise RuntimeError(f"compiling {model}'s standalone FMU failed:\n{' '.join(cmd)}\n{err}")
    if cache:
        for _, out, key, *_ in results:
            if key:
                compilecache.store(cache, key, out)
    return outs


def _package(model: str, rec: dict, description: str, fmu: Path, cc: str | list[str] | None,
             windows: bool | None = None) -> Path:
    """Write one standalone FMU (FMI 2.0 or 3.0, by ``rec["fmi_version"]``) to ``fmu``: its sources, the
    generated tables, the model description (and FMI 3.0's build description), the build record and the
    binaries for this platform and 64-bit Windows (``windows``: None when MinGW-w64 is installed, True
    always, False never)."""
    fmi3 = rec["fmi_version"] == "3.0"
    stamp = rec["stamp"]
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"smartbeam:{model}:{stamp}")) + "}"
    ident = MODEL_IDENTIFIERS[model]
    with tempfile.TemporaryDirectory(prefix="smartbeam_c_") as tmp:
        root = Path(tmp)
        src = root / "sources"
        src.mkdir()
        for name in hand_written_sources(model, rec["fmi_version"]):
            shutil.copy2(CSRC / name, src / name)
        for name in _FMI3_HEADERS if fmi3 else _FMI_HEADERS:
            (src / name).write_bytes(fmi_header(name))
        for name, text in model_data(model, rec, guid, stamp).items():
            (src / name).write_text(text)
        if fmi3:
            (root / "modelDescription.xml").write_bytes(model_description_fmi3_of(model, rec, guid, description))
            (src / "buildDescription.xml").write_bytes(build_description_fmi3(ident, C_SOURCES_FMI3[model]))
        else:
            (root / "modelDescription.xml").write_bytes(model_description(model, rec, guid, description))
        (root / "resources").mkdir()
        (root / "resources" / "build.json").write_text(json.dumps(rec, indent=1))
        plat, suffix = platform_binary_fmi3() if fmi3 else platform_binary()
        commands = [_compile_command(src, model, root / "binaries" / plat / (ident + suffix), cc, None,
                                     rec["fmi_version"])]
        mingw = shutil.which("x86_64-w64-mingw32-gcc") if windows is not False else None
        if windows and mingw is None:
            raise RuntimeError("windows=True: the MinGW-w64 cross compiler x86_64-w64-mingw32-gcc is not installed "
                               "(apt-get install gcc-mingw-w64-x86-64)")
        win = "x86_64-windows" if fmi3 else "win64"
        if mingw and plat != win:
            commands.append(_compile_command(src, model, root / "binaries" / win / (ident + ".dll"), mingw, None,
                                             rec["fmi_version"]))
        _compile_all(commands, model, src)  # both platforms at once
        tmp_fmu = root / fmu.name  # written whole, then moved into place
        with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as z:
            for p in sorted(root.rglob("*")):
                if p.is_file() and p != tmp_fmu:
                    z.write(p, p.relative_to(root).as_posix())
        shutil.move(str(tmp_fmu), str(fmu))
    return fmu


def build_standalone(out_dir: str | Path, records: dict, check: bool = True, verbose: bool = True,
                     cc: str | list[str] | None = None, models: tuple[str, ...] = MODELS,
                     standards: tuple[str, ...] = ("2.0", "3.0"), windows: bool | None = None) -> dict[str, Path]:
    """Write ``out_dir/standalone/SmartBeam.fmu``, ``AvcController.fmu`` and ``TipForce.fmu`` for the build
    ``records`` (FMI 2.0), and the same three as FMI 3.0 in ``standalone/fmi3/``: each Co-Simulation and
    Model Exchange in one archive, one binary per platform.

    ``records``: the build records of the Python FMUs (:func:`~smartbeam.export.pythonfmus.build_records`); each
    standalone FMU carries its own (with ``"kind": "standalone"``, the C sources' hash and a stamp
    of its own) in ``resources/build.json``. A win64 library is added when the MinGW cross
    compiler ``x86_64-w64-mingw32-gcc`` is installed (``windows``).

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
    models : tuple of str
        Which of :data:`MODELS` to build (a sweep needs the beam and the controller only).
    standards : tuple of str
        Which FMI versions: ``2.0`` and/or ``3.0``.
    windows : bool, optional
        Whether to add the 64-bit Windows library: None (the default) when the MinGW-w64 cross compiler is
        installed, True always (RuntimeError without it), False never (this platform's library only).

    Returns
    -------
    dict of str to Path
        ``{"SmartBeam": ..., "fmi3/SmartBeam": ..., ...}``: the FMUs built (FMI 3.0 ones under ``fmi3/``).

    Raises
    ------
    RuntimeError
        If no C compiler is found, compiling fails, validation reports a problem (``check``), or ``windows``
        is True and MinGW-w64 is not installed.
    """
    out = Path(out_dir) / STANDALONE_DIR
    (out / FMI3_DIR).mkdir(parents=True, exist_ok=True)
    descriptions = {"SmartBeam": "Smart flexible cantilever beam with piezoelectric sensor/actuator pair "
                                 "(modal model exported as C)",
                    "AvcController": "Vibration controller of the smart beam: pole placement with an observer, LQG, "
                                     "PPF or direct feedback (discrete time, saturated; exported as C)",
                    "TipForce": "Tip-force disturbance: a sine burst, a swept sine or band-limited noise over a "
                                "time window (exported as C)",
                    "Support": "Support of a mounted beam: a mass on a spring and damper to a (moving) ground "
                               "(exported as C)",
                    "BaseExcitation": "Base excitation: a sine burst, a swept sine or band-limited noise of the "
                                      "clamp's acceleration (exported as C)"}
    built = {}

    for model in models:
        for fmi_version in standards:
            rec = {k: v for k, v in records[model].items() if k != "stamp"}
            rec.update(kind="standalone", csource=csource_hash(), python_stamp=records[model]["stamp"],
                       model_identifier=MODEL_IDENTIFIERS[model], fmi_version=fmi_version)
            rec["stamp"] = record_stamp(rec)
            folder = out if fmi_version == "2.0" else out / FMI3_DIR
            if verbose:
                print(f"compiling standalone {'' if fmi_version == '2.0' else FMI3_DIR + '/'}{model}.fmu ...",
                      flush=True)
            fmu = _package(model, rec, descriptions[model], folder / f"{model}.fmu", cc, windows)
            if check:
                require_valid(fmu, "standalone ")
            built[model if fmi_version == "2.0" else f"{FMI3_DIR}/{model}"] = fmu
    if verbose:
        for fmu in built.values():
            print(f"  {fmu}  (validated: no problems)" if check else f"  {fmu}")
    return built
