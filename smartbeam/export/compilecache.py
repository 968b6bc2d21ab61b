"""A cache of the standalone FMUs' compiled libraries, keyed by what makes them.

Building the standalone FMUs compiles the same C many times over when the
same configuration is built again (a rebuild, a sweep that returns to a
layout, a test suite): three to five models, two FMI standards and, with
MinGW-w64, two platforms, each compile about a second. With the environment
variable :data:`CACHE_ENV` naming a folder, a compile whose inputs were
compiled before copies that library instead of compiling it again -- what
``ccache`` does, for whole libraries.

The key is the SHA-256 of the compile's inputs: the command's words (the
compiler, every flag, the source files by name and the library's file name;
the build's temporary folder is left out); the compiler's programs (the
driver and the ``cc1``, ``as`` and ``ld`` it runs: resolved path, size and
modification time) and its ``-dumpfullversion -dumpmachine``; the
environment variables the compiler reads for programs, include and library
paths; and the content of every file in the sources folder (the generated
``model_data.*`` with their GUID and stamp included). A command that names
any other file or folder (``-include /x.h``, ``-L/lib``, a linker script) is
not cached, since its content is not part of the key; nor are the system
headers and libraries themselves beyond the toolchain's identity. A failed
compile stores nothing; an entry is written to a temporary name, flushed
and renamed, so processes building side by side share one cache safely, and
a cache that cannot be read or written only costs the compile. Without the
variable nothing is cached. The folder is never pruned: delete it at will.
"""
from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path

from smartbeam.export.records import sources_digest

__all__ = ["CACHE_ENV", "cache_folder", "compile_key", "fetch", "store"]

#: The environment variable that names the cache's folder (unset or empty: no cache).
CACHE_ENV = "SMARTBEAM_COMPILE_CACHE"
#: Compiler wrappers whose next word is the compiler (``CC="ccache gcc"``).
_WRAPPERS = ("ccache", "sccache", "distcc")
#: Environment variables GCC and Clang read for their programs, include and library paths (part of the key).
_COMPILER_ENV = ("PATH", "CPATH", "C_INCLUDE_PATH", "LIBRARY_PATH", "COMPILER_PATH", "GCC_EXEC_PREFIX",
                 "LD_RUN_PATH", "CCC_OVERRIDE_OPTIONS", "DEVELOPER_DIR", "SDKROOT", "MACOSX_DEPLOYMENT_TARGET")


def cache_folder() -> Path | None:
    """The cache's folder, from :data:`CACHE_ENV` (made absolute); None when no cache is asked for.

    Returns
    -------
    Path or None
        The folder (created on the first store), or None.
    """
    value = os.environ.get(CACHE_ENV, "")
    return Path(value).absolute() if value else None


def _file_identity(path: str | None) -> str:
    """A program's resolved path, size and modification time ('' if it is not found)."""
    if not path:
        return ""
    real = os.path.realpath(path)
    try:
        st = os.stat(real)
    except OSError:
        return ""
    return f"{real}:{st.st_size}:{st.st_mtime_ns}"


@functools.lru_cache(maxsize=32)
def _toolchain(programs: tuple[str, ...], identity: str) -> str:
    """The compiler's version and machine, and the identity of the cc1, as and ld it runs (``identity``, the
    driver's own, makes an upgraded compiler a new entry here)."""
    def ask(*args: str) -> str:
        try:
            return subprocess.run([*programs, *args], capture_output=True, text=True, timeout=30).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""

    parts = [identity, ask("-dumpfullversion", "-dumpmachine")]
    for tool in ("cc1", "as", "ld"):
        name = ask(f"-print-prog-name={tool}")
        parts.append(_file_identity(shutil.which(name) if name else None))
    return "\n".join(parts)


def _inside(path: str, folder: str) -> str | None:
    """``path`` relative to ``folder`` (both resolved), or None if it is not inside."""
    try:
        rel = os.path.relpath(os.path.realpath(path), folder)
    except ValueError:  # another drive
        return None
    return None if rel == os.pardir or rel.startswith(os.pardir + os.sep) else Path(rel).as_posix()


def compile_key(command: Sequence[str], sources: Path, out: Path) -> str | None:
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
    str or None
        A hexadecimal SHA-256 digest; None if the command names a file or folder outside ``sources`` (whose
        content the key could not cover: such a compile is not cached).
    """
    src = os.path.realpath(sources)
    out = Path(out)
    h = hashlib.sha256()

    def feed(text: str) -> None:
        h.update(text.encode("utf-8", "surrogateescape") + b"\0")

    if not command:
        return None
    # the compiler: the first word, or a wrapper's (ccache gcc) first two
    n_programs = 2 if len(command) > 1 and Path(command[0]).name in _WRAPPERS else 1
    programs = list(command[:n_programs])
    for word in programs:
        feed(word)
    for word in command[n_programs:]:
        if word == str(out):
            feed(f"@out/{out.name}")
            continue
        path = word[2:] if word.startswith("-I") else word
        if os.sep in path or (os.altsep and os.altsep in path):
            rel = _inside(path, src)
            if rel is None:
                return None
            feed(("-I" if word.startswith("-I") else "") + f"@src/{rel}")
        else:
            feed(word)
    driver = shutil.which(programs[-1])
    feed(_toolchain(tuple(programs), _file_identity(driver)))
    for name in _COMPILER_ENV:
        feed(f"{name}={os.environ.get(name, '')}")
    files = [Path(root) / name for root, dirs, names in os.walk(src, followlinks=True) for name in names]
    sources_digest(sorted(files), h, label=lambda p: Path(os.path.relpath(p, src)).as_posix() + "\0")
    return h.hexdigest()


def _entry(folder: Path, key: str) -> Path:
    return Path(folder) / key[:2] / key


def _copy_whole(source: Path, dest: Path, sync: bool) -> None:
    """Copy ``source`` (bytes and mode) to ``dest`` through a temporary file beside it, renamed into place
    (flushed to disk first with ``sync``); raises OSError, leaving no temporary file."""
    fd, tmp = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.name[:8]}.")
    try:
        with os.fdopen(fd, "wb") as f, open(source, "rb") as src:
            shutil.copyfileobj(src, f)
            if sync:
                f.flush()
                os.fsync(f.fileno())
        shutil.copymode(source, tmp)
        os.replace(tmp, dest)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def fetch(folder: Path, key: str, out: Path) -> bool:
    """Put the library cached under ``key`` at ``out``, if there is one (written whole, then renamed).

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
        Whether the cache had it; False also when it cannot be read (the caller compiles).
    """
    entry = _entry(folder, key)
    try:
        if not entry.is_file() or entry.stat().st_size == 0:
            return False
        out.parent.mkdir(parents=True, exist_ok=True)
        _copy_whole(entry, out, sync=False)
        return True
    except OSError:
        return False


def store(folder: Path, key: str, library: Path) -> None:
    """Keep a copy of the freshly compiled ``library`` under ``key`` (written whole, flushed, then renamed).

    A cache that cannot be written is warned about (``RuntimeWarning``) and otherwise ignored: the library
    is built.

    Parameters
    ----------
    folder : Path
        The cache's folder (created if missing).
    key : str
        A key of :func:`compile_key`.
    library : Path
        The library the compile wrote.
    """
    entry = _entry(folder, key)
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        _copy_whole(library, entry, sync=True)
    except OSError as exc:
        warnings.warn(f"{CACHE_ENV} = {folder}: could not store a compiled library ({exc}); built without the "
                      "cache", RuntimeWarning, stacklevel=2)
