"""The standalone FMUs' Model Exchange interface: the same ODE whose exact ZOH Co-Simulation steps.

References: the Co-Simulation runs of the same FMUs (exact zero-order hold of the modal ODE, checked
against the Python model in tests/test_standalone.py); the bound 1e-7 of range with CVode at relative
tolerance 1e-10 over 10 s is the issue's (measured here: ~1e-8 open loop, ~3e-8 closed loop); the FMI
2.0 standard (section 3) for the calling sequence, the event iteration and time events.
"""
from __future__ import annotations

import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Model

from smartbeam.cosim.master import CoSimulation
from smartbeam.cosim.modelexchange import run_model_exchange
from smartbeam.export.pythonfmus import build_records
from smartbeam.export.standalone import build_standalone, compile_sources, find_compiler
from smartbeam.runtime.config import reference_config
from smartbeam.runtime.source import burst
from test_hosts import build_chost, extract

pytestmark = [pytest.mark.integration,
              pytest.mark.skipif(find_compiler() is None, reason="no C compiler to build the standalone FMUs")]
CHOST_DIR = Path(__file__).resolve().parent / "chost"
SIGNALS = ("tip_displacement", "tip_velocity", "sensor_voltage", "actuator_voltage")
H, STOP, RTOL = 1e-3, 10.0, 1e-10


@pytest.fixture(scope="module", params=[2, pytest.param(4, marks=pytest.mark.slow)], ids=["element2", "element4"])
def both_patches(request, tmp_path_factory):
    """The standalone FMUs with the patch on element 2 (the reference) or 4 of the 4-element beam, and their
    Co-Simulation runs (closed and open loop) by our master."""
    records = build_records(reference_config(request.param))
    fmus = build_standalone(tmp_path_factory.mktemp(f"me{request.param}"), records, verbose=False, windows=False,
                            standards=("2.0",))
    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as cs:
        closed = cs.run(STOP, H)
        open_ = cs.run(STOP, H, controller_parameters={"enabled": False})
    return {**fmus, "closed": closed, "open": open_}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The reference case's FMUs, for the checks that do not depend on the patch position."""
    return build_standalone(tmp_path_factory.mktemp("me_ref"), build_records(), verbose=False, windows=False,
                            standards=("2.0",))


def _deviation(a, b, signals=SIGNALS) -> float:
    return max(float(np.max(np.abs(a[s] - b[s]))) / (float(np.ptp(b[s])) or 1.0) for s in signals)


def _initialised(fmu: Path, name: str, tag: str, start_time: float = 0.0):
    """``fmu`` extracted beside itself (``.tag``) and instantiated for Model Exchange through FMPy, out of
    initialization mode (in the initial event mode): the instance, its model description and value
    references by name."""
    md = read_model_description(str(fmu))
    d = extract(fmu, Path(f"{fmu}.{tag}"))
    m = FMU2Model(guid=md.guid, unzipDirectory=str(d), modelIdentifier=md.modelExchange.modelIdentifier,
                  instanceName=name)
    m.instantiate()
    try:
        m.setupExperiment(startTime=start_time)
        m.enterInitializationMode()
        m.exitInitializationMode()
    except Exception:
        m.freeInstance()
        raise
    return m, md, {v.name: v.valueReference for v in md.modelVariables}


def test_open_loop_in_fmpy_model_exchange_equals_cosimulation(both_patches):
    """FMPy's simulate_fmu(fmi_type="ModelExchange") with CVode: the 1 cm release within 1e-7 of range."""
    r = simulate_fmu(str(both_patches["SmartBeam"]), fmi_type="ModelExchange", stop_time=STOP, output_interval=H,
                     relative_tolerance=RTOL, output=list(SIGNALS[:3]))
    ref = both_patches["open"]
    np.testing.assert_allclose(r["time"], ref["time"], rtol=0, atol=1e-9)
    assert _deviation(r, ref, SIGNALS[:3]) <= 1e-7
    assert np.ptp(ref["tip_displacement"]) > 0.019  # the release itself: +-1 cm


