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

from smartbeam.cosim.master import CoSimulation, CosimError, FMUInstance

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
        rows.append(inst.get_real(OUT if "actuator_voltage" in inst.variables and "tip_force" in inst.variables
                                  else ["actuator_voltage"] if "actuator_voltage" in inst.variables
                                  else ["tip_force"]))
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


def close(a, b, rtol=1e-12):
    """Rows of outputs ``a`` within ``rtol`` of the largest magnitude in ``b`` (and b not all zero)."""
    scale = max(abs(v) for row in b for v in row)
    return scale > 0 and all(abs(x - y) <= rtol * scale for ra, rb in zip(a, b) for x, y in zip(ra, rb)) \
        and len(a) == len(b)


def huge_step_is_exact(beam, ctrl, other):
    """A legal 1e6 s step: one closed-form step, finite, the beam at rest; from there it runs as a beam at rest."""
    inst = started(beam)
    status = call(inst.fmu.doStep, 0.0, 1e6)[0]
    y = inst.get_real(OUT)
    after = steps(inst, 1e6, 20, u=SINE)  # what is left of the initial deflection (~1e-219 m) is below round-off
    inst.free()
    return {"statuses": [status], "message": "", "kept": all(math.isfinite(v) and abs(v) < 1e-30 for v in y),
            "clean_after": close(after, clean_beam(beam, initial_tip_displacement=0.0))}


def hostile_parameters(beam, ctrl, other):
    """Values that used to overflow, hang or exhaust memory: refused by their bounds when set (before any
    assembly, which waits for fmi2ExitInitializationMode), the values kept; then a clean run."""
    inst = FMUInstance(beam, "x")
    statuses = []
    for name, value in [("rayleigh_beta", 1e300), ("beam_youngs_modulus", 1e308), ("piezo_length", 1e-12),
                        ("n_elements", 2**31 - 1), ("n_elements", 2000)]:
        f = inst.fmu.setInteger if name == "n_elements" else inst.fmu.setReal
        statuses.append(call(f, [inst.vr(name)], [value])[0])
    start = {n: float(inst.variables[n].start) for n in ("rayleigh_beta", "beam_youngs_modulus", "piezo_length")}
    kept = (inst.get_real(list(start)) == list(start.values())
            and inst.fmu.getInteger([inst.vr("n_elements")]) == [int(inst.variables["n_elements"].start)])
    msg = " | ".join(errors(inst))
    # each refusal is pending for its variable until it gets a good value: the start values clear them
    for name, value in start.items():
        inst.fmu.setReal([inst.vr(name)], [value])
    inst.fmu.setInteger([inst.vr("n_elements")], [int(inst.variables["n_elements"].start)])
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    inst.fmu.exitInitializationMode()
    return finish_beam(inst, beam, statuses, msg, kept)


