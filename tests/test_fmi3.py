"""The standalone FMUs as FMI 3.0: the same blocks, names, units and value references, FMI 3.0's types.

References: the FMI 2.0 standalone FMUs of the same build records (the FMI 3.0 ones share their core
and model files, so Co-Simulation must give the same bits); the FMI 3.0 standard (sections 2.2 and 4)
for the types, the independent variable and the calling sequences; FMPy's validation.
"""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Slave
from fmpy.fmi1 import FMICallException

from smartbeam.cosim.master import CoSimulation
from smartbeam.export.pythonfmus import build_records
from smartbeam.export.records import validate
from smartbeam.export.standalone import FMI3_DIR, MODEL_IDENTIFIERS, build_standalone, find_compiler
from smartbeam.runtime.config import reference_config
from smartbeam.runtime.interface import INTERFACES

pytestmark = [pytest.mark.integration,
              pytest.mark.skipif(find_compiler() is None, reason="no C compiler to build the standalone FMUs")]
MODELS = ("SmartBeam", "AvcController", "TipForce")
H = 1e-3


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """Both standards of the reference case's three FMUs (the other patch position shares every line of C:
    tests/test_model_exchange.py runs both through Model Exchange)."""
    return build_standalone(tmp_path_factory.mktemp("fmi3"), build_records(reference_config(2)), verbose=False,
                            windows=False)


def _slave(path: Path, name: str, tmp: Path):
    md = read_model_description(str(path))
    s = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path), str(tmp / name)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate()
    return s, {v.name: v.valueReference for v in md.modelVariables}


def _fmi3_closed_loop(built, tmp: Path, stop: float, enabled: bool = True):
    """Our master's loop (sensor and command exchanged at every step, then both step) over FMPy's FMI 3.0
    calls: the tip displacement and the command at t_0 .. t_n."""
    b, bv = _slave(built[f"{FMI3_DIR}/SmartBeam"], "beam", tmp)
    c, cv = _slave(built[f"{FMI3_DIR}/AvcController"], "ctrl", tmp)
    try:
        c.setBoolean([cv["enabled"]], [enabled])
        for s in (b, c):
            s.enterInitializationMode(startTime=0.0)
            s.exitInitializationMode()
        w, u = [b.getFloat64([bv["tip_displacement"]])[0]], [c.getFloat64([cv["actuator_voltage"]])[0]]
        for k in range(int(round(stop / H))):
            c.setFloat64([cv["sensor_voltage"]], b.getFloat64([bv["sensor_voltage"]]))
            b.setFloat64([bv["actuator_voltage"]], c.getFloat64([cv["actuator_voltage"]]))
            b.doStep(k * H, H)
            c.doStep(k * H, H)
            w.append(b.getFloat64([bv["tip_displacement"]])[0])
            u.append(c.getFloat64([cv["actuator_voltage"]])[0])
        assert b.getFloat64([bv["time"]]) == [stop]  # the independent variable
        return np.array(w), np.array(u)
    finally:
        for s in (b, c):
            s.terminate()
            s.freeInstance()


def test_fmi3_fmus_validate_and_declare_the_same_variables(built):
    """FMPy finds no problem; every variable of the FMI 2.0 FMU is there with its value reference,
    causality, variability, unit, description and start; choices are Enumerations with the items' names,
    integers Int32, reals Float64; `time` is the independent variable; the sources are in buildDescription."""
    for model in MODELS:
        fmu3, fmu2 = built[f"{FMI3_DIR}/{model}"], built[model]
        assert validate(fmu3) == [], model
        md3, md2 = read_model_description(str(fmu3)), read_model_description(str(fmu2))
        assert md3.fmiVersion == "3.0" and md3.coSimulation and md3.modelExchange
        assert md3.coSimulation.modelIdentifier == MODEL_IDENTIFIERS[model]
        v3 = {v.name: v for v in md3.modelVariables}
        (time,) = [v for v in md3.modelVariables if v.causality == "independent"]
        assert (time.name, time.type) == ("time", "Float64")
        for v in md2.modelVariables:
            w = v3[v.name]
            assert (w.valueReference, w.causality, w.variability, w.description) == \
                (v.valueReference, v.causality, v.variability, v.description), v.name
            spec = next((s for s in INTERFACES[model] if s.name == v.name), None)
            want = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}[v.type]
            if spec is not None and spec.type == "Enumeration":
                want = "Enumeration"
                assert [i.name for i in w.declaredType.items] == list(spec.items)
            assert w.type == want, v.name
            if v.type == "Real":
                assert w.unit == v.unit and (w.start is None) == (v.start is None)
                if v.start is not None:
                    assert float(w.start) == float(v.start)
        with __import__("zipfile").ZipFile(fmu3) as z:
            build = z.read("sources/buildDescription.xml").decode()
            assert "fmi3.c" in build and "core.c" in build and "model_data.c" in build
            assert {n.split("/")[1] for n in z.namelist() if n.startswith("binaries/")} >= {"x86_64-linux"}


