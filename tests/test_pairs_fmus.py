"""Two sensor/actuator pairs through the FMUs: one variable per pair, the co-simulation, the SSP, run-time checks.

References: for the standalone C FMUs, the Python FMUs of the same build; the library's monolithic closed loop
(:func:`smartbeam.design.compensator.simulate`, itself checked against scipy's ``expm`` of the physical state
space in ``test_pairs_control.py``); the closed-loop poles of the design code
(:func:`smartbeam.design.compensator.closed_loop_poles`, physical coordinates through python-control's sampling)
and numpy's eigenvalues for both controller FMUs' checks of several direct gains; our FMPy master for the other
engines.
"""
from __future__ import annotations

import importlib.util
import warnings

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException

from smartbeam.cosim.master import CoSimulation, FMUInstance
from smartbeam.design.compensator import DirectFeedback, closed_loop_poles, simulate
from smartbeam.design.laws import design_law
from smartbeam.design.reduction import DroppedModeWarning, reduce_model
from smartbeam.export.pythonfmus import build_fmus
from smartbeam.export.standalone import find_compiler
from smartbeam.runtime.config import ControllerSettings
from smartbeam.runtime.model import modal_model
from smartbeam.runtime.plant import DiscretePlant, direct_feedback_radius

from test_mounted import _two_pairs

pytestmark = pytest.mark.integration

TWO = _two_pairs()  # 16 elements, 7.5 cm patches at the clamp and at 0.225..0.3 m
S = ControllerSettings()


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """Both kinds of FMU for two pairs (the standalone ones: FMI 2.0; FMI 3.0's have one pair so far)."""
    if find_compiler() is None:
        pytest.skip("no C compiler to build the standalone FMUs")
    return build_fmus(tmp_path_factory.mktemp("pairs") / "fmus", TWO, verbose=False, windows=False, standalone=True,
                      container=True)


def _init(inst, **params):
    for name, value in params.items():
        inst.set(name, value)
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    inst.fmu.exitInitializationMode()


def test_each_pair_has_its_own_variables_under_structured_names(fmus):
    """The beam: ``actuator_voltage[k]`` inputs, ``sensor_voltage[k]`` outputs and each patch's parameters per pair,
    in place of the one pair's, with their units, descriptions naming the pair, and the configuration's values; the
    loads on the support depend on both commands. The controller: the matching vectors and a gain per pair."""
    beam = read_model_description(str(fmus["SmartBeam"]))
    assert beam.variableNamingConvention == "structured"
    v = {x.name: x for x in beam.modelVariables}
    assert [x.name for x in beam.modelVariables if x.causality == "input"] == [
        "actuator_voltage[1]", "actuator_voltage[2]", "tip_force", "base_acceleration"]
    assert [x.name for x in beam.modelVariables if x.causality == "output"][:4] == [
        "sensor_voltage[1]", "sensor_voltage[2]", "tip_displacement", "tip_velocity"]
    assert "actuator_voltage" not in v and "sensor_voltage" not in v and "piezo_start" not in v
    for k, patch in enumerate(TWO.patches, start=1):
        assert float(v[f"piezo_start[{k}]"].start) == patch.start
        assert float(v[f"piezo_length[{k}]"].start) == patch.length
        assert v[f"sensor_voltage[{k}]"].unit == v[f"actuator_voltage[{k}]"].unit == "V"
        assert v[f"sensor_voltage[{k}]"].description.endswith(f"(pair {k})")
        assert v[f"d31[{k}]"].unit == "m/V"
    assert [x.valueReference for x in beam.modelVariables] == list(range(len(beam.modelVariables)))
    clamp = next(u for u in beam.outputs if u.variable.name == "clamp_force")
    assert {"actuator_voltage[1]", "actuator_voltage[2]"} <= {d.name for d in clamp.dependencies}
    ctrl = read_model_description(str(fmus["AvcController"]))
    c = {x.name: x for x in ctrl.modelVariables}
    assert [x.name for x in ctrl.modelVariables if x.causality == "input"] == ["sensor_voltage[1]", "sensor_voltage[2]"]
    assert [x.name for x in ctrl.modelVariables if x.causality == "output"] == ["actuator_voltage[1]",
                                                                               "actuator_voltage[2]"]
    assert [c[f"direct_gain[{k}]"].variability for k in (1, 2)] == ["tunable"] * 2
    assert "direct_gain" not in c


