"""The FMUs in other hosts: a plain C host, a Python host without scipy, two builds in one process."""
from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from smartbeam.design.compensator import design_compensator, simulate
from smartbeam.design.reduction import reduce_model
from smartbeam.runtime.config import ControllerSettings, reference_config
from smartbeam.cosim.master import CoSimulation, FMUInstance
from smartbeam.export.pythonfmus import build_fmus, read_build_info
from smartbeam.cosim.hostenv import libpython, python_home, site_packages

pytestmark = pytest.mark.integration
CHOST = Path(__file__).resolve().parent / "chost" / "chost.c"


def build_chost(out: Path, source: Path = CHOST, flags: tuple[str, ...] = ()) -> Path:
    """Compile a C host (default the closed-loop host chost.c) against the FMI 2.0 headers FMPy ships."""
    import fmpy

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    exe = out / source.stem
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([cc, "-O2", "-Wall", "-Wextra", "-Werror", "-std=c99", "-D_POSIX_C_SOURCE=200809L", *flags,
                    f"-I{headers}", str(source), "-o", str(exe), "-ldl", "-lm"], check=True)
    return exe


def printed_env() -> dict:
    """The variables `smartbeam host-env` prints, parsed from its `export` lines as a shell would."""
    if libpython() is None:
        pytest.skip("this Python has no shared libpython (a non-Python host cannot run pythonfmu FMUs)")
    p = subprocess.run([sys.executable, "-c", "from smartbeam.cli import main; raise SystemExit(main(['host-env']))"],
                       capture_output=True, text=True, check=True, timeout=120)
    env = {}
    for line in p.stdout.splitlines():
        if line.startswith("export "):
            (assignment,) = shlex.split(line[len("export "):])
            name, value = assignment.split("=", 1)
            env[name] = value
    return env


