"""The standalone FMUs' Windows binaries: cross-compiled with MinGW-w64 and run under Wine.

Every standalone FMU carries ``binaries/win64/*.dll`` when Debian's ``gcc-mingw-w64-x86-64`` is
installed at build time. Here the project's C hosts (``tests/chost``) are cross-compiled too and run
the DLLs under Wine (Debian's ``wine64``): the closed loop must equal the linux64 binaries' to 1e-12
of range, refusals included, and the FMI checks of ``fmucheck.c`` (states, serialisation, refused
calls, no allocation in a step) must all pass. ``.ci/run`` installs both packages (it runs as root on
Debian); elsewhere these tests skip and say which is missing
(``apt-get install gcc-mingw-w64-x86-64 wine64``).
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import fmpy
import numpy as np
import pytest

from smartbeam.cosim.master import CoSimulation
from smartbeam.export.pythonfmus import build_fmus, build_records
from smartbeam.export.standalone import MODEL_IDENTIFIERS, build_standalone, find_compiler
from smartbeam.runtime.config import SmartBeamConfig, reference_config
from test_hosts import build_chost, extract

MINGW = shutil.which("x86_64-w64-mingw32-gcc")
OBJDUMP = shutil.which("x86_64-w64-mingw32-objdump")
WINE = shutil.which("wine64") or shutil.which("wine")
CHOST = Path(__file__).resolve().parent / "chost"
HEADERS = Path(fmpy.__file__).parent / "c-code"

pytestmark = [
    pytest.mark.integration,
    pytest.mark.slow,  # cross-compiled and run under Wine: the slow tier (tests/conftest.py)
    pytest.mark.skipif(find_compiler() is None, reason="no C compiler for the standalone FMUs"),
    pytest.mark.skipif(MINGW is None or OBJDUMP is None,
                       reason="MinGW-w64 is not installed (apt-get install gcc-mingw-w64-x86-64)"),
]
needs_wine = pytest.mark.skipif(WINE is None, reason="Wine is not installed (apt-get install wine64)")



def _wine_env(tmp: Path) -> dict:
    env = {"PATH": os.environ.get("PATH", ""), "WINEDEBUG": "-all", "HOME": os.environ.get("HOME", str(tmp))}
    if "WINEPREFIX" in os.environ:
        env["WINEPREFIX"] = os.environ["WINEPREFIX"]
    return env


def _z(path: Path) -> str:
    """A Linux path as Wine's Windows programs see it (the Z: drive is the root)."""
    return "Z:" + str(path.resolve())


def _cross_compile(source: Path, out: Path) -> Path:
    subprocess.run([MINGW, "-O2", "-Wall", "-Wextra", "-Werror", "-std=c99", f"-I{HEADERS}", str(source), "-o",
                    str(out), "-lm"], check=True)
    return out


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("win")
    fmus = build_fmus(out, verbose=False, ssp=False, standalone=True)
    cfg = SmartBeamConfig.from_parameters({**reference_config(2).to_parameters(), "initial_tip_displacement": 0.02})
    other = build_standalone(tmp_path_factory.mktemp("win_other"), build_records(cfg), verbose=False,
                             models=("SmartBeam",), standards=("2.0",))["SmartBeam"]
    return {"SmartBeam": fmus["standalone/SmartBeam"], "AvcController": fmus["standalone/AvcController"],
            "TipForce": fmus["standalone/TipForce"], "other": other,
            **{f"fmi3/{m}": fmus[f"standalone/fmi3/{m}"] for m in ("SmartBeam", "AvcController", "TipForce")}}


def _exports_and_imports(dll: Path) -> tuple[set[str], set[str]]:
    """The names a DLL exports and the DLLs it imports, from ``objdump -p``."""
    text = subprocess.run([OBJDUMP, "-p", str(dll)], capture_output=True, text=True, check=True).stdout
    table = text.split("[Ordinal/Name Pointer] Table", 1)[1].split("\n\n", 1)[0]
    return set(re.findall(r"\]\s+(\S+)", table)), set(re.findall(r"DLL Name: (\S+)", text))


