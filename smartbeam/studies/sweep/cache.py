"""The sweep's cache: what a row depends on besides its parameters (:func:`code_hash`), the keys of a
configuration and of a case, and the cached rows (``DIR/cache/<case key>.json``, each written atomically).

Finished cases are cached under a hash of their parameters, the engine, the run settings and the code that
builds and runs them (which fixes every build stamp): an interrupted sweep resumes without repeating them.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from pathlib import Path

import control
import fmpy
import numpy
import scipy

import smartbeam
from smartbeam import __version__
from smartbeam.export.pythonfmus import sources_digest
from smartbeam.cosim.master import atomic_write
from smartbeam.studies.sweep.grid import Case, Grid

__all__ = ["code_hash", "configuration_key", "case_key", "cache_read", "cache_write", "atomic_bytes"]


def code_hash() -> str:
    """What a row depends on besides its parameters: the package version, the sources of the runtime, the
    design, the tools and the C, and the versions of the libraries that make the designs and run the cases
    (python-control, numpy, scipy, FMPy). Computed once per sweep.

    Returns
    -------
    str
        16 hexadecimal digits of a SHA-256.
    """
    h = hashlib.sha256(json.dumps([__version__, control.__version__, numpy.__version__, scipy.__version__,
                                   fmpy.__version__]).encode())
    root = Path(smartbeam.__file__).resolve().parent  # every source of the package, this one's included
    files = sorted(f for f in root.rglob("*") if f.is_file() and f.suffix in (".py", ".c", ".h"))
    sources_digest(files, h, label=lambda f: f.relative_to(root).as_posix())
    return h.hexdigest()[:16]


def configuration_key(config, settings, code: str) -> str:
    """A hash of what a build depends on: the beam, the design settings and the code (:func:`code_hash`).

    Parameters
    ----------
    config : SmartBeamConfig
        The beam.
    settings : ControllerSettings
        The controller design settings.
    code : str
        :func:`code_hash`'s hash.

    Returns
    -------
    str
        16 hexadecimal digits of a SHA-256.
    """
    text = json.dumps({"beam": config.to_parameters(), "settings": asdict(settings), "code": code},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def case_key(case: Case, grid: Grid, engine: str, code: str) -> str:
    """The cache key of a case: its parameters, the engine, the run settings and the code.

    Parameters
    ----------
    case : Case
        The case (its parameters).
    grid : Grid
        The sweep's grid (its stop time and step size).
    engine : str
        The engine the case runs on (``"fmu"`` or ``"monolithic"``).
    code : str
        :func:`code_hash`'s hash.

    Returns
    -------
    str
        20 hexadecimal digits of a SHA-256 (the cache file's name).
    """
    text = json.dumps({"params": case.params, "engine": engine, "stop": grid.stop_time, "step": grid.step_size,
                       "code": code}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def atomic_bytes(path: Path, data: bytes) -> None:
    """Write ``path`` whole or not at all (:func:`smartbeam.cosim.master.atomic_write`, the tools' one atomic
    writer).

    Parameters
    ----------
    path : Path
        The file written.
    data : bytes
        Its content.
    """
    with atomic_write(path, "wb") as f:
        f.write(data)


def cache_write(path: Path, row: dict) -> None:
    """Write a finished row atomically (a kill mid-write leaves no half-written file).

    Parameters
    ----------
    path : Path
        The cache file.
    row : dict
        The row, as JSON.
    """
    atomic_bytes(path, json.dumps(row).encode())


def cache_read(path: Path) -> dict | None:
    """The cached row in ``path``; None if there is none (missing, unreadable, or not a row).

    Parameters
    ----------
    path : Path
        The cache file.

    Returns
    -------
    dict or None
        The row (a dict with a ``status``), or None.
    """
    try:
        row = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return row if isinstance(row, dict) and "status" in row else None
