"""Configuration files (TOML or JSON) for the command line: another beam and design."""
from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib

from smartbeam.runtime.config import ControllerSettings, SmartBeamConfig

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
        ``[controller]`` not tables, an unknown controller setting, or an invalid value.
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
    return SmartBeamConfig.from_parameters(beam), ControllerSettings(**ctrl)