def test_fmi3_cosimulation_is_the_fmi2_one_bit_for_bit(built, tmp_path):
    """Closed and open loop over 10 s: the FMI 3.0 FMUs give exactly the FMI 2.0 FMUs' numbers."""
    with CoSimulation(built["SmartBeam"], built["AvcController"]) as cs:
        closed, open_ = cs.run(10.0, H), cs.run(10.0, H, controller_parameters={"enabled": False})
    w, u = _fmi3_closed_loop(built, tmp_path / "c", 10.0)
    np.testing.assert_array_equal(w, closed["tip_displacement"])
    np.testing.assert_array_equal(u, closed["actuator_voltage"])
    assert np.abs(u).max() > 1.0
    w, u = _fmi3_closed_loop(built, tmp_path / "o", 10.0, enabled=False)
    np.testing.assert_array_equal(w, open_["tip_displacement"])
    assert not u.any()


def test_fmi3_model_exchange_is_the_fmi2_one(built):
    """FMPy's CVode on the FMI 3.0 beam (Model Exchange) gives the FMI 2.0 beam's run exactly, and the
    Co-Simulation release within 1e-7 of range (tests/test_model_exchange.py has the FMI 2.0 side)."""
    kw = dict(fmi_type="ModelExchange", stop_time=10.0, output_interval=H, relative_tolerance=1e-10,
              output=["tip_displacement", "sensor_voltage"])
    r3 = simulate_fmu(str(built[f"{FMI3_DIR}/SmartBeam"]), **kw)
    r2 = simulate_fmu(str(built["SmartBeam"]), **kw)
    for f in ("tip_displacement", "sensor_voltage"):
        np.testing.assert_array_equal(r3[f], r2[f])
    cs = simulate_fmu(str(built[f"{FMI3_DIR}/SmartBeam"]), fmi_type="CoSimulation", stop_time=10.0,
                      output_interval=H, output=["tip_displacement"])
    assert np.abs(r3["tip_displacement"] - cs["tip_displacement"]).max() <= 1e-7 * np.ptp(cs["tip_displacement"])


def test_fmi3_refusals_keep_the_state_and_states_restore(built, tmp_path):
    """fmi3Error with the state kept for a structural parameter and an out-of-range choice, fmi3Discard for
    a controller step that passes a sample and ends off its grid; a serialised FMU state restores a run bit
    for bit; fmi3Reset gives the first run again."""
    b, bv = _slave(built[f"{FMI3_DIR}/SmartBeam"], "beam", tmp_path)
    c, cv = _slave(built[f"{FMI3_DIR}/AvcController"], "ctrl", tmp_path)
    try:
        with pytest.raises(FMICallException, match=r"status 3 \(error\)"):
            b.setFloat64([bv["beam_length"]], [0.5])
        with pytest.raises(FMICallException, match=r"status 3 \(error\)"):
            c.setInt64([cv["control_law"]], [9])
        assert c.getInt64([cv["control_law"]]) == [1] and b.getFloat64([bv["beam_length"]]) == [0.3]
        for s in (b, c):
            s.enterInitializationMode(startTime=0.0)
            s.exitInitializationMode()
        with pytest.raises(FMICallException, match=r"status 2 \(discard\)"):
            c.doStep(0.0, 1.5e-3)
        c.doStep(0.0, H)  # the state was kept: the good step goes on from t = 0

        def run(n):
            out = []
            for _ in range(n):
                t = b.getFloat64([bv["time"]])[0]
                b.setFloat64([bv["actuator_voltage"]], [5.0 * np.sin(40.0 * t)])
                b.doStep(t, H)
                out.append(b.getFloat64([bv["tip_displacement"]])[0])
            return out

        run(100)
        state = b.serializeFMUState(b.getFMUState())
        first = run(200)
        b.setFMUState(b.deserializeFMUState(state))
        assert run(200) == first
        b.reset()
        b.enterInitializationMode(startTime=0.0)
        b.exitInitializationMode()
        fresh = run(300)
        b.reset()
        b.enterInitializationMode(startTime=0.0)
        b.exitInitializationMode()
        assert run(300) == fresh and fresh[100:] == first
    finally:
        for s in (b, c):
            s.freeInstance()


