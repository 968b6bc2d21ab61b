"""Untrusted archives: the checks every FMU and SSP passes before the tools read or extract it.

An FMU or an SSP is a zip archive a user may have been sent. Before any of
its members is read or extracted, :func:`check_archive` refuses

* a file that is not a zip archive (another kind of file, truncated, missing);
* more than :data:`MAX_MEMBERS` members, more than :data:`MAX_TOTAL_SIZE`
  bytes uncompressed in all, or a member larger than :data:`RATIO_FLOOR`
  that expands more than :data:`MAX_RATIO` times its compressed size (a zip
  bomb: refused from the central directory, before anything is inflated;
  Python's ``zipfile`` never inflates a member past its declared size);
* a member name that could land outside the folder it is extracted to
  (zip slip): absolute, with a drive letter or ``:``, a backslash, a ``..``
  component or a NUL;
* a symbolic link or other special file, an encrypted member, a compression
  method other than stored or deflated (the two FMI and SSP allow), and two
  members of one name (a reader and an engine could read different ones).

:func:`safe_extract` extracts only an archive that passed, and only into its
target folder. :func:`member_name_problem` is the rule for a path an
archive names inside itself (an SSP component's ``source``).
"""
from __future__ import annotations

import shutil
import stat
import zipfile
import zlib
from pathlib import Path

__all__ = ["ArchiveError", "check_archive", "safe_extract", "member_name_problem",
           "MAX_TOTAL_SIZE", "MAX_MEMBERS", "MAX_RATIO", "RATIO_FLOOR"]

#: Largest total uncompressed size of one archive [bytes]: 1 GiB. Our FMUs and the SSP are about 1-3 MB.
MAX_TOTAL_SIZE = 1 << 30
#: Most members one archive may have. Our FMUs have about 60, the SSP 4.
MAX_MEMBERS = 10_000
#: Largest uncompressed / compressed size of a member larger than RATIO_FLOOR. Deflate reaches
#: about 1030:1 on zeros; our members are at most 7:1 (the SSD), binaries are stored (1:1).
MAX_RATIO = 100
#: Members up to this size [bytes] are not held to MAX_RATIO (a small text file may compress well).
RATIO_FLOOR = 1 << 20
#: The compression methods FMI 2.0 and SSP 1.0 allow.
_METHODS = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflated"}
#: How many member problems are listed before the rest are counted.
_LIST = 5


class ArchiveError(ValueError):
    """An archive failed :func:`check_archive` (or could not be extracted): ``problems`` says why.

    Parameters
    ----------
    problems : list of str
        One message per problem.
    """

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("; ".join(self.problems))


def member_name_problem(name: str) -> str | None:
    """Why the path ``name`` inside an archive could leave its folder (None: it cannot).

    Parameters
    ----------
    name : str
        A member name as the archive stores it.

    Returns
    -------
    str or None
    """
    if "\0" in name:
        return "contains a NUL character"
    if "\\" in name:
        return "contains a backslash (zip paths use forward slashes)"
    if name.startswith("/"):
        return "is an absolute path"
    if ":" in name:
        return "contains ':' (a drive letter, a device or a URI scheme)"
    if ".." in name.split("/"):
        return "has a '..' component (it would leave the folder)"
    if not name.strip("/"):
        return "is empty"
    return None