def test_closed_loop_in_model_exchange_equals_cosimulation(both_patches):
    """CVode integrates the beam, the controller's samples are its time events: the closed loop within 1e-7
    of range (the controller sees the same samples, so no saturation switches elsewhere)."""
    r = run_model_exchange(both_patches["SmartBeam"], both_patches["AvcController"], stop_time=STOP, output_interval=H,
                           relative_tolerance=RTOL)
    ref = both_patches["closed"]
    assert np.abs(ref["actuator_voltage"]).max() > 1.0
    assert _deviation(r, ref) <= 1e-7


def test_source_burst_in_model_exchange_equals_cosimulation(built):
    """A constant 0.5 N from 0.125 s to 0.375 s (edges on the step grid, where the held force of Co-Simulation
    is the force itself): the source's window edges are time events; closed loop within 1e-6 of range over
    2 s (measured 1.9e-7: CVode restarts at the edges of a step load)."""
    params = {"amplitude": 0.5, "start_time": 0.125, "duration": 0.25}
    assert round(0.375 / H) * H == 0.125 + 0.25 and round(0.125 / H) * H == 0.125
    r = run_model_exchange(built["SmartBeam"], built["AvcController"], built["TipForce"], stop_time=2.0,
                           output_interval=H, relative_tolerance=RTOL, source_parameters=params)
    with CoSimulation(built["SmartBeam"], built["AvcController"]) as cs:
        ref = cs.run(2.0, H, tip_force=burst(**params))
    assert np.abs(ref["tip_displacement"][100:400]).max() > 0.001  # the force moves the beam
    assert _deviation(r, ref) <= 1e-6


def test_controller_time_events_are_exactly_its_sample_instants(built):
    """nextEventTime is k T bit for bit (a product, no running sum) for 10^4 samples, an event that is no
    sample instant changes nothing, and the command is the Co-Simulation one at every instant."""
    fmu, md, vr = _initialised(built["AvcController"], "ctrl", "x")
    try:
        T = fmu.getReal([vr["sample_period"]])[0]
        y = lambda t: 0.05 * math.cos(30.0 * t)  # noqa: E731 - a sensor signal
        commands = []
        t = 0.0
        for k in range(10_000):
            if k > 0:
                fmu.enterEventMode()
            fmu.setTime(t)
            fmu.setReal([vr["sensor_voltage"]], [y(t)])
            *_, defined, next_time = fmu.newDiscreteStates()
            assert defined and next_time == (k + 1) * T, (k, next_time)
            commands.append(fmu.getReal([vr["actuator_voltage"]])[0])
            fmu.enterContinuousTimeMode()
            if k == 5000:  # an event between two samples (another FMU's): nothing changes
                fmu.setTime(t + 0.4 * T)
                fmu.enterEventMode()
                before = fmu.getReal([vr["actuator_voltage"]])[0]
                *_, defined, nt = fmu.newDiscreteStates()
                assert (defined, nt, fmu.getReal([vr["actuator_voltage"]])[0]) == (True, (k + 1) * T, before)
                fmu.enterContinuousTimeMode()
            t = next_time
        fmu.terminate()
    finally:
        fmu.freeInstance()
    # the same sensor samples through Co-Simulation steps of T
    from smartbeam.cosim.master import FMUInstance

    inst = FMUInstance(built["AvcController"], "ctrl-cs")
    try:
        inst.fmu.setupExperiment(startTime=0.0)
        inst.fmu.enterInitializationMode()
        inst.fmu.exitInitializationMode()
        cs = [inst.get_real(["actuator_voltage"])[0]]
        for k in range(10_000 - 1):
            inst.set("sensor_voltage", y(k * T))
            inst.fmu.doStep(k * T, T)
            cs.append(inst.get_real(["actuator_voltage"])[0])
    finally:
        inst.free()
    assert commands == cs
    assert max(abs(c) for c in cs) > 1.0


@pytest.mark.parametrize("sanitize", [False, pytest.param(True, marks=pytest.mark.slow)],
                         ids=["plain", "asan-ubsan"])