def fixed_parameter_after_init_and_terminate(beam, ctrl, other):
    inst = started(beam)
    statuses = [call(inst.fmu.setReal, [inst.vr("beam_length")], [0.5])[0],
                call(inst.fmu.doStep, 0.0, 1e-3)[0]]
    kept = inst.get_real(["beam_length"]) == [0.3]
    inst.fmu.setReal([inst.vr("beam_length")], [0.3])  # its own value: clears the refusal
    statuses.append(call(inst.fmu.doStep, 0.0, 1e-3)[0])
    first = inst.get_real(OUT)  # the first step of a clean run (SINE starts at sin 0 = 0 V)
    inst.fmu.terminate()
    statuses.append(call(inst.fmu.doStep, 1e-3, 1e-3)[0])
    kept = kept and inst.get_real(OUT) == first
    msg = " | ".join(errors(inst))
    clean = clean_beam(beam)
    inst.reset()
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    inst.fmu.exitInitializationMode()
    r = finish_beam(inst, beam, statuses, msg, kept)
    r["clean_after"] = r["clean_after"] and first == clean[0]
    return r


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
    kept = c.get_real(["sample_period", "voltage_limit"]) == [1e-3, 100.0]
    before_reset = errors(c)
    c.reset()
    c.fmu.setupExperiment(startTime=2e4)
    c.fmu.enterInitializationMode()
    c.fmu.exitInitializationMode()
    y = 1e-6  # a held sensor sample whose command does not saturate
    c.fmu.setReal([c.vr("sensor_voltage")], [y])
    statuses += [call(c.fmu.doStep, 2e4, 1e6)[0]]          # 1e9 samples in one step: O(1), not 1e9 calls
    u_long = c.get_real(["actuator_voltage"])[0]
    # the loop settles within seconds: 1e4 samples (10 s) on a fresh instance give the same command, bit
    # for bit (a hang or an O(1e9) loop would time the case out)
    ref = started(ctrl, "ref", start=2e4)
    ref.fmu.setReal([ref.vr("sensor_voltage")], [y])
    ref.fmu.doStep(2e4, 10.0)
    settled = ref.get_real(["actuator_voltage"])[0] == u_long and 0.0 < abs(u_long) < 100.0
    ref.free()
    t = 2e4 + 1e6
    statuses += [call(c.fmu.doStep, t, 1e-13)[0],          # a sliver of a sample period
                 call(c.fmu.doStep, t, 1e-5)[0],           # a divisor: fine
                 call(c.fmu.doStep, t + 2e-5, 1e-5)[0]]    # a skipped point at t = 1.02e6 s
    msg = " | ".join(before_reset + errors(c))
    # a clean instance taking only the accepted steps; then both run on with the same samples, bit for bit
    clean = started(ctrl, "clean", start=2e4)
    clean.fmu.setReal([clean.vr("sensor_voltage")], [y])
    clean.fmu.doStep(2e4, 1e6)
    clean.fmu.doStep(t, 1e-5)
    ys = np.random.default_rng(2).normal(0, 1e-6, 200)
    runs = [steps(inst, t + 1e-5, 200, h=1e-5, u=("sensor_voltage", lambda k: ys[k])) for inst in (c, clean)]
    c.free()
    clean.free()
    return {"statuses": statuses, "message": msg, "kept": kept and settled, "clean_after": runs[0] == runs[1]}


def _set_string(inst, vrs, raw):
    """fmi2SetString through the C API (FMPy's wrapper encodes str only); the FMI status name."""
    from fmpy.fmi2 import fmi2String, fmi2ValueReference

    n = len(vrs)
    return STATUS.get(inst.fmu.dll.fmi2SetString(inst.fmu.component, (fmi2ValueReference * n)(*vrs), n,
                                                 (fmi2String * n)(*raw)), "?")


def set_string_not_utf8(beam, ctrl, other):
    """fmi2SetString with bytes that are not UTF-8 (pythonfmu decodes them before our slave runs): refused and
    logged, never fatal; the second and third calls (the second killed the host) too, on both FMUs; then a clean
    run."""
    inst = started(beam)
    before = inst.get_real(OUT)
    statuses = [_set_string(inst, [0], [b"\xff\xfe"]) for _ in range(3)]
    statuses.append(_set_string(inst, [1, 2], [b"ok", b"\xc3("]))  # one good, one bad
    statuses.append(call(inst.fmu.doStep, 0.0, 1e-3)[0])
    kept = inst.get_real(OUT) != before  # the step was taken: nothing pending, the instance steps
    inst.free()
    # the controller too (its instances keep their attributes in a dictionary of their own: it crashed the host)
    c = started(ctrl)
    statuses += [_set_string(c, [0], [b"\xff\xfe"]) for _ in range(3)]
    statuses.append(call(c.fmu.doStep, 0.0, 1e-3)[0])
    kept = kept and len(errors(c)) == 3
    c.free()
    inst = started(beam)
    for _ in range(2):
        _set_string(inst, [0], [b"\xff\xfe"])
    msg = " | ".join(errors(inst))
    return finish_beam(inst, beam, statuses, msg, kept)


def _source(beam):
    from pathlib import Path

    return str(Path(beam).with_name("TipForce.fmu"))


def _edited(inst, blob, key, value):
    """Set the state ``blob`` with ``key`` replaced by ``value``; True if the FMU refused it."""
    s = json.loads(bytes(blob))
    s[key] = value
    n = len(errors(inst))
    state = inst.fmu.deSerializeFMUstate(json.dumps(s).encode())
    inst.fmu.setFMUstate(state)
    inst.fmu.freeFMUstate(state)
    return any("fmi2SetFMUstate refused" in m for m in errors(inst)[n:])