@pytest.mark.parametrize("law", ["pole_placement", "lqg", "ppf", "pid", "direct"])
def test_two_pair_cosimulation_equals_the_monolithic_loop(fmus, law):
    """Each law's co-simulation of the two FMUs is the library's monolithic loop of the same design (1e-9 of each
    column's range; the same code steps both, so it is exact here), both pairs act and stay within the limit."""
    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as cs:
        r = cs.run(stop_time=3.0, step_size=S.sample_period, controller_parameters={"control_law": law})
    if law == "direct":
        comp = DirectFeedback(np.array([1e7, 1e7]), S.sample_period, S.voltage_limit)  # the FMU's start values
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DroppedModeWarning)
            comp = design_law(law, TWO, S, reduce_model(TWO, S.reduction_order, "balanced"))
    ref = simulate(TWO, comp, stop_time=3.0, step_size=S.sample_period)
    assert r.dtype.names == ref.dtype.names
    for name in ref.dtype.names[1:]:
        assert np.abs(r[name] - ref[name]).max() <= 1e-9 * np.abs(ref[name]).max(), name
    for k in (1, 2):
        u = r[f"actuator_voltage[{k}]"]
        assert 1.0 < np.abs(u).max() <= S.voltage_limit


def test_two_pair_ssp_runs_alike_in_every_engine(fmus):
    """SmartBeamAVC.ssp wires each pair (validated: every pair's two loop connections are required), and FMPy's
    simulate_ssp and libcosim run it as our master does; so does FMPy on the container FMU of the standalone FMUs
    (its variables per pair)."""
    from smartbeam.cosim.engines import run_container, run_fmpy_ssp, run_libcosim
    from smartbeam.export.ssp import system_spec, validate_ssp

    assert validate_ssp(fmus["ssp"]) == []
    required = system_spec("SmartBeamAVC", 2)["required"]
    assert ("beam", "sensor_voltage[2]", "controller", "sensor_voltage[2]") in required
    assert ("controller", "actuator_voltage[2]", "beam", "actuator_voltage[2]") in required
    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as cs:
        ref = cs.run(stop_time=0.5, step_size=S.sample_period)
    runs = [run_fmpy_ssp(fmus["ssp"], 0.5, S.sample_period)]
    runs.append(run_container(fmus["standalone/container"], 0.5, S.sample_period)[1:])
    if importlib.util.find_spec("libcosimpy") is not None:  # (no libcosimpy wheel for every Python)
        runs.append(run_libcosim(0.5, S.sample_period, ssp=fmus["ssp"]))
    for r in runs:
        assert r.dtype.names == ref.dtype.names
        for name in ref.dtype.names[1:]:
            assert np.abs(r[name] - ref[name][1:]).max() <= 1e-12 * np.abs(ref[name]).max(), name


def test_the_controller_checks_several_direct_gains_as_the_design_code_does():
    """The controller FMU's numpy check of a gain vector (modal coordinates) gives the design code's largest
    closed-loop pole modulus (physical coordinates)."""
    plant = DiscretePlant(modal_model(TWO))
    for gains in ([1e7, 1e7], [-3e7, 3e7], [-3e7, 1e7], [3e8, 1e8], [1e8, 3e8]):
        ref = np.abs(closed_loop_poles(TWO, DirectFeedback(np.array(gains), S.sample_period, 100.0))).max()
        assert direct_feedback_radius(plant, S.sample_period, gains) == pytest.approx(ref, abs=1e-9)


