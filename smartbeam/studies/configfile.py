"""Configuration files (TOML or JSON) for the command line: another beam and design."""
from __future__ import annotations

import json
import re
from dataclasses import fields, replace
from pathlib import Path

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib

from smartbeam.runtime.config import ControllerSettings, PiezoPatch, SmartBeamConfig

__all__ = ["load_config_file"]


def load_config_file(path: str | Path) -> tuple[SmartBeamConfig, ControllerSettings]:
    """Read a TOML or JSON file describing another beam and design.

    The file holds flat beam parameter names (as the FMU's) at the top level
    or under ``[beam]``, and controller settings under ``[controller]``::

        [beam]
        n_elements = 8
        piezo_start = 0.0375
        piezo_length = 0.0375
        [controller]
        target_damping_ratio = 0.2

    Several sensor/actuator pairs are ``[[beam.patch]]`` tables, one per pair
    (pair 1 first), each with ``start`` and ``length`` [m] and, where it
    differs, its own piezo data (the other :class:`~smartbeam.runtime.config.PiezoPatch`
    fields: ``thickness``, ``youngs_modulus``, ``density``, ``d31``, ``e31``,
    ``signal_gain``). The flat ``piezo_thickness``, ``d31`` etc. then give
    every patch's defaults, and ``piezo_start``/``piezo_length`` are not
    allowed::

        [beam]
        n_elements = 16
        [[beam.patch]]
        start = 0.0
        length = 0.075
        [[beam.patch]]
        start = 0.225
        length = 0.075

    Parameters
    ----------
    path : path-like
        The file, ``.toml`` or ``.json``.

    Returns
    -------
    tuple of SmartBeamConfig and ControllerSettings
        The beam (the flat parameters over the defaults) and the design settings.

    Raises
    ------
    ValueError
        For another suffix, a file that does not parse, a top level that is no table, ``[beam]`` or
        ``[controller]`` not tables, an unknown controller setting or patch field, patches that overlap, or an
        invalid value.
    """
    path = Path(path)
    text = path.read_text()
    if path.suffix.lower() == ".toml":
        data = tomllib.loads(text)
    elif path.suffix.lower() == ".json":
        data = json.loads(text)
    else:
        raise ValueError(f"config file {str(path)!r}: suffix {path.suffix!r} is not supported, use .toml or .json")
    if not isinstance(data, dict):
        raise ValueError(f"config file {str(path)!r}: the top level must be a table (an object) of [beam] and "
                         f"[controller], not a {type(data).__name__}")
    data = dict(data)
    ctrl = data.pop("controller", {})
    beam = data.pop("beam", {})
    if not isinstance(ctrl, dict) or not isinstance(beam, dict):
        raise ValueError("[beam] and [controller] must be tables of name = value")
    allowed = [f.name for f in fields(ControllerSettings)]
    for name in ctrl:
        if name not in allowed:
            raise ValueError(f"unknown controller setting {name!r} under [controller]: "
                             f"allowed are {', '.join(allowed)}")
    beam = {**data, **beam}
    tables = beam.pop("patch", None)
    if tables is None:
        return SmartBeamConfig.from_parameters(beam), ControllerSettings(**ctrl)
    return _with_patches(path, beam, tables), ControllerSettings(**ctrl)


def _with_patches(path: Path, beam: dict, tables) -> SmartBeamConfig:
    """The beam of flat parameters ``beam`` with one pair per ``[[beam.patch]]`` table."""
    where = f"config file {str(path)!r}"
    if isinstance(tables, dict):
        tables = [tables]
    if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
        raise ValueError(f"{where}: [[beam.patch]] must be one or more tables of start, length and piezo data")
    for name in ("piezo_start", "piezo_length"):
        if name in beam:
            raise ValueError(f"{where}: {name} = {beam[name]!r} is not allowed with [[beam.patch]] tables: "
                             "give every patch its start and length")
    shared = {n: v for n, v in beam.items() if n.startswith("piezo_") or n in ("d31", "e31", "signal_gain")}
    rest = {n: v for n, v in beam.items() if n not in shared}
    try:
        base = SmartBeamConfig.from_parameters(rest, SmartBeamConfig(patch=None))
        default = SmartBeamConfig.from_parameters(shared, SmartBeamConfig()).patches[0] if shared else PiezoPatch()
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    allowed = [f.name for f in fields(PiezoPatch)]
    patches = []
    for k, table in enumerate(tables, 1):
        for name in ("start", "length"):
            if name not in table:
                raise ValueError(f"{where}: [[beam.patch]] {k} has no {name}: every patch needs start and length")
        for name in table:
            if name not in allowed:
                raise ValueError(f"{where}: unknown field {name!r} in [[beam.patch]] {k}: allowed are "
                                 f"{', '.join(allowed)}")
        try:
            patch = replace(default, **table)
            replace(base, patch=patch)  # on the mesh: its ends on nodes, within the beam
        except ValueError as exc:
            raise ValueError(f"{where}: [[beam.patch]] {k}: {_table_names(str(exc))}") from None
        patches.append(patch)
    try:
        return replace(base, patch=tuple(patches))
    except ValueError as exc:  # (only the overlap is left to find)
        msg = re.sub(r"(SmartBeamConfig\.)?patch\[(\d+)\]", r"[[beam.patch]] \2", str(exc))
        raise ValueError(f"{where}: {msg}") from None


def _table_names(message: str) -> str:
    """``message`` with the fields named as a ``[[beam.patch]]`` table names them (``start``, not
    ``PiezoPatch.start``)."""
    return re.sub(r"\bPiezoPatch\.(\w+)", r"\1", message).replace("start+length", "start + length")
