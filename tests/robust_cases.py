"""Hostile cases for the FMUs, each run in a fresh Python host by tests/test_robustness.py.

    python robust_cases.py CASE BEAM_FMU CTRL_FMU OTHER_BEAM_FMU

Prints one JSON line: the FMI statuses of the calls that matter, the FMU's
error messages, and whether the instance's outputs afterwards are those of a
clean run. The process must exit 0 (no crash, no abort) whatever the case does.
"""
from __future__ import annotations

import json
import math
import sys

import numpy as np

from smartbeam.tools.cosim import CoSimulation, CosimError, FMUInstance

STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal"}
OUT = ["sensor_voltage", "tip_displacement", "tip_velocity"]


def call(f, *args):
    """Run an FMI call; return (status name, result)."""
    from fmpy.fmi1 import FMICallException

    try:
        return "ok", f(*args)
    except FMICallException as exc:
        return STATUS.get(exc.status, str(exc.status)), None


def started(path, name="x", start=0.0, **params):
    inst = FMUInstance(path, name)
    for k, v in params.items():
        inst.set(k, v)
    inst.fmu.setupExperiment(startTime=start)
    inst.fmu.enterInitializationMode()
    inst.fmu.exitInitializationMode()
    return inst


def steps(inst, t0, n, h=1e-3, u=None):
    """n steps from t0 (an actuator or sensor input u(k) if given); the outputs after each."""
    rows = []
    for k in range(n):
        if u is not None:
            inst.fmu.setReal([inst.vr(u[0])], [u[1](k)])
        inst.fmu.doStep(t0 + k * h, h)
        rows.append(inst.get_real(OUT if "tip_force" in inst.variables else ["actuator_voltage"]))
    return rows


def errors(inst):
    return [m for s, m in inst.messages if s >= 3]


#: The actuator input every beam case runs with afterwards (and the clean run it is compared with).
SINE = ("actuator_voltage", lambda k: 10.0 * math.sin(k))


def clean_beam(beam, n=20, **params):
    inst = started(beam, "clean", **params)
    try:
        return steps(inst, 0.0, n, u=SINE)
    finally:
        inst.free()


def finish_beam(inst, beam, statuses, msg, kept):
    """20 more steps with SINE, compared with a clean run; the instance freed; the case's answer."""
    after = steps(inst, 0.0, 20, u=SINE)
    inst.free()
    return {"statuses": statuses, "message": msg, "kept": kept, "clean_after": after == clean_beam(beam)}


# --- the cases -----------------------------------------------------------------------------------

def repeated_bad_parameters(beam, ctrl, other):
    """Ten refusals on one instance (the second one crashed the host before), then a reset and a clean run."""
    inst = FMUInstance(beam, "x")
    statuses = []
    for k in range(10):
        name, value = (("beam_length", -1.0), ("n_elements", 0))[k % 2]
        statuses.append(call(inst.fmu.setInteger if name == "n_elements" else inst.fmu.setReal,
                             [inst.vr(name)], [value])[0])
    kept = inst.get_real(["beam_length"]) == [0.3]
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    inst.fmu.exitInitializationMode()
    statuses.append(call(inst.fmu.doStep, 0.0, 1e-3)[0])
    msg = errors(inst)[-1]
    inst.reset()
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    inst.fmu.exitInitializationMode()
    return finish_beam(inst, beam, statuses, msg, kept)


def nonfinite_inputs(beam, ctrl, other):
    inst = started(beam)
    before = inst.get_real(OUT)
    statuses = []
    for bad in (math.nan, math.inf, -math.inf):
        statuses.append(call(inst.fmu.setReal, [inst.vr("actuator_voltage")], [bad])[0])
        statuses.append(call(inst.fmu.doStep, 0.0, 1e-3)[0])
    kept = inst.get_real(OUT) == before
    msg = errors(inst)[-1]
    return finish_beam(inst, beam, statuses, msg, kept)