@pytest.mark.parametrize("kind", ["", "standalone/"], ids=["python", "standalone"])
def test_direct_gains_of_two_pairs_are_checked_together(fmus, kind):
    """The pairs act together: with the gains (1e7, 1e7) running, (-3e7, 3e7) set in one call is stable and taken
    (in either order), though -3e7 with the other's 1e7 would not be (each radius from the check above); -1e8
    alone is refused (with 3e7, unstable), named with both gains, the gains kept; a NaN beside a good gain is
    refused alone; unstable start values are refused at initialisation. The Python FMU reports a refused value at
    the next step (pythonfmu's fmi2SetReal cannot fail), the C one at once."""
    plant = DiscretePlant(modal_model(TWO))
    assert direct_feedback_radius(plant, S.sample_period, [-3e7, 3e7]) < 1
    assert direct_feedback_radius(plant, S.sample_period, [-3e7, 1e7]) >= 1
    assert direct_feedback_radius(plant, S.sample_period, [-1e8, 3e7]) >= 1
    python = kind == ""
    ctrl = FMUInstance(fmus[f"{kind}AvcController"], "ctrl")

    def refused(call, t):
        if python:
            call()
            with pytest.raises(FMICallException):
                ctrl.fmu.doStep(t, 1e-3)
        else:
            with pytest.raises(FMICallException):
                call()

    try:
        _init(ctrl, control_law="direct")
        g = [ctrl.vr("direct_gain[1]"), ctrl.vr("direct_gain[2]")]
        ctrl.fmu.doStep(0.0, 1e-3)
        ctrl.fmu.setReal(g, [-3e7, 3e7])
        ctrl.fmu.doStep(1e-3, 1e-3)
        assert ctrl.fmu.getReal(g) == [-3e7, 3e7]
        ctrl.fmu.setReal(g[::-1], [1e7, -1e7])  # the other order: the same vector
        ctrl.fmu.setReal(g[::-1], [3e7, -3e7])
        assert ctrl.fmu.getReal(g) == [-3e7, 3e7]
        refused(lambda: ctrl.fmu.setReal(g[:1], [-1e8]), 2e-3)
        msg = ctrl.last_messages(3).replace("-1e+08", "-100000000.0").replace("3e+07", "30000000.0")
        assert "direct_gain[1] = -100000000.0, direct_gain[2] = 30000000.0 refused for control_law = direct" in msg
        assert "checked together" in msg
        assert ctrl.fmu.getReal(g) == [-3e7, 3e7]  # kept
        ctrl.fmu.setReal(g[:1], [-1e7])
        ctrl.fmu.doStep(2e-3, 1e-3)  # (the Python FMU: a good value clears the refusal)
        refused(lambda: ctrl.fmu.setReal(g, [-2e7, float("nan")]), 3e-3)
        assert ctrl.fmu.getReal(g) == [-2e7, 3e7]  # the good one taken, the NaN refused alone
        ctrl.fmu.setReal(g[1:], [3e7])
        ctrl.fmu.doStep(3e-3, 1e-3)
        ctrl.reset()
        ctrl.set("control_law", "direct")
        ctrl.set("direct_gain[1]", 1e8)
        ctrl.set("direct_gain[2]", 3e8)
        ctrl.fmu.setupExperiment(startTime=0.0)
        ctrl.fmu.enterInitializationMode()
        with pytest.raises(FMICallException):
            ctrl.fmu.exitInitializationMode()
            ctrl.fmu.doStep(0.0, 1e-3)
        msg = ctrl.last_messages(3).replace("1e+08", "100000000.0").replace("3e+08", "300000000.0")
        assert "direct_gain[1] = 100000000.0, direct_gain[2] = 300000000.0 refused" in msg
    finally:
        ctrl.free()


@pytest.mark.parametrize("law", ["lqg", "direct"])
def test_two_pair_fmu_states_restore_the_run(fmus, law):
    """Both FMUs' states of two pairs, taken mid-run and serialized, restore it: the run from there is repeated
    exactly (the observer's and the held commands' vectors included)."""
    beam, ctrl = FMUInstance(fmus["SmartBeam"], "beam"), FMUInstance(fmus["AvcController"], "ctrl")
    try:
        _init(beam)
        _init(ctrl, control_law=law)
        ys = [beam.vr(f"sensor_voltage[{k}]") for k in (1, 2)]
        us = [ctrl.vr(f"actuator_voltage[{k}]") for k in (1, 2)]
        ys_c = [ctrl.vr(f"sensor_voltage[{k}]") for k in (1, 2)]
        us_b = [beam.vr(f"actuator_voltage[{k}]") for k in (1, 2)]
        tip = beam.vr("tip_displacement")

        def run(k0, n):
            out = []
            for k in range(k0, k0 + n):
                y, u = beam.fmu.getReal(ys), ctrl.fmu.getReal(us)
                out.append((*y, *u, *beam.fmu.getReal([tip])))
                ctrl.fmu.setReal(ys_c, y)
                beam.fmu.setReal(us_b, u)
                beam.fmu.doStep(k * 1e-3, 1e-3)
                ctrl.fmu.doStep(k * 1e-3, 1e-3)
            return out

        run(0, 300)
        states = [(i, i.fmu.serializeFMUstate(i.fmu.getFMUstate())) for i in (beam, ctrl)]
        first = run(300, 200)
        assert max(abs(x) for row in first for x in row[2:4]) > 1.0  # both commands act
        for inst, blob in states:
            inst.fmu.setFMUstate(inst.fmu.deSerializeFMUstate(blob))
        assert run(300, 200) == first
    finally:
        beam.free()
        ctrl.free()