def check_archive(path: str | Path, what: str | None = None, verify: bool = False) -> list[str]:
    """Problems of the zip archive ``path`` as an untrusted file (empty list: safe to read and extract).

    ``what`` names the archive in the problems (default: its path). Only the
    central directory is read: nothing is inflated -- unless ``verify``, when
    an archive that passed is also read whole (every member's CRC checked;
    at most :data:`MAX_TOTAL_SIZE` bytes), so that no engine that extracts it
    later meets a corrupt member.

    Parameters
    ----------
    path : path-like
        The archive.
    what : str, optional
        How the problems name it.
    verify : bool, optional
        Also read every member (CRC check).

    Returns
    -------
    list of str
        The problems, each naming the archive.
    """
    path = Path(path)
    what = what or str(path)
    if not path.exists():
        return [f"{what}: no such file"]
    if not path.is_file():
        return [f"{what}: is not a file"]
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
    except Exception as exc:  # noqa: BLE001 - BadZipFile, EOFError, struct.error, OSError ... on a hostile file
        detail = " ".join(str(exc).split()) or type(exc).__name__
        return [f"{what}: not a zip archive, or a truncated one ({detail})"]
    if len(infos) > MAX_MEMBERS:
        return [f"{what}: {len(infos)} members, more than the {MAX_MEMBERS} allowed"]
    problems, seen = [], set()
    total = 0
    for info in infos:
        name = info.filename
        why = member_name_problem(name)
        mode = info.external_attr >> 16
        kind = stat.S_IFMT(mode)
        if why is not None:
            problems.append(f"{what}: member {name!r} {why}")
        elif name in seen:
            problems.append(f"{what}: member {name!r} appears more than once")
        if kind == stat.S_IFLNK:
            problems.append(f"{what}: member {name!r} is a symbolic link")
        elif kind not in (0, stat.S_IFREG, stat.S_IFDIR):
            problems.append(f"{what}: member {name!r} is a special file (mode {oct(mode)})")
        if info.flag_bits & 0x1:
            problems.append(f"{what}: member {name!r} is encrypted")
        if info.compress_type not in _METHODS:
            problems.append(f"{what}: member {name!r} uses compression method {info.compress_type}; allowed: "
                            + ", ".join(f"{v} ({k})" for k, v in _METHODS.items()))
        elif info.file_size > RATIO_FLOOR and info.file_size > MAX_RATIO * max(info.compress_size, 1):
            problems.append(f"{what}: member {name!r} expands {info.file_size} bytes from {info.compress_size}, "
                            f"more than {MAX_RATIO} times (a zip bomb?)")
        seen.add(name)
        total += info.file_size
    if total > MAX_TOTAL_SIZE:
        problems.append(f"{what}: {total} bytes uncompressed, more than the {MAX_TOTAL_SIZE} "
                        f"({MAX_TOTAL_SIZE / 2**30:g} GiB) allowed (a zip bomb?)")
    if len(problems) > _LIST:
        problems = problems[:_LIST] + [f"{what}: and {len(problems) - _LIST} more problems"]
    if verify and not problems:
        try:
            with zipfile.ZipFile(path) as zf:
                bad = zf.testzip()
        except Exception as exc:  # noqa: BLE001 - zlib.error, EOFError, BadZipFile on hostile data
            bad = f"? ({' '.join(str(exc).split()) or type(exc).__name__})"
        if bad is not None:
            problems.append(f"{what}: member {bad} is corrupt (bad CRC or truncated data)")
    return problems


def safe_extract(path: str | Path, dest: str | Path, what: str | None = None,
                 members: set[str] | None = None) -> Path:
    """Extract the archive ``path`` (only ``members``, if given) into the folder ``dest``; return ``dest``.

    Parameters
    ----------
    path : path-like
        The archive.
    dest : path-like
        The folder to extract into (made if missing).
    what : str, optional
        How the problems name the archive (default its path).
    members : set of str, optional
        The members to extract (default all).

    Returns
    -------
    Path
        ``dest``.

    Raises
    ------
    ArchiveError
        If the archive fails :func:`check_archive`, names a member not in it,
        or a member is corrupt (bad CRC, truncated data). Nothing is extracted
        for an archive that fails the check, and nothing ever outside ``dest``.
    """
    path, dest = Path(path), Path(dest)
    what = what or str(path)
    problems = check_archive(path, what)
    if problems:
        raise ArchiveError(problems)
    root = dest.resolve()
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            if members is not None:
                missing = sorted(set(members) - {i.filename for i in infos})
                if missing:
                    raise ArchiveError([f"{what}: no member {m!r}" for m in missing])
                infos = [i for i in infos if i.filename in members]
            for info in infos:
                target = (root / info.filename).resolve()
                if target != root and root not in target.parents:  # check_archive refused such names
                    raise ArchiveError([f"{what}: member {info.filename!r} would be extracted outside {dest}"])
                if info.is_dir():
                    target.mkdir(parents=True, exist_ok=True)
                    continue
                target.parent.mkdir(parents=True, exist_ok=True)
                with zf.open(info) as src, open(target, "wb") as dst:
                    shutil.copyfileobj(src, dst)
    except (zipfile.BadZipFile, zlib.error, EOFError) as exc:
        raise ArchiveError([f"{what}: corrupt archive ({' '.join(str(exc).split())})"]) from None
    return dest