def null_model_parts(beam, ctrl, other):
    """A state taken in step mode with any of its entries -- the model part above all -- replaced by null:
    refused with the instance unchanged (it used to be accepted for the beam's plant state and the source's
    grid, leaving an instance that only discards until fmi2Reset), or accepted and it steps."""
    statuses, kept, clean, msgs = [], True, True, []
    for path, part, u in ((beam, "x", SINE), (ctrl, "law", ("sensor_voltage", lambda k: 1e-5 * math.sin(k))),
                          (_source(beam), "grid", None)):
        a = started(path, "a")
        steps(a, 0.0, 10, u=u)
        good = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
        ref = steps(a, 0.01, 10, u=u)
        names = [v for v in a.variables if a.variables[v].causality == "output"]
        for key in json.loads(bytes(good)):
            a.fmu.setFMUstate(a.fmu.deSerializeFMUstate(good))
            before = a.get_real(names)
            refused = _edited(a, good, key, None)
            status = call(a.fmu.doStep, 0.01, 1e-3)[0]
            if key == part:
                statuses += ["refused" if refused else "accepted", status]
            # refused: nothing changed and every doStep says so; accepted: it steps
            kept &= (status == "discard" and a.get_real(names) == before) if refused else status == "ok"
        a.fmu.setFMUstate(a.fmu.deSerializeFMUstate(good))
        clean &= steps(a, 0.01, 10, u=u) == ref
        msgs += errors(a)
        a.free()
    return {"statuses": statuses, "message": " | ".join(msgs), "kept": kept, "clean_after": clean}


def huge_inputs(beam, ctrl, other):
    """tip_force = 1e308, 1e200, -1e308, 1e6: a step whose modal load would not be finite is refused (the
    state kept), the others taken (linear: 1e200 N gives 1e200 times the response to 1 N); both kinds alike."""
    def first_step(force):
        inst = started(beam)
        y0 = inst.get_real(OUT)
        inst.fmu.setReal([inst.vr("tip_force")], [force])
        status = call(inst.fmu.doStep, 0.0, 1e-3)[0]
        return inst, y0, status, inst.get_real(OUT)

    statuses, kept, clean, msgs = [], True, True, []
    zero, one = (first_step(f) for f in (0.0, 1.0))
    for r in (zero, one):
        r[0].free()
    zero, unit = zero[3], [b - a for a, b in zip(zero[3], one[3])]  # the response to 0 N, and to 1 N more
    for force in (1e308, 1e200, -1e308, 1e6):
        inst, y0, status, y = first_step(force)
        statuses.append(status)
        if status == "discard":
            kept &= y == y0
            inst.fmu.setReal([inst.vr("tip_force")], [0.0])
            msgs += errors(inst)
            clean &= finish_beam(inst, beam, [], "", True)["clean_after"]
        else:
            kept &= all(abs((v - v0) / force - w) <= 1e-9 * max(abs(x) for x in unit)
                        for v, v0, w in zip(y, zero, unit))
            inst.free()
    return {"statuses": statuses, "message": " | ".join(msgs), "kept": kept, "clean_after": clean}


EXTREMES = (1.7976931348623157e308, -1.7976931348623157e308, 1e308, -1e308, 5e-324, 2.2250738585072014e-308, 0.0)