def _header_functions() -> set[str]:
    text = (HEADERS / "fmi2Functions.h").read_text()
    return set(re.findall(r"FMI2_Export\s+\w+TYPE\s+(fmi2\w+);", text))


@pytest.mark.parametrize("model", ["SmartBeam", "AvcController", "TipForce"])
def test_win64_dll_exports_exactly_the_fmi_functions(built, model, tmp_path):
    """Every function fmi2Functions.h declares (the FMUs implement Co-Simulation and Model Exchange), and no
    other symbol; no DLL beyond Windows' own."""
    d = extract(built[model], tmp_path / model)
    dll = d / "binaries" / "win64" / f"{MODEL_IDENTIFIERS[model]}.dll"
    assert dll.is_file(), sorted(p.name for p in (d / "binaries").rglob("*"))
    declared = _header_functions()
    assert len(declared) == 44  # FMI 2.0: 25 common, 9 Co-Simulation and 10 Model Exchange functions
    exports, imports = _exports_and_imports(dll)
    assert exports == declared
    # and it needs nothing beyond Windows itself: no MinGW runtime DLL at the importer
    assert {name.lower() for name in imports} <= {"kernel32.dll", "msvcrt.dll"}, imports


@pytest.mark.parametrize("model", ["SmartBeam", "AvcController", "TipForce"])
def test_fmi3_win64_dll_exports_exactly_the_fmi3_functions(built, model, tmp_path):
    """FMI 3.0's platform folder x86_64-windows: every function fmi3Functions.h declares, nothing else,
    and no DLL beyond Windows' own."""
    d = extract(built[f"fmi3/{model}"], tmp_path / model)
    dll = d / "binaries" / "x86_64-windows" / f"{MODEL_IDENTIFIERS[model]}.dll"
    assert dll.is_file(), sorted(p.name for p in (d / "binaries").rglob("*"))
    declared = set(re.findall(r"FMI3_Export\s+fmi3\w+TYPE\s+(fmi3\w+);", (HEADERS / "fmi3Functions.h").read_text()))
    assert len(declared) == 75
    exports, imports = _exports_and_imports(dll)
    assert exports == declared
    assert {name.lower() for name in imports} <= {"kernel32.dll", "msvcrt.dll"}, imports


def _program_lines(stderr: str) -> list[str]:
    """The program's stderr lines without Wine's own diagnostics ("wine: ..."). A cold start of the Wine
    server on Debian's Wine 8 printed "wine: Unhandled page fault ... starting debugger" now and then
    (reproduced after ``wineserver -k`` with a program that then ran correctly, same output and exit code):
    Wine's start-up, not the program, whose own crash would change its exit code, which is compared."""
    return [line for line in stderr.splitlines() if not line.startswith("wine: ")]


def _chost_values(text: str) -> dict[str, float]:
    return {line.split()[0]: float(line.split()[1]) for line in text.splitlines() if line.strip()}


