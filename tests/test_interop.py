"""Interoperability: SmartBeamAVC.ssp in libcosim and FMPy's simulate_ssp, the container FMU.

Reference: our FMPy master (smartbeam.cosim.master), which equals the monolithic
closed loop to round-off (test_cosim.py). Every engine here is a Jacobi-type
fixed-step master like ours (see smartbeam.cosim.engines), so the expected
agreement is round-off, with the engines' bookkeeping differences (no t = 0
row, the one-step label shift of simulate_ssp) accounted for exactly by
comparing rows of equal time.
"""
import importlib.util
import io
import re
import shutil
import subprocess
import sys
import zipfile
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from smartbeam.export.container import build_container_fmu
from smartbeam.cosim.master import CoSimulation
from smartbeam.cosim.engines import FIELDS, run_container, run_fmpy_ssp, run_libcosim
from smartbeam.export.records import rewrite_zip, validate
from smartbeam.runtime.source import burst
from smartbeam.cosim.master import CosimError
from smartbeam.export.ssp import NS, read_base_step, read_parameter_sets, validate_ssp

pytestmark = pytest.mark.integration
#: libcosimpy has no release for every Python the package supports (none for 3.10): skipped there.
needs_libcosim = pytest.mark.skipif(importlib.util.find_spec("libcosimpy") is None,
                                    reason="libcosimpy is not installed (no release for this Python)")
H, STOP = 1e-3, 10.0


#: A 0.05 N burst at the first natural frequency (4.738 Hz, `smartbeam info`) for 2 s, zero at t = 0:
#: the parameters of the SSP's disturbance source, and the same signal for our master.
BURST = {"amplitude": 0.05, "frequency": 4.738, "start_time": 0.0, "duration": 2.0}
disturbance = burst(**BURST)


@pytest.fixture(scope="module")
def master(fmus):
    """Our FMPy master's closed loop: free response and with the disturbance."""
    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as cs:
        return {"free": cs.run(STOP, H), "forced": cs.run(STOP, H, tip_force=disturbance)}


def deviation(result, reference):
    """Largest deviation over FIELDS, relative to each signal's range, on rows of equal time."""
    idx = np.rint(result["time"] / H).astype(int)
    np.testing.assert_allclose(result["time"], reference["time"][idx], rtol=0, atol=1e-12)
    return max(np.abs(result[f] - reference[f][idx]).max() / np.ptp(reference[f]) for f in FIELDS)


# --- the SSP archive ---------------------------------------------------------------