def test_model_exchange_checks_in_a_c_host(built, tmp_path, sanitize):
    """tests/chost/mecheck.c: the ME closed loop (RK4) against the CS one, exact time events, no allocation
    in the loop, refusals that keep the state, FMU states, the source's events -- also with host and FMUs
    built with -fsanitize=address,undefined (leak detection on)."""
    flags = ("-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-fno-sanitize-recover=all", "-g") \
        if sanitize else ()
    exe = build_chost(tmp_path, CHOST_DIR / "mecheck.c", flags)
    dirs = []
    for model in ("SmartBeam", "AvcController", "TipForce"):
        d = extract(built[model], tmp_path / model)
        if sanitize:
            (lib,) = (d / "binaries" / "linux64").glob("*.so")
            compile_sources(d / "sources", model, lib, extra=list(flags))
        dirs.append(str(d))
    env = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0", "UBSAN_OPTIONS": "print_stacktrace=1"}
    p = subprocess.run([str(exe), *dirs], env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert "FAIL" not in p.stdout
    last = p.stdout.strip().splitlines()[-1]
    assert last.startswith("mecheck: ") and last.split()[1] == last.split()[3], last
    assert "runtime error" not in p.stderr and "AddressSanitizer" not in p.stderr and "LeakSanitizer" not in p.stderr


def test_three_fmus_link_into_one_binary_with_function_prefixes(built, tmp_path):
    """FMI2_FUNCTION_PREFIX: the sources of all three FMUs, each compiled with its own prefix, link into one
    library with no clash (every global name of ours takes the prefix), and each exports its prefixed
    fmi2 functions only."""
    cc = shutil.which("cc") or shutil.which("gcc")
    objects = []
    for model in ("SmartBeam", "AvcController", "TipForce"):
        d = extract(built[model], tmp_path / model) / "sources"
        for src in sorted(d.glob("*.c")):
            obj = tmp_path / f"{model}_{src.stem}.o"
            subprocess.run([cc, "-std=c99", "-O2", "-fPIC", "-Wall", "-Wextra", "-pedantic", "-Werror", "-c",
                            f"-DFMI2_FUNCTION_PREFIX={model}_", f"-I{d}", str(src), "-o", str(obj)], check=True)
            objects.append(str(obj))
    lib = tmp_path / "all.so"
    subprocess.run([cc, "-shared", *objects, "-o", str(lib), "-lm"], check=True)
    out = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True, text=True, check=True).stdout
    names = [line.split()[-1] for line in out.splitlines() if " T " in line]
    for model in ("SmartBeam", "AvcController", "TipForce"):
        assert f"{model}_fmi2DoStep" in names and f"{model}_fmi2GetDerivatives" in names
    assert not [n for n in names if n.startswith("fmi2")]


def test_state_and_derivative_variables_read_what_the_solver_gets(built):
    """fmi2GetReal of modal_displacement[i], modal_velocity[i] and their der(...) returns exactly what
    fmi2GetContinuousStates and fmi2GetDerivatives give, after the importer set states and inputs."""
    import ctypes

    fmu, md, vr = _initialised(built["SmartBeam"], "beam", "vars")
    try:
        fmu.newDiscreteStates()
        fmu.enterContinuousTimeMode()
        nx = len(md.derivatives)
        x = (ctypes.c_double * nx)(*[1e-4 * (i + 1) for i in range(nx)])
        fmu.setContinuousStates(x, nx)
        fmu.setReal([vr["actuator_voltage"], vr["tip_force"]], [3.0, -0.2])
        dx = (ctypes.c_double * nx)()
        fmu.getDerivatives(dx, nx)
        states = [d.variable.derivative.name for d in md.derivatives]
        assert fmu.getReal([vr[s] for s in states]) == list(x)
        assert fmu.getReal([d.variable.valueReference for d in md.derivatives]) == list(dx)
        assert states[0] == "modal_displacement[1]" and md.derivatives[0].variable.name == "der(modal_displacement[1])"
    finally:
        fmu.freeInstance()


