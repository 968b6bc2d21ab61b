"""FMUs matched to a job: the pair built for exactly this beam and this design.

Every FMU carries its build record (``resources/build.json``): the beam
parameters it was built for, the controller's design settings, the runtime
it bundles. :func:`matched_fmus` returns FMUs whose records match a
configuration and design -- those in the folder given, if they do, or a pair
built (once) into a subfolder keyed by the configuration.
"""
from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import asdict
from pathlib import Path

from smartbeam import __version__
from smartbeam.export.pythonfmus import build_fmus, design_code_hash, runtime_hash
from smartbeam.export.records import read_build_info
from smartbeam.runtime.config import ControllerSettings, SmartBeamConfig

__all__ = ["design_key", "fmus_match", "matched_fmus", "MATCHED_DIR"]

#: Subfolder of an FMU folder that holds builds for other configurations, one folder per key.
MATCHED_DIR = "matched"


def design_key(config: SmartBeamConfig, settings: ControllerSettings) -> str:
    """A short key of what a pair of FMUs is built for (version, runtime, beam, design).

    Parameters
    ----------
    config : SmartBeamConfig
        The plant's configuration.
    settings : ControllerSettings
        The controller's settings.

    Returns
    -------
    str
        12 hexadecimal digits.
    """
    text = json.dumps({"version": __version__, "runtime": runtime_hash(), "design": design_code_hash(),
                       "beam": config.to_parameters(), "settings": asdict(settings)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def fmus_match(folder: str | Path, config: SmartBeamConfig, settings: ControllerSettings) -> str | None:
    """None if ``folder`` holds a pair built for ``config`` and ``settings``; else why not.

    Parameters
    ----------
    folder : path-like
        The folder with ``SmartBeam.fmu`` and ``AvcController.fmu``.
    config : SmartBeamConfig
        The plant's configuration.
    settings : ControllerSettings
        The controller's settings.

    Returns
    -------
    str or None
    """
    folder = Path(folder)
    beam, ctrl = folder / "SmartBeam.fmu", folder / "AvcController.fmu"
    if not beam.is_file() or not ctrl.is_file():
        return f"no SmartBeam.fmu and AvcController.fmu in {folder}"
    try:
        b, c = read_build_info(beam), read_build_info(ctrl)
    except ValueError as exc:
        return str(exc)
    runtime = runtime_hash()
    if b.get("runtime") != runtime or c.get("runtime") != runtime or c.get("smartbeam_version") != __version__:
        return f"the FMUs in {folder} were built by another smartbeam (runtime {b.get('runtime')})"
    if c.get("design_code") != design_code_hash():
        return f"the controller FMU in {folder} was designed by other design code"
    params = config.to_parameters()
    if b.get("start_values") != params:
        diff = sorted(k for k in params if b.get("start_values", {}).get(k) != params[k])
        return f"the beam FMU in {folder} was built for other beam parameters ({', '.join(diff)})"
    if c.get("beam_parameters") != params:
        diff = sorted(k for k in params if c.get("beam_parameters", {}).get(k) != params[k])
        return f"the controller FMU in {folder} was designed for another beam ({', '.join(diff)})"
    if c.get("design_settings") != asdict(settings):
        return f"the controller FMU in {folder} was designed with other settings"
    return None


def matched_fmus(config: SmartBeamConfig, settings: ControllerSettings, folder: str | Path,
                 verbose: bool = True) -> dict[str, Path]:
    """``{"SmartBeam": path, "AvcController": path}`` built for ``config`` and ``settings``.

    The pair in ``folder`` if it matches (or built there, if ``folder`` holds
    no FMUs yet); otherwise the pair in ``folder/matched/<key>``, built there
    first if it is missing or stale.

    Parameters
    ----------
    config : SmartBeamConfig
        The plant's configuration.
    settings : ControllerSettings
        The controller's settings.
    folder : path-like
        The FMU folder (such as ``build/fmus``).
    verbose : bool, optional
        Say on the console when the FMUs of ``folder`` are not used, and when FMUs are built.

    Returns
    -------
    dict of str to Path
    """
    folder = Path(folder)
    why = fmus_match(folder, config, settings)
    if why is None:
        return {m: folder / f"{m}.fmu" for m in ("SmartBeam", "AvcController")}
    empty = not any((folder / f"{m}.fmu").exists() for m in ("SmartBeam", "AvcController"))
    if not empty and verbose:  # the user's FMUs are left as they are, and not used: say why
        print(f"not using the FMUs in {folder}: {why}", file=sys.stderr, flush=True)
    target = folder if empty else folder / MATCHED_DIR / design_key(config, settings)
    if fmus_match(target, config, settings) is not None:
        if verbose:
            print(f"building FMUs for this configuration into {target} ...", flush=True)
        build_fmus(target, config, settings, verbose=False, ssp=False)
    return {m: target / f"{m}.fmu" for m in ("SmartBeam", "AvcController")}