@needs_wine
def test_wine_closed_loop_equals_linux64_and_refuses_alike(built, tmp_path):
    exe = _cross_compile(CHOST / "chost.c", tmp_path / "chost.exe")
    b = extract(built["SmartBeam"], tmp_path / "b")
    c = extract(built["AvcController"], tmp_path / "c")
    with CoSimulation(built["SmartBeam"], built["AvcController"]) as cs:  # the linux64 binaries, in FMPy
        r = cs.run(2.0, 1e-3)
    want = {"tip_displacement": float(r["tip_displacement"][-1]),
            "max_abs_actuator_voltage": float(np.abs(r["actuator_voltage"][:-1]).max())}
    ranges = {"tip_displacement": float(np.ptp(r["tip_displacement"])),
              "max_abs_actuator_voltage": float(np.ptp(r["actuator_voltage"]))}
    p = subprocess.run([WINE, str(exe), _z(b), _z(c), "2", "0.001"], env=_wine_env(tmp_path), capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    got = _chost_values(p.stdout)
    assert set(got) == set(want)
    for k in want:
        assert abs(got[k] - want[k]) <= 1e-12 * ranges[k], (k, got[k], want[k])
    # refusals: a bad beam_length is fmi2Error with the reason logged, on win64 as on linux64 (the same host,
    # compiled natively)
    native = build_chost(tmp_path)
    args = ["2", "0.001", "refuse"]
    p_win = subprocess.run([WINE, str(exe), _z(b), _z(c), *args], env=_wine_env(tmp_path), capture_output=True,
                           text=True, timeout=300)
    p_lin = subprocess.run([str(native), str(b), str(c), *args], env={}, capture_output=True, text=True, timeout=60)
    assert "beam_length = -1 refused" in p_win.stderr and "returned 3" in p_win.stderr  # 3: fmi2Error
    assert (p_win.returncode, p_win.stdout, _program_lines(p_win.stderr)) == \
        (p_lin.returncode, p_lin.stdout, p_lin.stderr.splitlines())


@needs_wine
def test_wine_runs_every_fmi_check(built, tmp_path):
    exe = _cross_compile(CHOST / "fmucheck.c", tmp_path / "fmucheck.exe")
    dirs = [_z(extract(built[m], tmp_path / m)) for m in ("SmartBeam", "AvcController", "other")]
    p = subprocess.run([WINE, str(exe), *dirs], env=_wine_env(tmp_path), capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert "FAIL" not in p.stdout
    last = p.stdout.strip().splitlines()[-1]
    n = re.fullmatch(r"fmucheck: (\d+) of (\d+) checks passed", last)
    assert n and n.group(1) == n.group(2) and int(n.group(1)) > 100, last


@needs_wine
def test_wine_runs_the_fmi3_checks_and_gives_the_linux_numbers(built, tmp_path):
    """tests/chost/fmi3check.c, cross-compiled, on the FMI 3.0 FMUs' x86_64-windows DLLs under Wine: every
    check passes (Co-Simulation and Model Exchange loops, refusals, serialised states), and the printed tip
    displacements at 1 s equal the x86_64-linux run's to 1e-12 of the release (bit for bit here)."""
    from test_hosts import build_chost

    exe = _cross_compile(CHOST / "fmi3check.c", tmp_path / "fmi3check.exe")
    dirs = [extract(built[f"fmi3/{m}"], tmp_path / m) for m in ("SmartBeam", "AvcController")]
    p_win = subprocess.run([WINE, str(exe), *(_z(d) for d in dirs)], env=_wine_env(tmp_path), capture_output=True,
                           text=True, timeout=300)
    assert p_win.returncode == 0, p_win.stdout[-3000:] + p_win.stderr[-3000:]
    assert "FAIL" not in p_win.stdout
    native = build_chost(tmp_path, CHOST / "fmi3check.c", ("-rdynamic",))
    p_lin = subprocess.run([str(native), *map(str, dirs)], env={}, capture_output=True, text=True, timeout=300)
    assert p_lin.returncode == 0, p_lin.stdout[-3000:]

    def numbers(out: str) -> dict[str, float]:
        return {line.split(":")[0]: float(line.split(":")[1]) for line in out.splitlines()
                if line.startswith(("cs tip_displacement", "me tip_displacement"))}

    win, lin = numbers(p_win.stdout), numbers(p_lin.stdout)
    assert set(win) == set(lin) == {"cs tip_displacement at 1 s", "me tip_displacement at 1 s"}
    for k in lin:
        assert abs(win[k] - lin[k]) <= 1e-12 * 0.02, (k, win[k], lin[k])
    checked = [line for line in p_win.stdout.splitlines() if line.startswith("ok ")]
    assert len(checked) >= 15 and p_win.stdout.strip().splitlines()[-1].startswith("fmi3check: ")
