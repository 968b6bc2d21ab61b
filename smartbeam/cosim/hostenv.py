"""The environment a non-Python FMI host needs to run our pythonfmu FMUs.

pythonfmu's binary does not link libpython: inside a Python host it reuses
the running interpreter; any other host must preload libpython
(``LD_PRELOAD``), say where its standard library is (``PYTHONHOME``) and
find numpy on ``PYTHONPATH``.

``PYTHONHOME`` is the *base* installation (``sys.base_prefix``, whose
``lib/pythonX.Y`` holds the standard library): without it the embedded
interpreter looks for its prefix from the program name ``python3`` on
``PATH`` and, in a clean environment, takes the system's Python's standard
library (``ModuleNotFoundError: No module named 'math'`` or worse, another
version's). A venv has no standard library of its own, and the embedded
interpreter never reads its ``pyvenv.cfg``: ``PYTHONPATH`` carries the venv's
site-packages instead.
"""
from __future__ import annotations

import os
import shlex
import site
import sys
import sysconfig
from pathlib import Path

__all__ = ["libpython", "site_packages", "python_home", "host_environment"]


def libpython() -> str | None:
    """Path of this interpreter's shared libpython, or None if it was built without one.

    Returns
    -------
    str or None
    """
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
    """This interpreter's site-packages folders that exist, in its search order, each once.

    Returns
    -------
    list of str
    """
    paths = list(site.getsitepackages()) if hasattr(site, "getsitepackages") else []
    paths.append(sysconfig.get_paths()["purelib"])
    seen, out = set(), []
    for p in paths:
        if p not in seen and Path(p).is_dir():
            seen.add(p)
            out.append(p)
    return out


def python_home() -> str:
    """``PYTHONHOME`` for an embedded interpreter of this Python: the base installation (not a venv), with
    its exec prefix after a ``:`` where that differs (``prefix:exec_prefix``, as Python reads it).

    Returns
    -------
    str
    """
    home, exec_home = sys.base_prefix, sys.base_exec_prefix
    return home if exec_home == home else f"{home}{os.pathsep}{exec_home}"


def host_environment(shell: str = "sh") -> list[str]:
    """Lines to paste into the shell that starts a non-Python FMI host (OMSimulator, fmusim, ...): every
    variable it needs, so that they work in a clean environment (``env -i``) too.

    Parameters
    ----------
    shell : str, optional
        ``sh`` (default) or ``powershell``.

    Returns
    -------
    list of str
        One line each, the first a comment naming this Python.
    """
    lib = libpython()
    pp = os.pathsep.join(site_packages())
    home = python_home()
    lines = [f"# for pythonfmu FMUs (SmartBeam.fmu, AvcController.fmu) with {sys.executable} "
             f"(Python {sys.version.split()[0]})"]
    if shell == "powershell":
        lines.append(f'$env:PYTHONHOME = "{home}"')
        lines.append(f'$env:PYTHONPATH = "{pp}"')
        lines.append(f'$env:PATH = "{Path(sys.base_prefix)};$env:PATH"  # python3x.dll')
    else:
        if lib:
            lines.append(f"export LD_PRELOAD={shlex.quote(lib)}")
        else:
            lines.append("# this Python has no shared libpython: use one built with --enable-shared")
        lines.append(f"export PYTHONHOME={shlex.quote(home)}")
        lines.append(f"export PYTHONPATH={shlex.quote(pp)}")
    return lines