def fuzzed_states(blob: bytes, rng, flips: int, randoms: int):
    """Hostile variants of a serialised state: every truncation, ``flips`` single bit flips (seeded), random
    buffers, and every number of it replaced by each of EXTREMES."""
    import re

    for n in range(len(blob)):
        yield blob[:n]
    for pos in rng.choice(len(blob) * 8, size=min(flips, len(blob) * 8), replace=False):
        b = bytearray(blob)
        b[pos // 8] ^= 1 << (pos % 8)
        yield bytes(b)
    for _ in range(randoms):
        yield rng.integers(0, 256, int(rng.integers(0, 2 * len(blob)))).astype(np.uint8).tobytes()
    text = blob.decode()
    for m in re.finditer(rb"-?\d+(\.\d+)?([eE][-+]?\d+)?", blob):
        for v in EXTREMES:
            yield (text[:m.start()] + repr(v) + text[m.end():]).encode()


FEEDTHROUGH = ("clamp_force", "clamp_moment")


def state_fuzzing(beam, ctrl, other):
    """Through FMPy's low-level API, for the three Python FMUs: every fuzzed serialised state is refused or
    gives finite outputs after a step; the host survives; a good state then restores the run bit for bit."""
    rng = np.random.default_rng(20)
    statuses, kept, clean, msgs = [], True, True, []
    for path, u in ((beam, SINE), (ctrl, ("sensor_voltage", lambda k: 1e-5 * math.sin(k))), (_source(beam), None)):
        a = started(path, "a")
        steps(a, 0.0, 10, u=u)
        good = bytes(a.fmu.serializeFMUstate(a.fmu.getFMUstate()))
        ref = steps(a, 0.01, 10, u=u)
        names = [v for v in a.variables if a.variables[v].causality == "output"]
        accepted = refused = 0
        for blob in fuzzed_states(good, rng, flips=800, randoms=100):
            n = len(errors(a))
            state = a.fmu.deSerializeFMUstate(blob)
            a.fmu.setFMUstate(state)
            a.fmu.freeFMUstate(state)
            if any("fmi2SetFMUstate refused" in m for m in errors(a)[n:]):
                refused += 1
                continue
            accepted += 1
            t = json.loads(blob)["time"]
            status = call(a.fmu.doStep, t, 1e-3)[0]
            y = a.get_real(names)
            # the loads on the support follow the inputs directly: at inputs whose step is refused (a modal load
            # not finite, the "discard") they need not be finite either; every other output must be
            checked = [v for n, v in zip(names, y) if status != "discard" or n not in FEEDTHROUGH]
            if status not in ("ok", "discard") or not all(math.isfinite(v) for v in checked):
                kept = False
                msgs.append(f"{path}: accepted state {blob[:200]!r} gave {status}, {y}")
        statuses.append((accepted > 0, refused > 0))
        a.fmu.setFMUstate(a.fmu.deSerializeFMUstate(good))
        clean &= steps(a, 0.01, 10, u=u) == ref
        msgs += errors(a)[-3:]
        a.free()
    return {"statuses": statuses, "message": " | ".join(msgs), "kept": kept, "clean_after": clean}


def format_strings_in_logged_text(beam, ctrl, other):
    """Text that reaches a log message from outside -- a state's strings ("%n%n%s" as the control law, the
    mode, the actuator model), fmi2SetString of "%n%s%n" -- is logged as written: the FMI logger takes a
    printf format, and an unescaped "%n" in the controller's refusal crashed the host (SIGSEGV, found by the
    state fuzzing). Refused, the host survives, the instances then run clean."""
    statuses, msgs, kept = [], [], True
    hostile = "%n%n%s%s%x"
    c = started(ctrl, "c")
    steps(c, 0.0, 5, u=("sensor_voltage", lambda k: 1e-5 * math.sin(k)))
    good = bytes(c.fmu.serializeFMUstate(c.fmu.getFMUstate()))
    for key, value in (("params", {**json.loads(good)["params"], "control_law": hostile}), ("mode", hostile),
                       ("stamp", hostile)):
        statuses.append("refused" if _edited(c, good, key, value) else "accepted")
    msgs += errors(c)
    c.free()
    b = started(beam, "b")
    bgood = bytes(b.fmu.serializeFMUstate(b.fmu.getFMUstate()))
    params = {**json.loads(bgood)["params"], "actuator_model": hostile}
    statuses.append("refused" if _edited(b, bgood, "params", params) else "accepted")
    statuses.append(_set_string(b, [0], [hostile.encode()]))
    msgs += errors(b)
    kept = len(msgs) >= 5 and all(hostile in m for m in msgs[:4])
    state = b.fmu.deSerializeFMUstate(bgood)  # the good state clears the pending refusal
    b.fmu.setFMUstate(state)
    b.fmu.freeFMUstate(state)
    return finish_beam(b, beam, statuses, " | ".join(msgs), kept)


CASES = {f.__name__: f for f in (repeated_bad_parameters, nonfinite_inputs, bad_steps, huge_step_is_exact,
                                 hostile_parameters, fixed_parameter_after_init_and_terminate, bad_states,
                                 sweep_with_refusals, controller_overflowing_input,
                                 controller_bad_steps_and_parameters, set_string_not_utf8, null_model_parts,
                                 huge_inputs, state_fuzzing, format_strings_in_logged_text)}

if __name__ == "__main__":
    case, beam, ctrl, other = sys.argv[1:5]
    print(json.dumps(CASES[case](beam, ctrl, other)))