def test_build_and_simulate_two_pairs_from_the_command_line(tmp_path, monkeypatch, capsys):
    """`smartbeam build --config` of two [[beam.patch]] tables builds both FMUs, their SSP and (--container) their
    container; `simulate --param piezo_start[2]=...` runs the two pairs and says so."""
    from smartbeam.cli import main

    monkeypatch.chdir(tmp_path)
    f = tmp_path / "two.toml"
    f.write_text("[beam]\nn_elements = 16\n[[beam.patch]]\nstart = 0.0\nlength = 0.075\n"
                 "[[beam.patch]]\nstart = 0.225\nlength = 0.075\n")
    assert main(["build", "--config", str(f), "--out", str(tmp_path / "fmus"), "--no-validate", "--container"]) == 0
    md = read_model_description(str(tmp_path / "fmus" / "SmartBeam.fmu"))
    assert [x.start for x in md.modelVariables if x.name.startswith("piezo_start")] == ["0.0", "0.225"]
    assert (tmp_path / "fmus" / "SmartBeamAVC.ssp").is_file()
    container = read_model_description(str(tmp_path / "fmus" / "SmartBeamAVC.fmu"))
    assert {"sensor_voltage[2]", "actuator_voltage[2]"} <= {v.name for v in container.modelVariables}
    capsys.readouterr()
    assert main(["simulate", "--param", "piezo_start[2]=0.225", "--stop-time", "1", "--out", "out"]) == 0
    text = capsys.readouterr().out
    assert "patches 0.075..0.15 m, 0.225..0.3 m (closed loop)" in text
    (csv,) = (tmp_path / "out").glob("*.csv")
    assert csv.read_text().splitlines()[0].endswith('"actuator_voltage[1] [V]","actuator_voltage[2] [V]"')


@pytest.mark.parametrize("law", ["pole_placement", "lqg", "ppf", "pid", "direct"])
def test_standalone_two_pair_fmus_equal_the_python_ones(fmus, law):
    """The C FMUs of two pairs declare the Python ones' variables and run each law's closed loop as they do (1e-9
    of each column's range)."""
    for model in ("SmartBeam", "AvcController"):
        names = [(v.name, v.causality, v.valueReference)
                 for v in read_model_description(str(fmus[f"standalone/{model}"])).modelVariables
                 if v.causality != "local"]
        assert names == [(v.name, v.causality, v.valueReference)
                         for v in read_model_description(str(fmus[model])).modelVariables]
    runs = []
    for kind in ("", "standalone/"):
        with CoSimulation(fmus[f"{kind}SmartBeam"], fmus[f"{kind}AvcController"]) as cs:
            runs.append(cs.run(stop_time=3.0, step_size=S.sample_period, controller_parameters={"control_law": law}))
    py, c = runs
    assert c.dtype.names == py.dtype.names
    for name in py.dtype.names[1:]:
        assert np.abs(c[name] - py[name]).max() <= 1e-9 * np.abs(py[name]).max(), name


def _held_run(fmu, law, y, h):
    """The controller alone: initialised, one step of ``h`` with the sensors held at ``y``, then 20 samples of a
    varying input; the commands after each step."""
    c = FMUInstance(fmu, "ctrl")
    try:
        _init(c, control_law=law)
        ys = [c.vr(f"sensor_voltage[{k}]") for k in (1, 2)]
        us = [c.vr(f"actuator_voltage[{k}]") for k in (1, 2)]
        c.fmu.setReal(ys, list(y))
        c.fmu.doStep(0.0, h)
        out = [c.fmu.getReal(us)]
        for k in range(20):
            c.fmu.setReal(ys, [0.01 * np.sin(k), -0.02])
            c.fmu.doStep(h + k * S.sample_period, S.sample_period)
            out.append(c.fmu.getReal(us))
        return np.array(out)
    finally:
        c.free()


