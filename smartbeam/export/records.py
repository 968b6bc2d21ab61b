"""Reading and rewriting FMU archives: FMPy validation, zip rewriting, build records."""
from __future__ import annotations

import hashlib
import json
import zipfile
from pathlib import Path

from fmpy.validation import validate_fmu

from smartbeam.export.archives import ArchiveError, check_archive

__all__ = ["rewrite_zip", "validate", "require_valid", "read_build_info", "record_stamp", "sources_digest",
           "BUILD_MEMBER"]

BUILD_MEMBER = "resources/build.json"


def rewrite_zip(path: Path, edit) -> None:
    """Rewrite the zip archive ``path`` member by member, each with its own compression.

    ``edit(name, data)`` returns the member's new bytes, or None to leave the member out.
    (The FMUs' binaries stay stored: an FMU is extracted at every load, and inflating the
    shared libraries cost about 5 ms of it.)

    Parameters
    ----------
    path : Path
        The archive, rewritten in place.
    edit : callable
        ``edit(name: str, data: bytes) -> bytes | None``.

    Raises
    ------
    ArchiveError
        If the archive fails :func:`~smartbeam.export.archives.check_archive`.
    """
    path = Path(path)
    problems = check_archive(path, f"archive {path}")
    if problems:
        raise ArchiveError(problems)
    tmp = path.with_suffix(".tmp")
    with zipfile.ZipFile(path) as zin, zipfile.ZipFile(tmp, "w") as zout:
        for item in zin.infolist():
            data = edit(item.filename, zin.read(item.filename))
            if data is not None:
                zout.writestr(item, data, compress_type=item.compress_type)
    tmp.replace(path)


def validate(fmu: Path) -> list[str]:
    """FMPy's validation problems of ``fmu`` (empty list: none), after the archive checks (an FMU is untrusted).

    Parameters
    ----------
    fmu : Path

    Returns
    -------
    list of str
    """
    problems = check_archive(fmu, f"FMU {fmu}")
    if problems:
        return problems
    try:
        return list(validate_fmu(str(fmu)))
    except Exception as exc:  # noqa: BLE001 - FMPy raises what zipfile and lxml raise on a broken FMU
        return [f"FMU {fmu}: not an FMU ({' '.join(str(exc).split()) or type(exc).__name__})"]


def require_valid(fmu: Path, what: str = "") -> None:
    """Raise RuntimeError listing FMPy's validation problems of ``fmu`` (``what``: how to name it).

    Parameters
    ----------
    fmu : Path
    what : str, optional
        Put before the FMU's name in the message.

    Raises
    ------
    RuntimeError
        If :func:`validate` reports problems.
    """
    problems = validate(fmu)
    if problems:
        raise RuntimeError(f"{what}{fmu.name} failed validation:\n" + "\n".join(map(str, problems)))


def read_build_info(fmu: str | Path) -> dict:
    """The build record a smartbeam FMU carries: model, stamp, start values, design, versions.

    Parameters
    ----------
    fmu : path-like

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        If ``fmu`` is not a smartbeam FMU of this generation (no ``resources/build.json``), or
        fails :func:`~smartbeam.export.archives.check_archive` (an FMU is an untrusted file).
    """
    fmu = Path(fmu)
    if not fmu.exists():
        raise ValueError(f"FMU {fmu}: no such file")
    problems = check_archive(fmu, f"FMU {fmu}")
    if problems:
        raise ArchiveError(problems)
    try:
        with zipfile.ZipFile(fmu) as z:
            return json.loads(z.read(BUILD_MEMBER))
    except FileNotFoundError:
        raise ValueError(f"FMU {fmu}: no such file") from None
    except (KeyError, zipfile.BadZipFile, EOFError, ValueError) as exc:  # ValueError: not JSON
        raise ValueError(f"FMU {fmu}: not a smartbeam FMU with a build record ({exc})") from None


def record_stamp(record: dict) -> str:
    """The stamp of a build record: 16 hex digits of the SHA-256 of its canonical JSON.

    Parameters
    ----------
    record : dict
        A build record without its ``stamp``.

    Returns
    -------
    str
        The stamp; it names the FMU's runtime package and its slave script, so that differently built FMUs
        loaded into one process each run their own code.
    """
    text = json.dumps(record, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def sources_digest(files, h=None, label=lambda p: p.name):
    """``h`` (default a new sha256) updated with each file's ``label`` and bytes, in the order given.

    Parameters
    ----------
    files : iterable of Path
        The files, in the order they are hashed.
    h : hashlib object, optional
        The hash to update (default: a new SHA-256).
    label : callable
        Each file's label (default its name), hashed before its bytes.

    Returns
    -------
    hashlib object
        ``h``, updated.
    """
    h = hashlib.sha256() if h is None else h
    for p in files:
        h.update(label(p).encode())
        h.update(p.read_bytes())
    return h