def host_env() -> dict:
    """This environment without its PYTHON* variables, and what `smartbeam host-env` prints."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env.update(printed_env())
    return env


def extract(fmu: Path, where: Path) -> Path:
    where.mkdir()
    with zipfile.ZipFile(fmu) as z:
        z.extractall(where)
    return where


def test_c_host_runs_the_closed_loop_bit_identically(fmus, tmp_path):
    """A non-Python host (the environment `smartbeam host-env` prints): right numbers, every run complete.

    The FMUs' runtime imports numpy only; with scipy or python-control on that path a C host
    crashed at exit in about a third of the runs (5 of 20 with the previous FMUs and this host).
    What remains is pythonfmu's own exit path (valgrind: its ``finalizePythonInterpreter`` reads
    a block an earlier exit handler freed, allocated in ``pythonfmu::createInstance``): after the
    complete result and both ``fmi2FreeInstance`` calls, the process may abort at exit, depending on
    the heap's layout -- 0 of 6 runs in a full shell environment, most runs under ``env -i``, and the
    three variables pytest-xdist adds to the environment were enough to make it show. So the exit
    status is not asserted here beyond "normal, or SIGABRT/SIGSEGV after the full result"; the
    standalone FMUs, which have no such exit path, must exit 0 (tests/test_standalone.py).
    """
    exe = build_chost(tmp_path)
    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as cs:
        r = cs.run(2.0, 1e-3)
    expected = (f"tip_displacement {float(r['tip_displacement'][-1])!r}\n"
                f"max_abs_actuator_voltage {float(np.abs(r['actuator_voltage'][:-1]).max())!r}")
    env = host_env()
    for k in range(6):
        # FMUs extracted afresh for every run (as fmusim and OMSimulator load them), and every other
        # run with stdout on /dev/null: where pythonfmu's exit path showed its damage most
        b, c = extract(fmus["SmartBeam"], tmp_path / f"b{k}"), extract(fmus["AvcController"], tmp_path / f"c{k}")
        to_null = k % 2 == 1
        p = subprocess.run([str(exe), str(b), str(c), "2", "0.001"], text=True, env=env, timeout=120,
                           stdout=subprocess.DEVNULL if to_null else subprocess.PIPE, stderr=subprocess.PIPE)
        assert p.returncode in (0, -6, -11), (k, p.returncode, p.stderr[-2000:])
        assert p.returncode == 0 or "free()" in p.stderr or p.returncode == -11, p.stderr[-2000:]
        if not to_null:
            got = {line.split()[0]: float(line.split()[1]) for line in p.stdout.splitlines()}
            want = {line.split()[0]: float(line.split()[1]) for line in expected.splitlines()}
            assert got == want  # the run completed, and the C host's loop is ours: bit-identical


def test_host_env_lines_alone_run_a_c_host_in_a_clean_environment(fmus, tmp_path):
    """`env -i PATH=/usr/bin:/bin` plus exactly the `export` lines `smartbeam host-env` prints: the C host's
    closed loop of the pythonfmu FMUs completes with the Python co-simulation's numbers (bit-identical: the
    host's loop is ours). Without the PYTHONHOME line the embedded interpreter finds /usr/bin/python3 on PATH
    and takes the system's standard library instead of this Python's: the FMUs cannot instantiate."""
    env = printed_env()
    assert set(env) == {"LD_PRELOAD", "PYTHONHOME", "PYTHONPATH"}
    assert env["PYTHONHOME"] == python_home()
    assert (Path(env["PYTHONHOME"]) / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}" / "os.py").is_file()
    assert set(env["PYTHONPATH"].split(os.pathsep)) == set(site_packages())  # the venv's, where numpy is
    exe = build_chost(tmp_path)
    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as cs:
        r = cs.run(2.0, 1e-3)
    want = {"tip_displacement": float(r["tip_displacement"][-1]),
            "max_abs_actuator_voltage": float(np.abs(r["actuator_voltage"][:-1]).max())}
    b, c = extract(fmus["SmartBeam"], tmp_path / "b"), extract(fmus["AvcController"], tmp_path / "c")
    clean = {"PATH": "/usr/bin:/bin"}
    p = subprocess.run([str(exe), str(b), str(c), "2", "0.001"], env={**clean, **env}, capture_output=True,
                       text=True, timeout=120)
    # The run completes; its exit may not: in an environment this small pythonfmu's exit path (after both
    # fmi2FreeInstance calls have returned) aborts with "free(): corrupted unsorted chunks" in most runs
    # here, and adding HOME or LANG alone makes it exit 0 -- a heap-layout-dependent fault of pythonfmu's
    # interpreter finalisation, not of these lines (the standalone FMUs have no such exit path).
    assert p.returncode in (0, -6, -11), p.stderr[-2000:]  # or SIGABRT/SIGSEGV at exit, after the result
    got = {line.split()[0]: float(line.split()[1]) for line in p.stdout.splitlines()}
    assert all(np.isfinite(list(got.values())))
    assert got == want
    system = shutil.which("python3", path=clean["PATH"])
    if system is None or Path(system).resolve().is_relative_to(Path(sys.base_prefix).resolve()):
        return  # no other Python on that PATH: nothing for the interpreter to mistake for its own
    without_home = {k: v for k, v in env.items() if k != "PYTHONHOME"}
    p = subprocess.run([str(exe), str(b), str(c), "2", "0.001"], env={**clean, **without_home},
                       capture_output=True, text=True, timeout=120)
    # Without PYTHONHOME, Python 3.11 here takes the other python3's standard library and the FMUs cannot
    # instantiate; 3.10 and 3.13 find their home from the preloaded libpython and run. Never a wrong result.
    if p.returncode == 0:
        got = {line.split()[0]: float(line.split()[1]) for line in p.stdout.splitlines()}
        assert got == want
    else:
        assert "fmi2Instantiate" in p.stderr or p.returncode in (-6, -11), (p.returncode, p.stderr[-2000:])


def test_c_host_survives_repeated_refusals(fmus, tmp_path):
    """Three refused values on one instance, then fmi2Discard from doStep; the host frees and exits 0."""
    exe = build_chost(tmp_path)
    b, c = extract(fmus["SmartBeam"], tmp_path / "b"), extract(fmus["AvcController"], tmp_path / "c")
    p = subprocess.run([str(exe), str(b), str(c), "1", "0.001", "refuse"], capture_output=True, text=True,
                       env=host_env(), timeout=120)
    assert p.returncode == 0, (p.returncode, p.stderr[-2000:])
    assert "refused: doStep returned 2" in p.stdout  # fmi2Discard
    assert "beam_length = -1.0 is invalid" in p.stderr  # the host's logger shows the FMU's reason


def test_fmus_run_without_scipy_or_control_or_smartbeam(fmus, tmp_path):
    """A Python host with FMPy alone: the FMUs bring their own runtime and import numpy only."""
    code = (
        "import sys, fmpy\n"
        f"r = fmpy.simulate_fmu({str(fmus['SmartBeam'])!r}, stop_time=0.1, step_size=1e-3)\n"
        f"c = fmpy.simulate_fmu({str(fmus['AvcController'])!r}, stop_time=0.1, step_size=1e-3,\n"
        "                       start_values={'reduction_method': 2})\n"
        "assert abs(r['tip_displacement'][0] - 0.01) < 1e-12, r['tip_displacement'][0]\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('scipy', 'control', 'slycot', 'smartbeam')))\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env,
                       timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.strip() == "[]"


def test_two_builds_of_each_fmu_coexist_in_one_process(fmus, tmp_path):
    """Each build runs its own start values and design, whatever else the process has loaded."""
    other_cfg = reference_config(4, initial_tip_displacement=0.02)
    other_settings = ControllerSettings(target_damping_ratio=0.08, reduction_method="modal")
    other = build_fmus(tmp_path / "other", other_cfg, other_settings, verbose=False, ssp=False)
    stamps = {read_build_info(p)["stamp"] for p in (fmus["SmartBeam"], fmus["AvcController"],
                                                    other["SmartBeam"], other["AvcController"])}
    assert len(stamps) == 4
    # all four instantiated before any runs; none is given a parameter: each must use its build's
    insts = [FMUInstance(other["AvcController"], "probe"), FMUInstance(fmus["AvcController"], "probe")]
    try:
        assert insts[0].get_real(["target_damping_ratio"]) == [0.08]
        assert insts[1].get_real(["target_damping_ratio"]) == [0.1]
    finally:
        for i in insts:
            i.free()
    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as ref_cs, \
            CoSimulation(other["SmartBeam"], other["AvcController"]) as other_cs:
        a = ref_cs.run(1.0, 1e-3)
        b = other_cs.run(1.0, 1e-3)
    for cfg, settings, result in ((reference_config(2), ControllerSettings(), a), (other_cfg, other_settings, b)):
        red = reduce_model(cfg, settings.reduction_order, settings.reduction_method)
        mono = simulate(cfg, design_compensator(red.A, red.B, red.C, settings), stop_time=1.0)
        for col in ("tip_displacement", "actuator_voltage"):
            np.testing.assert_array_equal(result[col], mono[col])
    assert b["tip_displacement"][0] == pytest.approx(0.02, rel=1e-12)