@pytest.mark.parametrize("law", ["pole_placement", "lqg", "pid"])
def test_standalone_long_held_steps_of_two_pairs_equal_the_python_ones(fmus, law):
    """A step of 5000 samples with both sensors held jumps in closed form in both kinds once one of the 3^2 regimes
    is certain (both channels free, one saturated, both saturated); the commands then and after agree (1e-9 of the
    limit)."""
    seen = set()  # how many channels end the long step saturated
    for y in ((1e-9, -2e-9), (1e-7, -2e-7), (1e-5, -1e-5), (1e-4, -2e-4), (1e-3, 0.0), (5.0, 5.0)):
        py = _held_run(fmus["AvcController"], law, y, 5.0)
        c = _held_run(fmus["standalone/AvcController"], law, y, 5.0)
        assert np.abs(c - py).max() <= 1e-9 * S.voltage_limit, y
        seen.add(int(np.sum(np.abs(py[0]) == S.voltage_limit)))
    assert seen == {0, 1, 2}


def test_standalone_checks_direct_gain_vectors_as_the_eigenvalues(fmus):
    """The C controller has no eigenvalue solver: it checks a gain vector by the argument principle on the loop's
    return difference (controller.c). Its verdict, at initialisation, is the eigenvalues' (the Python FMU's check)
    on a grid of gains over eight decades and both signs, at 300 random vectors, and within 1e-4 of the stability
    boundary along eight rays."""
    plant = DiscretePlant(modal_model(TWO))

    def radius(g):
        return direct_feedback_radius(plant, S.sample_period, g)

    levels = [-1e9, -1e8, -3e7, -1e7, -3e6, -1e6, 0.0, 1e6, 3e6, 1e7, 3e7, 1e8, 3e8, 1e9]
    rng = np.random.default_rng(0)
    cases = [(a, b) for a in levels for b in levels]
    cases += [tuple(x) for x in rng.uniform(-1.2e8, 1.2e8, (150, 2))]
    cases += [tuple(x) for x in 10 ** rng.uniform(5, 9, (150, 2)) * rng.choice([-1, 1], (150, 2))]
    for phi in np.linspace(0.1, 2 * np.pi, 8, endpoint=False):  # the boundary along the ray g = s (cos, sin)
        d = np.array([np.cos(phi), np.sin(phi)])
        lo, hi = 0.0, 1e6
        while radius(hi * d) < 1 and hi < 1e12:
            lo, hi = hi, hi * 4
        if hi >= 1e12:
            continue
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if radius(mid * d) < 1 else (lo, mid)
        cases += [tuple(lo * (1 - 1e-4) * d), tuple(hi * (1 + 1e-4) * d)]
    ctrl = FMUInstance(fmus["standalone/AvcController"], "ctrl")
    wrong = []
    try:
        for a, b in cases:
            ctrl.reset()
            ctrl.set("control_law", "direct")
            ctrl.set("direct_gain[1]", float(a))
            ctrl.set("direct_gain[2]", float(b))
            ctrl.fmu.setupExperiment(startTime=0.0)
            ctrl.fmu.enterInitializationMode()
            try:
                ctrl.fmu.exitInitializationMode()
                taken = True
            except FMICallException:
                taken = False
                assert "the gains are checked together" in ctrl.last_messages(2)
            if taken != (radius([a, b]) < 1):
                wrong.append((a, b, radius([a, b])))
    finally:
        ctrl.free()
    assert not wrong
    assert len(cases) > 450