def bad_steps(beam, ctrl, other):
    inst = started(beam)
    before = inst.get_real(OUT)
    statuses = [call(inst.fmu.doStep, t, h)[0] for t, h in
                [(0.0, 0.0), (0.0, -1e-3), (0.0, math.nan), (0.0, 1e10), (5e-3, 1e-3), (math.nan, 1e-3)]]
    kept = inst.get_real(OUT) == before
    msg = " | ".join(errors(inst))
    return finish_beam(inst, beam, statuses, msg, kept)


def huge_step_is_exact(beam, ctrl, other):
    """A legal 1e6 s step: one closed-form step, finite, the beam at rest."""
    inst = started(beam)
    status = call(inst.fmu.doStep, 0.0, 1e6)[0]
    y = inst.get_real(OUT)
    inst.free()
    return {"statuses": [status], "message": "", "kept": all(math.isfinite(v) and abs(v) < 1e-30 for v in y),
            "clean_after": True}


def hostile_parameters(beam, ctrl, other):
    """Values that used to overflow, hang or exhaust memory: refused at once, the instance still good."""
    import time

    inst = FMUInstance(beam, "x")
    t0 = time.perf_counter()
    statuses = []
    for name, value in [("rayleigh_beta", 1e300), ("beam_youngs_modulus", 1e308), ("piezo_length", 1e-12),
                        ("n_elements", 2**31 - 1), ("n_elements", 2000)]:
        f = inst.fmu.setInteger if name == "n_elements" else inst.fmu.setReal
        statuses.append(call(f, [inst.vr(name)], [value])[0])
    fast = time.perf_counter() - t0 < 1.0
    msg = " | ".join(errors(inst))
    inst.free()
    return {"statuses": statuses, "message": msg, "kept": fast, "clean_after": True}


def fixed_parameter_after_init_and_terminate(beam, ctrl, other):
    inst = started(beam)
    statuses = [call(inst.fmu.setReal, [inst.vr("beam_length")], [0.5])[0],
                call(inst.fmu.doStep, 0.0, 1e-3)[0]]
    kept = inst.get_real(["beam_length"]) == [0.3]
    inst.fmu.setReal([inst.vr("beam_length")], [0.3])  # its own value: clears the refusal
    statuses.append(call(inst.fmu.doStep, 0.0, 1e-3)[0])
    inst.fmu.terminate()
    statuses.append(call(inst.fmu.doStep, 1e-3, 1e-3)[0])
    msg = " | ".join(errors(inst))
    inst.fmu.freeInstance()
    return {"statuses": statuses, "message": msg, "kept": kept, "clean_after": True}


def bad_states(beam, ctrl, other):
    """Garbage, a NaN input, another build's state: refused, nothing changed; a good state restores exactly."""
    a = started(beam, "a")
    for k in range(10):
        a.fmu.doStep(k * 1e-3, 1e-3)
    good = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
    ref = steps(a, 0.01, 20, u=SINE)
    o = started(other, "o")
    foreign = o.fmu.serializeFMUstate(o.fmu.getFMUstate())
    o.free()
    text = bytes(good).decode()
    nan_input = json.loads(text)
    nan_input["values"]["actuator_voltage"] = "NaN"
    nan_blob = text.replace(json.dumps(json.loads(text)["values"]), json.dumps(nan_input["values"]).replace(
        '"NaN"', "NaN"))
    b = started(beam, "b")
    before = b.get_real(OUT)
    statuses = []
    for blob in (b"not a state", nan_blob.encode(), bytes(foreign)):
        statuses.append(call(lambda d: b.fmu.setFMUstate(b.fmu.deSerializeFMUstate(d)), blob)[0])
        statuses.append(call(b.fmu.doStep, 0.0, 1e-3)[0])
    kept = b.get_real(OUT) == before
    msg = " | ".join(errors(b))
    b.fmu.setFMUstate(b.fmu.deSerializeFMUstate(good))
    after = steps(b, 0.01, 20, u=SINE)
    a.free()
    b.free()
    return {"statuses": statuses, "message": msg, "kept": kept, "clean_after": after == ref}


