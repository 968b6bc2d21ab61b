"""A cache of the standalone FMUs' compiled libraries, keyed by everything that makes them.

Building the standalone FMUs compiles the same C many times over when the
same configuration is built again (a rebuild, a sweep that returns to a
layout, a test suite): three to five models, two FMI standards and, with
MinGW-w64, two platforms, each compile about a second. With the environment
variable :data:`CACHE_ENV` naming a folder, a compile whose inputs were
compiled before copies that library instead of compiling it again -- what
``ccache`` does, for whole libraries.

The key is the SHA-256 of every input of the compile: the command's words
(the compiler, every flag, the source files by name and the library's file
name; the build's temporary folder is left out), the compiler programs
themselves (resolved path, size and modification time, so an upgraded
compiler misses), the environment variables the C compiler reads for
include and library paths, and the content of every file in the sources
folder (the generated ``model_data.*`` with their GUID and stamp included).
A failed compile stores nothing; an entry is written to a temporary name and
renamed, so processes building side by side share one cache safely. Without
the variable nothing is cached. The folder is never pruned: delete it at
will.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path

__all__ = ["CACHE_ENV", "cache_folder", "compile_key", "fetch", "store"]

#: The environment variable that names the cache's folder (unset or empty: no cache).
CACHE_ENV = "SMARTBEAM_COMPILE_CACHE"
#: Environment variables GCC and Clang read for include and library paths (part of the key).
_COMPILER_ENV = ("CPATH", "C_INCLUDE_PATH", "LIBRARY_PATH", "COMPILER_PATH", "GCC_EXEC_PREFIX",
                 "SDKROOT", "MACOSX_DEPLOYMENT_TARGET")


def cache_folder() -> Path | None:
    """The cache's folder, from :data:`CACHE_ENV`; None when no cache is asked for.

    Returns
    -------
    Path or None
        The folder (created on the first store), or None.
    """
    value = os.environ.get(CACHE_ENV, "")
    return Path(value) if value else None


def _program_identity(word: str) -> str:
    """A compiler program's resolved path, size and modification time ('' for a word that is no program)."""
    path = shutil.which(word)
    if path is None:
        return ""
    real = os.path.realpath(path)
    st = os.stat(real)
    return f"{real}:{st.st_size}:{st.st_mtime_ns}"


def compile_key(command: Sequence[str], sources: Path, out: Path) -> str:
    """The cache key of compiling ``command``, whose sources are the files of ``sources``, into ``out``.

    Parameters
    ----------
    command : sequence of str
        The compiler command's words (the program first, then its flags and files).
    sources : Path
        The folder of the sources and headers the command compiles (every file in it is part of the key).
    out : Path
        The library the command writes (its file name is part of the key, its folder is not).

    Returns
    -------
    str
        A hexadecimal SHA-256 digest.
    """
    sources, out = Path(sources), Path(out)
    h = hashlib.sha256()

    def feed(text: str) -> None:
        h.update(text.encode("utf-8", "surrogateescape") + b"\0")

    programs = True
    for word in command:
        path = Path(word)
        if word == str(out):
            feed(f"@out/{out.name}")
        elif word.startswith("-I") and Path(word[2:]) == sources:
            feed("-I@src")
        elif path.is_relative_to(sources) and path.is_absolute():
            feed(f"@src/{path.relative_to(sources).as_posix()}")
        else:
            feed(word)
            if programs and word.startswith("-"):
                programs = False
            if programs:  # the leading words: the compiler (or a wrapper such as ccache and its compiler)
                feed(_program_identity(word))
    for name in _COMPILER_ENV:
        feed(f"{name}={os.environ.get(name, '')}")
    for p in sorted(sources.rglob("*")):
        if p.is_file():
            feed(p.relative_to(sources).as_posix())
            feed(hashlib.sha256(p.read_bytes()).hexdigest())
    return h.hexdigest()


def _entry(folder: Path, key: str) -> Path:
    return folder / key[:2] / key


def fetch(folder: Path, key: str, out: Path) -> bool:
    """Copy the library cached under ``key`` to ``out``, if there is one.

    Parameters
    ----------
    folder : Path
        The cache's folder.
    key : str
        A key of :func:`compile_key`.
    out : Path
        Where the library goes (its folder is created).

    Returns
    -------
    bool
        Whether the cache had it.
    """
    entry = _entry(Path(folder), key)
    if not entry.is_file():
        return False
    out.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(entry, out)
    return True


def store(folder: Path, key: str, library: Path) -> None:
    """Keep a copy of the freshly compiled ``library`` under ``key`` (written whole, then renamed).

    Parameters
    ----------
    folder : Path
        The cache's folder (created if missing).
    key : str
        A key of :func:`compile_key`.
    library : Path
        The library the compile wrote.
    """
    entry = _entry(Path(folder), key)
    entry.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=entry.parent, prefix=f".{key[:8]}_")
    try:
        with os.fdopen(fd, "wb") as f, open(library, "rb") as src:
            shutil.copyfileobj(src, f)
        shutil.copymode(library, tmp)
        os.replace(tmp, entry)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