def test_fmi3_functions_are_prefixable_and_exported_exactly(built, tmp_path):
    """The library exports exactly the functions fmi3Functions.h declares; with FMI3_FUNCTION_PREFIX the
    three FMUs' sources link into one binary."""
    import fmpy

    declared = set(re.findall(r"FMI3_Export\s+fmi3\w+TYPE\s+(fmi3\w+);",
                              (Path(fmpy.__file__).parent / "c-code" / "fmi3Functions.h").read_text()))
    assert len(declared) == 75
    cc = shutil.which("cc") or shutil.which("gcc")
    objects = []
    for model in MODELS:
        d = Path(extract(str(built[f"{FMI3_DIR}/{model}"]), str(tmp_path / model)))
        (lib,) = (d / "binaries" / "x86_64-linux").glob("*.so")
        out = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True, text=True, check=True)
        assert {line.split()[-1] for line in out.stdout.splitlines() if " T " in line} == declared
        for src in sorted((d / "sources").glob("*.c")):
            obj = tmp_path / f"{model}_{src.stem}.o"
            subprocess.run([cc, "-std=c99", "-O2", "-fPIC", "-Wall", "-Wextra", "-pedantic", "-Werror", "-c",
                            f"-DFMI3_FUNCTION_PREFIX={model}_", f"-I{d / 'sources'}", str(src), "-o", str(obj)],
                           check=True)
            objects.append(str(obj))
    subprocess.run([cc, "-shared", *objects, "-o", str(tmp_path / "all.so"), "-lm"], check=True)


@pytest.mark.parametrize("sanitize", [False, pytest.param(True, marks=pytest.mark.slow)],
                         ids=["plain", "asan-ubsan"])
def test_fmi3_checks_in_a_c_host(built, tmp_path, sanitize):
    """tests/chost/fmi3check.c: Co-Simulation and Model Exchange closed loops that agree, exact time events,
    no heap allocation in either loop (the host's malloc family interposed and counted; the plain build),
    refusals that keep the state, serialised states, reset -- also with host and FMUs built with
    -fsanitize=address,undefined (leak detection on)."""
    from smartbeam.export.standalone import compile_sources
    from test_hosts import build_chost

    san = ("-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-fno-sanitize-recover=all", "-g")
    exe = build_chost(tmp_path, Path(__file__).resolve().parent / "chost" / "fmi3check.c",
                      san if sanitize else ("-rdynamic",))
    dirs = []
    for model in ("SmartBeam", "AvcController"):
        d = Path(extract(str(built[f"{FMI3_DIR}/{model}"]), str(tmp_path / model)))
        if sanitize:
            (lib,) = (d / "binaries" / "x86_64-linux").glob("*.so")
            compile_sources(d / "sources", model, lib, extra=list(san), fmi_version="3.0")
        dirs.append(str(d))
    env = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0", "UBSAN_OPTIONS": "print_stacktrace=1"}
    p = subprocess.run([str(exe), *dirs], env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert "FAIL" not in p.stdout
    last = p.stdout.strip().splitlines()[-1]
    assert last.startswith("fmi3check: ") and last.split()[1] == last.split()[3], last
    if not sanitize:
        assert "ok no heap allocation in the Model Exchange loop" in p.stdout
    assert "runtime error" not in p.stderr and "AddressSanitizer" not in p.stderr and "LeakSanitizer" not in p.stderr


def test_fmi3_directional_derivatives_are_the_fmi2_ones(built, tmp_path):
    """fmi3GetDirectionalDerivative of the beam equals fmi2GetDirectionalDerivative for the same seed (the
    FMI 2.0 side is checked against difference quotients in tests/test_model_exchange.py)."""
    from fmpy.fmi2 import FMU2Model
    from fmpy.fmi3 import FMU3Model

    results = []
    for key, cls in ((f"{FMI3_DIR}/SmartBeam", FMU3Model), ("SmartBeam", FMU2Model)):
        md = read_model_description(str(built[key]))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        m = cls(guid=md.guid, unzipDirectory=extract(str(built[key]), str(tmp_path / key.replace("/", "_"))),
                modelIdentifier=md.modelExchange.modelIdentifier, instanceName="beam")
        m.instantiate()
        try:
            if cls is FMU3Model:
                m.enterInitializationMode(startTime=0.0)
            else:
                m.setupExperiment(startTime=0.0)
                m.enterInitializationMode()
            m.exitInitializationMode()
            unknowns = [d.variable.valueReference for d in md.derivatives] + [vr["sensor_voltage"]]
            knowns = [d.variable.derivative.valueReference for d in md.derivatives] + [vr["actuator_voltage"],
                                                                                      vr["tip_force"]]
            seeds = list(np.linspace(-1.0, 1.0, len(knowns)))
            results.append(list(m.getDirectionalDerivative(unknowns, knowns, seeds)))
        finally:
            m.freeInstance()
    assert results[0] == results[1] and all(results[0])  # every derivative and the sensor move
