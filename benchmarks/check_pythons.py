"""The regression of FMU outputs on every Python the package claims (3.10-3.13).

    python benchmarks/check_pythons.py [--pythons 3.10 3.11 3.12 3.13] [--venvs DIR] [--tests] [--docs]

For each Python found (``pythonX.Y`` on the PATH, or under pyenv), makes a
virtual environment, installs the project with its test extras (optional ones
without a release for that Python are skipped by their markers), builds the FMUs
and runs ``smartbeam regress`` against the references shipped with the package.
Prints one line per Python: the versions of numpy, scipy and python-control,
the largest deviation of any signal, the closed loops' measured round-off
sensitivity, and pass/fail. With ``--tests``, also the README's test command
(``python -m pytest``) in a fresh clone of this checkout's committed HEAD, in a
fresh virtual environment: its summary line and exit code. With ``--docs``, writes the table to
``docs/_generated/check_pythons.md`` (stamped with the machine and the commit), which the documentation
includes: the table there is this script's output, never typed by hand.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def find_python(version: str) -> str | None:
    """An interpreter of ``version`` that runs (a pyenv shim of another version does not)."""
    candidates = [shutil.which(f"python{version}")]
    pyenv = Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv")) / "versions"
    candidates += [str(d / "bin" / "python") for d in sorted(pyenv.glob(f"{version}.*"), reverse=True)]
    for exe in filter(None, candidates):
        probe = subprocess.run([exe, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
                               capture_output=True, text=True)
        if probe.returncode == 0 and probe.stdout.strip() == version:
            return exe
    return None


def run_tests(exe: str) -> str:
    """The README's test command on a fresh clone of HEAD with a fresh venv of ``exe``: pytest's last line."""
    with tempfile.TemporaryDirectory(prefix="smartbeam_clone_") as tmp:
        clone = Path(tmp) / "smartbeam"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        venv = clone / ".venv"
        subprocess.run([exe, "-m", "venv", str(venv)], check=True)
        subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "-e", ".[test]"], cwd=clone,
                       check=True)
        r = subprocess.run([str(venv / "bin" / "python"), "-m", "pytest", "-q", "-p", "no:cacheprovider"], cwd=clone,
                           capture_output=True, text=True)
        lines = r.stdout.strip().splitlines() or ["(no output)"]
        failed = [ln for ln in lines if ln.startswith(("FAILED", "ERROR"))]
        return f"exit {r.returncode}: {lines[-1]}" + "".join(f"\n    {ln}" for ln in failed)


def write_docs(rows, pythons) -> None:
    """The table as Markdown in docs/_generated/check_pythons.md."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import _docs

    lines = ["| Python | numpy | scipy | python-control | largest deviation / range | round-off sensitivity "
             "| regress |",
             "|---|---|---|---|---|---|---|"]
    for versions, dev, sens, result in rows:
        if dev == "not installed":
            lines.append(f"| {versions} | not installed | | | | | |")
        else:
            lines.append("| " + " | ".join([*versions.split(), dev, sens, result]) + " |")
    _docs.write("check_pythons", "\n".join(lines), "python benchmarks/check_pythons.py --pythons "
                + " ".join(pythons) + " --docs")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pythons", nargs="+", default=["3.10", "3.11", "3.12", "3.13"])
    ap.add_argument("--venvs", help="where to keep the virtual environments (default: a temporary folder)")
    ap.add_argument("--tests", action="store_true", help="also run the README's test command on a fresh clone")
    ap.add_argument("--docs", action="store_true", help="write the table to docs/_generated/check_pythons.md")
    args = ap.parse_args(argv)
    base = Path(args.venvs) if args.venvs else Path(tempfile.mkdtemp(prefix="smartbeam_pythons_"))
    rows = []
    for version in args.pythons:
        exe = find_python(version)
        if exe is None:
            rows.append((version, "not installed", "", ""))
            continue
        venv = base / f"py{version}"
        if not (venv / "bin" / "python").is_file():
            subprocess.run([exe, "-m", "venv", str(venv)], check=True)
        py = str(venv / "bin" / "python")
        subprocess.run([py, "-m", "pip", "install", "-q", "--upgrade", "pip"], check=True)
        subprocess.run([py, "-m", "pip", "install", "-q", "-e", f"{ROOT}[test]"], check=True)
        versions = subprocess.run([py, "-c", "import sys, numpy, scipy, control; print(sys.version.split()[0], "
                                   "numpy.__version__, scipy.__version__, control.__version__)"],
                                  capture_output=True, text=True, check=True).stdout.strip()
        with tempfile.TemporaryDirectory() as tmp:
            r = subprocess.run([str(venv / "bin" / "smartbeam"), "regress", "--fmu-dir", str(Path(tmp) / "fmus")],
                               capture_output=True, text=True)
        devs = [float(m) for m in re.findall(r"\s(\d\.\d\de[-+]\d\d)\s+\S+\s+(?:pass|FAIL)", r.stdout)]
        sens = re.search(r"at most (\S+) of range", r.stdout)
        rows.append((versions, f"{max(devs):.1e}" if devs else "-", sens.group(1) if sens else "-",
                     "pass" if r.returncode == 0
                     else f"FAIL ({r.returncode}) " + (r.stderr.strip().splitlines() or [""])[-1]))
        print(f"{versions}: {rows[-1][1:]}", flush=True)
        if args.tests:
            print(f"{versions}: tests: {run_tests(exe)}", flush=True)
    print("\nPython numpy scipy control | largest deviation / range | round-off sensitivity | regress")
    for row in rows:
        print(" | ".join(row))
    if args.docs:
        write_docs(rows, args.pythons)
    return 0 if all(r[3] == "pass" for r in rows if r[1] != "not installed") else 1


if __name__ == "__main__":
    sys.exit(main())
