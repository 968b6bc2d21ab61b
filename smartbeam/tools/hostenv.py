"""The environment a non-Python FMI host needs to run our pythonfmu FMUs.

pythonfmu's binary does not link libpython: inside a Python host it reuses
the running interpreter; any other host must preload libpython and find
numpy, scipy and python-control on ``PYTHONPATH``.
"""
from __future__ import annotations

import os
import site
import sys
import sysconfig
from pathlib import Path

__all__ = ["libpython", "site_packages", "host_environment"]


def libpython() -> str | None:
    """Path of this interpreter's shared libpython, or None if it was built without one."""
    names = [sysconfig.get_config_var("LDLIBRARY"), sysconfig.get_config_var("INSTSONAME")]
    dirs = [sysconfig.get_config_var("LIBDIR"), str(Path(sys.base_prefix) / "lib")]
    for d in dirs:
        for n in names:
            if d and n and n.endswith((".so", ".dylib")) or (n and ".so." in n):
                p = Path(d) / n
                if p.is_file():
                    return str(p)
    return None


def site_packages() -> list[str]:
    paths = list(site.getsitepackages()) if hasattr(site, "getsitepackages") else []
    paths.append(sysconfig.get_paths()["purelib"])
    seen, out = set(), []
    for p in paths:
        if p not in seen and Path(p).is_dir():
            seen.add(p)
            out.append(p)
    return out


def host_environment(shell: str = "sh") -> list[str]:
    """Lines to paste into the shell that starts a non-Python FMI host (OMSimulator, fmusim, ...)."""
    lib = libpython()
    pp = os.pathsep.join(site_packages())
    lines = [f"# for pythonfmu FMUs (SmartBeam.fmu, AvcController.fmu) with {sys.executable} (Python {sys.version.split()[0]})"]
    if shell == "powershell":
        lines.append(f'$env:PYTHONPATH = "{pp}"')
        lines.append(f'$env:PATH = "{Path(sys.base_prefix)};$env:PATH"  # python3x.dll')
    else:
        if lib:
            lines.append(f"export LD_PRELOAD={lib}")
        else:
            lines.append("# this Python has no shared libpython: use one built with --enable-shared")
        lines.append(f"export PYTHONPATH={pp}")
    return lines