def sweep_with_refusals(beam, ctrl, other):
    """A sweep through CoSimulation where every third run is refused: the others exact, no crash."""
    ok, refused, statuses = [], 0, []
    with CoSimulation(beam, ctrl) as cs:
        for k in range(12):
            bad = k % 3 == 2
            try:
                r = cs.run(0.05, 1e-3, {"rayleigh_beta": -1.0 if bad else 1e-4})
                ok.append(r["tip_displacement"].tolist())
                statuses.append("ok")
            except CosimError as exc:
                refused += 1
                statuses.append("discard" if "discard" in str(exc) else str(exc))
                msg = str(exc)
    return {"statuses": statuses, "message": msg, "kept": refused == 4,
            "clean_after": all(r == ok[0] for r in ok)}


def controller_overflowing_input(beam, ctrl, other):
    """A sensor sample of 1e308 would make the observer infinite: refused, the state kept."""
    c = started(ctrl)
    rng = np.random.default_rng(1)
    ys = rng.normal(0, 1e-4, 30)
    clean = started(ctrl, "clean")
    ref = steps(clean, 0.0, 30, u=("sensor_voltage", lambda k: ys[k]))
    clean.free()
    steps(c, 0.0, 10, u=("sensor_voltage", lambda k: ys[k]))
    before = c.get_real(["actuator_voltage"])
    c.fmu.setReal([c.vr("sensor_voltage")], [1e308])
    statuses = [call(c.fmu.doStep, 0.01, 1e-3)[0]]
    kept = c.get_real(["actuator_voltage"]) == before
    after = steps(c, 0.01, 20, u=("sensor_voltage", lambda k: ys[10 + k]))
    msg = errors(c)[-1]
    c.free()
    return {"statuses": statuses, "message": msg, "kept": kept, "clean_after": after == ref[10:]}


def controller_bad_steps_and_parameters(beam, ctrl, other):
    c = FMUInstance(ctrl, "c")
    statuses = [call(c.fmu.setReal, [c.vr("sample_period")], [1e-300])[0],
                call(c.fmu.setReal, [c.vr("voltage_limit")], [math.inf])[0],
                call(c.fmu.setInteger, [c.vr("reduction_method")], [9])[0]]
    import time

    kept = c.get_real(["sample_period", "voltage_limit"]) == [1e-3, 100.0]
    before_reset = errors(c)
    c.reset()
    c.fmu.setupExperiment(startTime=2e4)
    c.fmu.enterInitializationMode()
    c.fmu.exitInitializationMode()
    c.fmu.setReal([c.vr("sensor_voltage")], [1e-4])
    t0 = time.perf_counter()
    statuses += [call(c.fmu.doStep, 2e4, 1e6)[0]]          # 1e9 samples in one step: O(1), not 1e9 calls
    fast = time.perf_counter() - t0 < 5.0
    t = 2e4 + 1e6
    statuses += [call(c.fmu.doStep, t, 1e-13)[0],          # a sliver of a sample period
                 call(c.fmu.doStep, t, 1e-5)[0],           # a divisor: fine
                 call(c.fmu.doStep, t + 2e-5, 1e-5)[0]]    # a skipped point at t = 1.02e6 s
    msg = " | ".join(before_reset + errors(c))
    c.free()
    return {"statuses": statuses, "message": msg, "kept": kept and fast, "clean_after": True}


CASES = {f.__name__: f for f in (repeated_bad_parameters, nonfinite_inputs, bad_steps, huge_step_is_exact,
                                 hostile_parameters, fixed_parameter_after_init_and_terminate, bad_states,
                                 sweep_with_refusals, controller_overflowing_input,
                                 controller_bad_steps_and_parameters)}

if __name__ == "__main__":
    case, beam, ctrl, other = sys.argv[1:5]
    print(json.dumps(CASES[case](beam, ctrl, other)))