def test_standalone_two_pair_beam_in_model_exchange(tmp_path):
    """The C beam of two pairs in Model Exchange (FMPy's CVode) follows its exact Co-Simulation steps under held
    commands on both pairs (1e-7 of range; the 4-element beam: CVode's stiffness budget), and each modal
    acceleration depends on both commands."""
    from dataclasses import replace

    from fmpy import simulate_fmu

    from smartbeam.export.pythonfmus import build_records
    from smartbeam.export.standalone import build_standalone
    from smartbeam.runtime.config import Mesh

    if find_compiler() is None:
        pytest.skip("no C compiler to build the standalone FMUs")
    four = replace(TWO, mesh=Mesh(4))
    fmu = build_standalone(tmp_path, build_records(four), verbose=False, windows=False, standards=("2.0",),
                           models=("SmartBeam",))["SmartBeam"]
    md = read_model_description(str(fmu))
    last = md.derivatives[-1]
    assert {"actuator_voltage[1]", "actuator_voltage[2]"} <= {d.name for d in last.dependencies}
    inputs = np.array([(0.0, 10.0, -5.0), (1.0, 10.0, -5.0)],
                      dtype=[("time", float), ("actuator_voltage[1]", float), ("actuator_voltage[2]", float)])
    out = ["tip_displacement", "sensor_voltage[1]", "sensor_voltage[2]"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        me = simulate_fmu(str(fmu), fmi_type="ModelExchange", stop_time=1.0, output_interval=1e-3, input=inputs,
                          relative_tolerance=1e-10, output=out)
        cs = simulate_fmu(str(fmu), fmi_type="CoSimulation", stop_time=1.0, output_interval=1e-3, step_size=1e-3,
                          input=inputs, output=out)
    for name in out:
        assert np.abs(me[name] - cs[name]).max() <= 1e-7 * np.ptp(cs[name]), name


@pytest.mark.parametrize("law", ["lqg", "direct"])
def test_fmi3_two_pair_fmus_have_arrays_and_run_as_the_fmi2_ones(fmus, tmp_path, law):
    """The FMI 3.0 FMUs of two pairs declare each variable of one per pair as one array of two (its one pair's
    name, ``<Dimension start="2"/>``, the elements' start values), read and write it with nValues = 2 (another
    count is refused; an array's elements set in one call are checked together), and run the closed loop as the
    FMI 2.0 ones do, bit for bit."""
    from fmpy.fmi3 import FMU3Slave

    from test_hosts import extract

    md = {m: read_model_description(str(fmus[f"standalone/fmi3/{m}"])) for m in ("SmartBeam", "AvcController")}
    arrays = {m: {v.name: [d.start for d in v.dimensions] for v in md[m].modelVariables if v.dimensions}
              for m in md}
    assert arrays["SmartBeam"]["actuator_voltage"] == arrays["SmartBeam"]["piezo_start"] == [2]
    assert set(arrays["AvcController"]) == {"sensor_voltage", "actuator_voltage", "direct_gain"}
    start = next(v for v in md["SmartBeam"].modelVariables if v.name == "piezo_start").start
    assert [float(x) for x in str(start).split()] == [p.start for p in TWO.patches]

    def slave(model, name):
        s = FMU3Slave(guid=md[model].guid, unzipDirectory=str(extract(fmus[f"standalone/fmi3/{model}"],
                                                                      tmp_path / name)),
                      modelIdentifier=md[model].coSimulation.modelIdentifier, instanceName=name)
        s.instantiate()
        return s, {v.name: v.valueReference for v in md[model].modelVariables}

    b, bv = slave("SmartBeam", "beam")
    c, cv = slave("AvcController", "ctrl")
    try:
        c.setInt64([cv["control_law"]], [4 if law == "direct" else 2])
        for s in (b, c):
            s.enterInitializationMode(startTime=0.0)
            s.exitInitializationMode()
        with pytest.raises(FMICallException):
            b.getFloat64([bv["sensor_voltage"]], nValues=1)  # an array of two
        rows = []
        for k in range(1000):
            y = b.getFloat64([bv["sensor_voltage"]], nValues=2)
            u = c.getFloat64([cv["actuator_voltage"]], nValues=2)
            rows.append([*b.getFloat64([bv["tip_displacement"]]), *y, *u])
            c.setFloat64([cv["sensor_voltage"]], y)
            b.setFloat64([bv["actuator_voltage"]], u)
            b.doStep(k * S.sample_period, S.sample_period)
            c.doStep(k * S.sample_period, S.sample_period)
        if law == "direct":  # an array's elements are one call: checked together ((-3e7, 1e7) is unstable)
            c.setFloat64([cv["direct_gain"]], [-3e7, 3e7])
            assert c.getFloat64([cv["direct_gain"]], nValues=2) == [-3e7, 3e7]
    finally:
        for s in (b, c):
            s.terminate()
            s.freeInstance()
    with CoSimulation(fmus["standalone/SmartBeam"], fmus["standalone/AvcController"]) as cs:
        ref = cs.run(stop_time=1.0, step_size=S.sample_period, controller_parameters={"control_law": law})
    got = np.array(rows)
    cols = ["tip_displacement", "sensor_voltage[1]", "sensor_voltage[2]", "actuator_voltage[1]", "actuator_voltage[2]"]
    for i, name in enumerate(cols):
        assert np.array_equal(got[:, i], ref[name][:-1]), name


def test_a_law_that_cannot_be_designed_is_refused_alone(tmp_path, monkeypatch):
    """A law whose design fails for a beam (the LQG Riccati solve of the two patches at 0.1125 and 0.225 m fails
    so; here forced, to be sure of it) no longer fails the whole build: both kinds of controller refuse that law
    at initialisation with the reason, and run the others; the sweep's FMU engine gives the monolithic engine's
    invalid row for it."""
    import smartbeam.export.pythonfmus as pythonfmus

    real = pythonfmus.design_law

    def failing(law, *args, **kw):
        if law == "lqg":
            raise ValueError("the Riccati equation could not be solved (forced by the test)")
        return real(law, *args, **kw)

    monkeypatch.setattr(pythonfmus, "design_law", failing)
    if find_compiler() is None:
        pytest.skip("no C compiler to build the standalone FMUs")
    built = build_fmus(tmp_path / "fmus", TWO, verbose=False, windows=False, ssp=False, standalone=True,
                       fmi_versions=("2.0",))
    for kind in ("", "standalone/"):
        ctrl = FMUInstance(built[f"{kind}AvcController"], "ctrl")
        try:
            ctrl.set("control_law", "lqg")
            ctrl.fmu.setupExperiment(startTime=0.0)
            ctrl.fmu.enterInitializationMode()
            with pytest.raises(FMICallException):
                ctrl.fmu.exitInitializationMode()
                ctrl.fmu.doStep(0.0, 1e-3)  # the Python FMU refuses here (fmi2Discard)
            assert "could not be designed for this beam at build time" in ctrl.last_messages(3), kind
            ctrl.reset()
            _init(ctrl, control_law="pole_placement")
            ctrl.fmu.doStep(0.0, 1e-3)
        finally:
            ctrl.free()
    from smartbeam.studies.sweep.cases import build_configuration, run_case_fmu

    params = {**TWO.to_parameters(), "control_law": "lqg"}
    build = build_configuration(params)
    assert run_case_fmu(params, build, 0.5, 1e-3)["status"] == (
        "invalid: the Riccati equation could not be solved (forced by the test)")
    assert run_case_fmu({**params, "control_law": "pid"}, build, 0.5, 1e-3)["status"] == "ok"


def test_direct_feedback_of_two_pairs_near_the_clamp_settles_ten_times_faster(tmp_path):
    """Direct feedback is the user's gains, not a design: with both 7.5 cm pairs next to the clamp (0..0.075 and
    0.075..0.15 m, where mode 1's strain is largest) the gains (4e8, 1e8) V/V (the best of a scan of the 16 gain
    pairs {3e7, 1e8, 2e8, 4e8}^2 on this layout: settling 2.1 s) are stable with the full plant, settle the 1 cm
    release at least 10x faster than open loop within the limit, both pairs acting, and the FMU co-simulation
    with them equals the monolithic loop (1e-9)."""
    from dataclasses import replace

    from smartbeam.design.analysis import settling_time

    near = replace(TWO, patch=(replace(TWO.patches[0], start=0.0), replace(TWO.patches[1], start=0.075)))
    g = np.array([4e8, 1e8])
    comp = DirectFeedback(g, S.sample_period, S.voltage_limit)
    assert np.abs(closed_loop_poles(near, comp)).max() < 1.0
    opened = simulate(near, None, stop_time=150.0, step_size=S.sample_period)
    ref = simulate(near, comp, stop_time=20.0, step_size=S.sample_period)
    w0 = ref["tip_displacement"][0]
    ts = settling_time(ref["time"], ref["tip_displacement"], w0)
    assert 10 * ts <= settling_time(opened["time"], opened["tip_displacement"], w0)
    built = build_fmus(tmp_path / "fmus", near, verbose=False, ssp=False)
    with CoSimulation(built["SmartBeam"], built["AvcController"]) as cs:
        r = cs.run(stop_time=20.0, step_size=S.sample_period,
                   controller_parameters={"control_law": "direct", "direct_gain[1]": 4e8, "direct_gain[2]": 1e8})
    for name in ref.dtype.names[1:]:
        assert np.abs(r[name] - ref[name]).max() <= 1e-9 * np.abs(ref[name]).max(), name
    for k in (1, 2):
        assert 1.0 < np.abs(r[f"actuator_voltage[{k}]"]).max() <= S.voltage_limit