def test_ssp_is_valid_and_complete(fmus):
    ssp = fmus["ssp"]
    assert validate_ssp(ssp) == []
    with zipfile.ZipFile(ssp) as z:
        names = set(z.namelist())
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    assert {"SystemStructure.ssd", "resources/SmartBeam.fmu", "resources/AvcController.fmu",
            "resources/TipForce.fmu"} <= names
    q = lambda p, t: f"{{{NS[p]}}}{t}"  # noqa: E731
    system = root.find(q("ssd", "System"))
    conns = {(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in system.iter(q("ssd", "Connection"))}
    assert conns == {("beam", "sensor_voltage", "controller", "sensor_voltage"),
                     ("controller", "actuator_voltage", "beam", "actuator_voltage"),
                     ("disturbance", "tip_force", "beam", "tip_force")}  # no system connector
    # fixed-step annotations at the controller's sample period (ControllerSettings default 1 ms)
    assert read_base_step(ssp) == H
    fsm = system.find(f"{q('ssd', 'Annotations')}//{q('oms', 'FixedStepMaster')}")
    assert float(fsm.get("stepSize")) == H
    # the reference parameter set is the FMUs' build values
    params = read_parameter_sets(ssp)
    assert params["beam"]["beam_length"] == ("Real", "0.3")
    assert params["beam"]["n_elements"] == ("Integer", "4")
    assert params["controller"]["reduction_method"] == ("Integer", "1")  # choice 1: balanced
    assert params["disturbance"]["amplitude"] == ("Real", "0.0")


@pytest.mark.parametrize("mutation, expected", [
    (lambda s: s.replace('endConnector="sensor_voltage"', 'endConnector="sensor_volts"'),
     "no connector controller.sensor_volts"),
    (lambda s: s.replace('<ssd:Connector name="tip_velocity" kind="output"',
                         '<ssd:Connector name="tip_velocity" kind="input"'), "beam.tip_velocity (input)"),
    (lambda s: s.replace('ssd:System name="SmartBeamAVC"', 'ssd:System'), "name"),  # schema: name required
    # the loop cut open: the controller's input fed by nothing
    (lambda s: s.replace('<ssd:Connection startElement="beam" startConnector="sensor_voltage" endElement='
                         '"controller" endConnector="sensor_voltage" />', ''),
     "the loop connection beam.sensor_voltage -> controller.sensor_voltage is missing"),
])
def test_ssp_validation_finds_problems(fmus, tmp_path, mutation, expected):
    bad = shutil.copy(fmus["ssp"], tmp_path / "bad.ssp")

    def edit(name, data):
        if name != "SystemStructure.ssd":
            return data
        changed = mutation(data.decode())
        assert changed != data.decode()
        return changed.encode()

    rewrite_zip(bad, edit)
    problems = validate_ssp(bad)
    assert any(expected in p for p in problems), problems


# --- libcosim ---------------------------------------------------------------------------

@pytest.mark.slow
@needs_libcosim
def test_libcosim_runs_the_ssp_as_it_is_like_our_master(fmus, master):
    r = run_libcosim(STOP, H, ssp=fmus["ssp"])  # CosimExecution.from_ssp_file on the .ssp itself
    assert len(r) == round(STOP / H) and r["time"][0] == H  # libcosim records from t_1
    # Not bit-identical (1e-14 of range measured: libcosim's own arithmetic of the time, in
    # integer nanoseconds, reaches the FMUs); bounded loosely.
    assert deviation(r, master["free"]) <= 1e-8
    f = run_libcosim(STOP, H, ssp=fmus["ssp"], disturbance=BURST)  # the SSP's own source component
    assert deviation(f, master["forced"]) <= 1e-8
    assert deviation(f, master["free"]) > 1e-3  # the disturbance mattered


@needs_libcosim
def test_libcosim_hand_wired_with_disturbance(fmus, master):
    r = run_libcosim(STOP, H, beam_fmu=fmus["SmartBeam"], controller_fmu=fmus["AvcController"],
                     tip_force=disturbance)  # a Python callable through an override manipulator
    assert deviation(r, master["forced"]) <= 1e-8
    assert deviation(r, master["free"]) > 1e-3  # the disturbance mattered


@needs_libcosim
def test_libcosim_rejects_a_step_other_than_the_ssp_base_step(fmus):
    with pytest.raises(ValueError, match="baseStepSize"):
        run_libcosim(1.0, 2e-3, ssp=fmus["ssp"])


# --- FMPy simulate_ssp -------------------------------------------------------------------

def test_fmpy_simulate_ssp_equals_our_master(fmus, master):
    r = run_fmpy_ssp(fmus["ssp"], STOP, H)
    assert len(r) == round(STOP / H)
    assert deviation(r, master["free"]) == 0.0  # same calls in the same order: bit-identical
    f = run_fmpy_ssp(fmus["ssp"], STOP, H, disturbance=BURST)  # the SSP's own source component
    assert deviation(f, master["forced"]) == 0.0  # the source samples at k h, as our master


def test_fmpy_simulate_ssp_refuses_a_force_at_t0(fmus):
    with pytest.raises(CosimError, match=r"tip_force = 0.5 N"):
        run_fmpy_ssp(fmus["ssp"], 0.01, H, disturbance={"amplitude": 0.5})  # a constant force from t = 0


def test_ssp_runners_refuse_an_open_loop(fmus, tmp_path):
    bad = shutil.copy(fmus["ssp"], tmp_path / "open.ssp")
    rewrite_zip(bad, lambda name, data: data.replace(
        b'<ssd:Connection startElement="controller" startConnector="actuator_voltage" endElement="beam" '
        b'endConnector="actuator_voltage" />', b"") if name == "SystemStructure.ssd" else data)
    runners = [lambda: run_fmpy_ssp(bad, 0.01, H)]
    if importlib.util.find_spec("libcosimpy") is not None:
        runners.append(lambda: run_libcosim(0.01, H, ssp=bad))
    for run in runners:
        with pytest.raises(CosimError, match="controller.actuator_voltage -> beam.actuator_voltage is missing"):
            run()


@needs_libcosim
def test_libcosim_survives_a_refused_ssp_parameter(fmus, tmp_path):
    """A parameter the beam refuses (n_elements = 0 in the SSP): libcosim reports the failed step, no abort."""
    bad = shutil.copy(fmus["ssp"], tmp_path / "refused.ssp")
    rewrite_zip(bad, lambda name, data: re.sub(rb'(<ssv:Parameter name="n_elements">\s*<ssv:Integer value=)"4"',
                                               rb'\1"0"', data) if name == "SystemStructure.ssd" else data)
    assert re.search(rb'name="n_elements">\s*<ssv:Integer value="0"', zipfile.ZipFile(bad).read("SystemStructure.ssd"))
    code = ("from smartbeam.cosim.engines import run_libcosim\n"
            "from smartbeam.cosim.master import CosimError\n"
            "try:\n"
            f"    run_libcosim(0.01, 1e-3, ssp={str(bad)!r})\n"
            "except CosimError as exc:\n"
            "    print('refused:', exc)\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "refused: libcosim step failed" in p.stdout


# --- the container FMU ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def container(fmus, tmp_path_factory):
    return build_container_fmu(tmp_path_factory.mktemp("container") / "SmartBeamAVC.fmu",
                               fmus["SmartBeam"], fmus["AvcController"], H)


def test_container_fmu_validates(container):
    from fmpy import read_model_description

    assert validate(container) == []
    md = read_model_description(str(container))
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    assert {"tip_displacement", "actuator_voltage"} <= outputs
    assert "Container.zip" not in zipfile.ZipFile(container).namelist()


def test_container_fmu_equals_the_two_fmu_run(container, master):
    r = run_container(container, STOP, H)
    assert len(r) == round(STOP / H) + 1 and r["time"][0] == 0.0
    assert deviation(r, master["free"]) == 0.0
    f = run_container(container, STOP, H, tip_force=disturbance)
    assert deviation(f, master["forced"]) == 0.0


def test_container_parameter_reaches_the_controller(container, fmus):
    from fmpy import simulate_fmu

    r = simulate_fmu(str(container), stop_time=1.0, step_size=H, output_interval=H,
                     start_values={"voltage_limit": 20.0})
    assert np.abs(r["actuator_voltage"]).max() == 20.0
    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as cs:
        ref = cs.run(1.0, H, controller_parameters={"voltage_limit": 20.0})
    np.testing.assert_array_equal(r["tip_displacement"], ref["tip_displacement"])


def test_ssp_copied_elsewhere_still_runs(fmus, tmp_path, master):
    """The archive is self-contained: FMUs resolved relative to it."""
    ssp = shutil.copy(fmus["ssp"], tmp_path / "moved.ssp")
    r = run_fmpy_ssp(ssp, 1.0, H)
    assert deviation(r, master["free"][: round(1.0 / H) + 1]) == 0.0


# --- InitialUnknowns: what the outputs at initialisation depend on ----------------------------------

@pytest.fixture(scope="module")
def standalone_pair(tmp_path_factory):
    from smartbeam.export.pythonfmus import build_records
    from smartbeam.export.standalone import build_standalone, find_compiler

    if find_compiler() is None:
        pytest.skip("no C compiler to build the standalone FMUs")
    return build_standalone(tmp_path_factory.mktemp("standalone"), build_records(), verbose=False, windows=False,
                            standards=("2.0",))


def _initial_unknowns(fmu):
    """{output name: its InitialUnknowns dependencies as names, or None without the attribute}, read from the
    archive's XML itself (FMPy's reader would turn a missing attribute and "" alike into lists)."""
    root = ET.fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml"))
    svs = root.find("ModelVariables").findall("ScalarVariable")
    out = {}
    for u in root.find("ModelStructure").find("InitialUnknowns").findall("Unknown"):
        deps = u.get("dependencies")
        out[svs[int(u.get("index")) - 1].get("name")] = \
            None if deps is None else [svs[int(i) - 1].get("name") for i in deps.split()]
        assert deps is None or deps.split() == sorted(deps.split(), key=int)  # ascending, as FMI asks
    # FMI 2.0: the outputs, the calculated parameters, and Model Exchange's continuous states and derivatives
    # (all initial="calculated")
    outputs = {sv.get("name") for sv in svs if sv.get("causality") in ("output", "calculatedParameter")
               or (sv.get("causality") == "local" and sv.get("initial") == "calculated")}
    assert set(out) == outputs
    return out


def test_every_fmu_declares_its_initial_unknowns_dependencies(fmus, container, standalone_pair):
    """Every InitialUnknowns entry of every FMU we build has a dependencies attribute (without it FMI says it
    depends on every known, inputs too, and importers report an algebraic loop), equal to the interface's
    (smartbeam.runtime.interface), and FMPy still finds no problem."""
    from smartbeam.runtime.interface import INTERFACES
    from smartbeam.export.container import CONTAINER_VARIABLES

    def expected(key):
        model = key.split("/")[-1]
        out = {v.name: list(v.initial_depends_on) for v in INTERFACES[model]
               if v.causality in ("output", "calculatedParameter")}
        if key == "standalone/SmartBeam":  # Model Exchange: 8 modes' states from the initial shape; their
            # derivatives also from the loads and the damping (in interface order)
            for kind in ("modal_displacement", "modal_velocity"):
                for i in range(1, 9):
                    out[f"{kind}[{i}]"] = ["initial_tip_displacement"]
                    out[f"der({kind}[{i}])"] = ["rayleigh_alpha", "rayleigh_beta", "initial_tip_displacement",
                                                "actuator_voltage", "tip_force", "base_acceleration"]
        if key == "standalone/Support":  # Model Exchange: z and z' start at rest; their derivatives follow the
            # parameters and the inputs
            out["z"] = out["z_velocity"] = []
            out["der(z)"] = out["der(z_velocity)"] = ["support_mass", "support_stiffness", "support_damping",
                                                      "attached_mass", "drive_force", "ground_acceleration",
                                                      "beam_force"]
        return out

    built = {"SmartBeam": fmus["SmartBeam"], "AvcController": fmus["AvcController"], "TipForce": fmus["TipForce"],
             "standalone/SmartBeam": standalone_pair["SmartBeam"],
             "standalone/AvcController": standalone_pair["AvcController"],
             "standalone/TipForce": standalone_pair["TipForce"], "Support": fmus["Support"],
             "standalone/Support": standalone_pair["Support"]}
    for key, fmu in built.items():
        assert validate(fmu) == [], key
        assert _initial_unknowns(fmu) == expected(key), key
    assert validate(container) == []
    # the container exposes none of the parameters its components' initial outputs depend on (fixed inside it)
    assert _initial_unknowns(container) == {name: [] for name, (_, _, causality, _, _) in CONTAINER_VARIABLES.items()
                                            if causality == "output"}
    assert expected("SmartBeam")["tip_displacement"] == ["initial_tip_displacement"]


@pytest.mark.parametrize("model, start_time", [("SmartBeam", 0.0), ("AvcController", 0.0), ("TipForce", 0.01),
                                              ("Support", 0.0)])
def test_initial_outputs_depend_on_exactly_the_declared_knowns(fmus, model, start_time):
    """In Initialization Mode each known (every input and every parameter, all initial="exact") is changed in
    turn: an output changes exactly when the interface lists that known among its initial dependencies
    ("changes": by more than 1e-12 of itself; the beam's initial tip displacement is w0 whatever the beam,
    up to the modal transformation's round-off, measured 1.6e-15 of it). TipForce starts at 0.01 s inside
    a burst: at its start time a sine burst is 0 whatever its amplitude. The beam's inputs start away from zero:
    its loads on the support feed them through, with coefficients that depend on the actuator's data."""
    from smartbeam.runtime.config import reference_config
    from smartbeam.runtime.interface import INTERFACES
    from smartbeam.cosim.master import FMUInstance

    spec = INTERFACES[model]
    outs = [v.name for v in spec if v.causality in ("output", "calculatedParameter")]
    declared = {v.name: set(v.initial_depends_on) for v in spec if v.name in outs}
    # a valid change of each known that is not a plain 1 % (patch ends on element nodes; a burst of 0.05 N at
    # 4.738 Hz from 0 s for 2 s set first, then each of its parameters changed so that it shows at 0.01 s)
    change = {"n_elements": 8, "beam_length": 0.15, "piezo_start": 0.15, "piezo_length": 0.15,
              "actuator_model": "moment_pair", "signal": "sweep", "frequency_end": 20.0, "seed": 3,
              "control_law": "lqg", "reduction_method": "modal", "enabled": False,
              "amplitude": 0.06, "frequency": 5.0, "start_time": 0.002, "duration": 0.005}
    burst = {"amplitude": 0.05, "frequency": 4.738, "duration": 2.0} if model == "TipForce" else {}
    if model == "SmartBeam":  # inputs away from zero, so that every feedthrough shows (the loads on the support)
        burst = {"actuator_voltage": 10.0, "tip_force": 0.1, "base_acceleration": 2.0}
    if model == "Support":  # forces on it, so that its acceleration shows its masses
        burst = {"drive_force": 0.2, "beam_force": 0.1}
    reference = reference_config(2).to_parameters()
    # a source's signal kinds each show their own parameters (a sweep its end frequency, noise its seed): the
    # probe runs from each kind, and what any of them shows is seen
    presets = [burst] if model != "TipForce" else [burst, {**burst, "signal": "sweep", "frequency_end": 10.0},
                                                    {**burst, "signal": "noise"}]
    seen, roundoff = {o: set() for o in outs}, 0.0
    for preset in presets:
        inst = FMUInstance(fmus[model], "probe")
        try:
            roundoff = max(roundoff, _probe(inst, model, spec, outs, declared, preset, change, reference, start_time,
                                            seen))
        finally:
            inst.free()
    assert seen == declared, roundoff
    print(f"{model}: largest change of an output by a known it does not depend on: {roundoff:.1e} of it")


def _probe(inst, model, spec, outs, declared, preset, change, reference, start_time, seen) -> float:
    """One probe of test_initial_outputs_depend_on_exactly_the_declared_knowns from the values ``preset``: adds
    to ``seen`` each known whose change changes an output; returns the largest undeclared change (round-off)."""
    from smartbeam.runtime.config import SmartBeamConfig

    inst.fmu.setupExperiment(startTime=start_time)
    inst.fmu.enterInitializationMode()
    for name, value in preset.items():
        inst.set(name, value)
    base = inst.get_real(outs)
    # zero velocity, the reference w0 (as a number: its last bit depends on the numpy build,
    # 0.009999999999999997 with numpy 2.5)
    assert model != "SmartBeam" or (base[0] == base[2] == 0.0 and abs(base[1] - 0.01) <= 1e-12 * 0.01)
    assert model != "TipForce" or base[0] != 0.0
    roundoff = 0.0
    for v in spec:
        if v.name in outs or v.structural:  # a structural parameter has one allowed value
            continue
        var = inst.variables[v.name]
        old = preset.get(v.name, var.start if v.causality == "parameter" else 0.0)
        if v.name == "signal":
            new = "noise" if preset.get("signal") == "sweep" else "sweep"
        else:
            new = change[v.name] if v.name in change else float(old) * 1.01 if float(old) else 1e-3
        if model == "SmartBeam" and v.causality == "parameter":  # a consistent beam (else no outputs)
            SmartBeamConfig.from_parameters({**reference, v.name: new})
        inst.set(v.name, new)
        now = inst.get_real(outs)
        assert all(np.isfinite(now)) and not [m for st, m in inst.messages if st >= 2], (v.name, now)
        for o, a, b in zip(outs, base, now):
            if abs(a - b) > 1e-12 * abs(a):  # beyond the modal transformation's round-off (seen: 1e-15)
                seen[o].add(v.name)
            roundoff = max(roundoff, abs(a - b) / abs(a) if a and v.name not in declared[o] else 0.0)
        inst.set(v.name, old)
        assert inst.get_real(outs) == base, v.name
    return roundoff


# --- the SSP of the standalone FMUs: no Python anywhere ------------------------------------------------

@pytest.fixture(scope="module")
def standalone_ssp(standalone_pair, tmp_path_factory):
    """standalone/SmartBeamAVC.ssp as `smartbeam build --standalone` writes it (same records as `fmus`)."""
    from smartbeam.export.ssp import write_ssp

    out = tmp_path_factory.mktemp("standalone_ssp") / "SmartBeamAVC.ssp"
    return write_ssp(out, standalone_pair["SmartBeam"], standalone_pair["AvcController"], standalone_pair["TipForce"],
                     1e-3)


def _same_rows_deviation(result, reference) -> float:
    """Two runs of one engine: the same times, and the largest deviation over FIELDS relative to range."""
    np.testing.assert_array_equal(result["time"], reference["time"])
    assert np.ptp(reference["actuator_voltage"]) > 1.0
    return max(np.abs(result[f] - reference[f]).max() / np.ptp(reference[f]) for f in FIELDS)


def test_standalone_ssp_is_valid_and_holds_no_python(standalone_ssp):
    """Valid; its three FMUs are the C ones: no Python source and no binary that links libpython."""
    assert validate_ssp(standalone_ssp) == []
    with zipfile.ZipFile(standalone_ssp) as z:
        fmus = [n for n in z.namelist() if n.endswith(".fmu")]
        assert len(fmus) == 3
        for name in fmus:
            with zipfile.ZipFile(io.BytesIO(z.read(name))) as f:
                names = f.namelist()
                assert not [n for n in names if n.endswith(".py") or "pythonfmu" in n.lower()], (name, names)
                assert "modelDescription.xml" in names and any(n.startswith("sources/") for n in names)
                for lib in (n for n in names if n.startswith("binaries/linux64/")):
                    assert b"libpython" not in f.read(lib), (name, lib)


@pytest.mark.slow
def test_standalone_ssp_equals_the_python_ssp_in_fmpy(fmus, standalone_ssp):
    """FMPy's simulate_ssp: the C FMUs' SSP gives the pythonfmu SSP's closed loop to 1e-9 of range, free and
    with the SSP's own disturbance source (the same burst arithmetic in both kinds of TipForce)."""
    for kw in ({}, {"disturbance": BURST}):
        a = run_fmpy_ssp(fmus["ssp"], STOP, H, **kw)
        b = run_fmpy_ssp(standalone_ssp, STOP, H, **kw)
        assert _same_rows_deviation(b, a) <= 1e-9, kw


@pytest.mark.slow
@needs_libcosim
def test_standalone_ssp_equals_the_python_ssp_in_libcosim(fmus, standalone_ssp):
    for kw in ({}, {"disturbance": BURST}):
        a = run_libcosim(STOP, H, ssp=fmus["ssp"], **kw)
        b = run_libcosim(STOP, H, ssp=standalone_ssp, **kw)
        assert _same_rows_deviation(b, a) <= 1e-9, kw


def test_standalone_ssp_fmus_run_with_no_python_in_the_environment(standalone_ssp, tmp_path, master):
    """The SSP's beam and controller, extracted from it, run the closed loop in a bare C host (tests/chost)
    whose environment is empty: no Python on PATH, no LD_PRELOAD, no PYTHONPATH or PYTHONHOME."""
    from test_hosts import build_chost

    exe = build_chost(tmp_path)
    dirs = {}
    with zipfile.ZipFile(standalone_ssp) as z:
        for name in ("SmartBeam", "AvcController"):
            member = next(n for n in z.namelist() if n.endswith(f"{name}.fmu"))
            with zipfile.ZipFile(io.BytesIO(z.read(member))) as f:
                f.extractall(tmp_path / name)
            dirs[name] = str(tmp_path / name)
    p = subprocess.run([str(exe), dirs["SmartBeam"], dirs["AvcController"], "2", "0.001"], env={},
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    got = {line.split()[0]: float(line.split()[1]) for line in p.stdout.splitlines()}
    ref = master["free"]
    k = int(round(2.0 / H))
    assert abs(got["tip_displacement"] - ref["tip_displacement"][k]) <= 1e-9 * np.ptp(ref["tip_displacement"])