def test_beam_directional_derivatives_are_its_jacobian(built):
    """fmi2GetDirectionalDerivative of the beam: d(derivatives, outputs)/d(states, inputs) times a seed
    equals the change of fmi2GetDerivatives and of the outputs under that change of states and inputs (the
    model is linear, so the difference quotient is exact up to round-off); the controller does not
    declare them."""
    import ctypes

    fmu, md, vr = _initialised(built["SmartBeam"], "beam", "jac")
    assert md.modelExchange.providesDirectionalDerivative and md.coSimulation.providesDirectionalDerivative
    try:
        fmu.newDiscreteStates()
        fmu.enterContinuousTimeMode()
        nx = len(md.derivatives)
        states = [dv.variable.derivative.valueReference for dv in md.derivatives]
        ders = [dv.variable.valueReference for dv in md.derivatives]
        outs = [vr["sensor_voltage"], vr["tip_displacement"], vr["tip_velocity"]]
        knowns = states + [vr["actuator_voltage"], vr["tip_force"]]
        rng = np.random.default_rng(7)
        x0 = rng.normal(size=nx) * 1e-3
        u0 = [2.0, 0.1]

        def evaluate(x, u):
            fmu.setContinuousStates((ctypes.c_double * nx)(*x), nx)
            fmu.setReal(knowns[nx:], u)
            dx = (ctypes.c_double * nx)()
            fmu.getDerivatives(dx, nx)
            return np.array(list(dx) + fmu.getReal(outs))

        seed = rng.normal(size=nx + 2)
        base = evaluate(x0, u0)
        moved = evaluate(x0 + seed[:nx], [u0[0] + seed[nx], u0[1] + seed[nx + 1]])
        jv = np.array(fmu.getDirectionalDerivative(ders + outs, knowns, list(seed)))
        np.testing.assert_allclose(jv, moved - base, rtol=1e-9, atol=1e-9 * np.abs(moved - base).max())
    finally:
        fmu.freeInstance()
    assert not read_model_description(str(built["AvcController"])).modelExchange.providesDirectionalDerivative


def test_controller_samples_once_per_period_at_large_times(built, fmus):
    """From t = 1e6 s (10^9 samples of 1 ms, where a sample tolerance relative to t alone would reach a whole
    sample): the Model Exchange events are one period apart and Co-Simulation steps of one period give the
    same commands in both kinds of controller FMU."""
    from smartbeam.cosim.master import FMUInstance

    t0, T, n = 1e6, 1e-3, 200
    y = [0.05 * math.cos(30.0 * k * T) for k in range(n)]
    me, md, vr = _initialised(built["AvcController"], "ctrl", "late", start_time=t0)
    try:
        times, commands, t = [], [], t0
        for k in range(n):
            if k > 0:
                me.setTime(t)
                me.enterEventMode()
            me.setReal([vr["sensor_voltage"]], [y[k]])
            *_, defined, t = me.newDiscreteStates()
            times.append(t)
            commands.append(me.getReal([vr["actuator_voltage"]])[0])
            me.enterContinuousTimeMode()
    finally:
        me.freeInstance()
    k0 = round(t0 / T)
    assert times == [(k0 + k + 1) * T for k in range(n)]
    runs = []
    for fmu in (built["AvcController"], fmus["AvcController"]):
        inst = FMUInstance(fmu, "ctrl-cs")
        try:
            inst.fmu.setupExperiment(startTime=t0)
            inst.fmu.enterInitializationMode()
            inst.fmu.exitInitializationMode()
            out = [inst.get_real(["actuator_voltage"])[0]]
            for k in range(n - 1):
                inst.set("sensor_voltage", y[k])
                inst.fmu.doStep((k0 + k) * T, T)
                out.append(inst.get_real(["actuator_voltage"])[0])
            runs.append(out)
        finally:
            inst.free()
    assert runs[0] == commands
    assert np.max(np.abs(np.array(runs[1]) - np.array(runs[0]))) <= 1e-9 * max(1.0, np.ptp(runs[0]))
    assert np.ptp(runs[0]) > 1.0
