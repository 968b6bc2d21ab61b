"""The standalone C FMUs: cost in FMPy and in a C host, and clean exits from a bare C host.

    python benchmarks/bench_standalone.py [--repeat 5] [--runs 50] [--quick]

Measured side by side in this one run (median and spread, min–max; nothing is asserted: machines
are shared and noisy):

* FMPy, closed loop, per communication step: the standalone pair against the pythonfmu pair, and
  against two null C FMUs of the same interface -- the standalone FMUs' own FMI plumbing and
  model_data.* with model hooks that do nothing (``benchmarks/csrc/null_model.c``): the floor of
  a C FMU of this interface in FMPy;
* FMPy, the beam alone, per call cycle of each interface (FMI 2.0 and 3.0, Co-Simulation and Model
  Exchange) against a null C FMU of the same standard, interface and number of states;
* a C host, per step of the beam: through the FMI calls (set the input, ``fmi2DoStep``, get the
  three outputs) against the bare modal update without FMI (``benchmarks/csrc/bench_cstep.c``),
  at 4 and 64 elements;
* exits: the closed loop in the C host ``tests/chost/chost.c`` with an empty environment (no
  ``LD_PRELOAD``, no ``PYTHONPATH``), FMUs extracted afresh for every run, every other run with
  stdout on /dev/null.
"""
from __future__ import annotations

import argparse
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

from smartbeam.cosim.master import CoSimulation  # imports numpy/scipy/control before the FMUs

HERE = Path(__file__).resolve().parent
CHOST = HERE.parent / "tests" / "chost" / "chost.c"


def fmt(samples, scale=1.0, unit="µs"):
    med = statistics.median(samples) * scale
    return f"{med:9.2f} {unit}  ({min(samples) * scale:.2f}–{max(samples) * scale:.2f})"


def extract(fmu: Path, where: Path) -> Path:
    where.mkdir(parents=True)
    with zipfile.ZipFile(fmu) as z:
        z.extractall(where)
    return where


def null_fmu(fmu: Path, tmp: Path) -> Path:
    """A copy of the standalone ``fmu`` (FMI 2.0 or 3.0) whose library is the null model compiled against its
    own sources, with as many continuous states."""
    from fmpy import read_model_description

    from smartbeam.export.standalone import compile_flags, find_compiler

    fmi3 = fmu.parent.name == "fmi3"
    d = extract(fmu, tmp / f"null_{'3' if fmi3 else '2'}_{fmu.stem}")
    (lib,) = (d / "binaries" / ("x86_64-linux" if fmi3 else "linux64")).glob("*.so")
    src = d / "sources"
    nx = len(read_model_description(str(fmu)).derivatives)
    subprocess.run([*find_compiler(), *compile_flags(), f"-I{src}", f"-I{HERE / 'csrc'}",
                    '-DMODEL_HEADER="null_model.h"', f"-DNULL_NX={nx}",
                    *(str(src / f) for f in ("fmi3.c" if fmi3 else "fmi2.c", "core.c", "model_data.c")),
                    str(HERE / "csrc" / "null_model.c"), "-o", str(lib), "-lm"], check=True)
    out = tmp / f"Null{'3' if fmi3 else ''}{fmu.name}"
    with zipfile.ZipFile(out, "w") as z:
        for p in sorted(d.rglob("*")):
            if p.is_file():
                z.write(p, p.relative_to(d).as_posix())
    return out


def per_step(pair, stop, repeat):
    n = int(round(stop / 1e-3))
    with CoSimulation(*pair) as cs:
        cs.run(0.1, 1e-3)  # warm: loaded, instantiated, first run done
        out = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            cs.run(stop, 1e-3)
            out.append((time.perf_counter() - t0) / n)
    return out


def interface_cycle(fmu: Path, interface: str, tmp: Path, n: int, repeat: int) -> list[float]:
    """Seconds per call cycle of the beam ``fmu`` through FMPy's low-level FMI calls: Co-Simulation
    (set the actuator voltage, one step of 1 ms, get the three outputs) or Model Exchange (set the
    time and the states, get the derivatives and the three outputs: one right-hand side as a solver
    evaluates it)."""
    import ctypes

    from fmpy import extract as fmpy_extract
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Model, FMU2Slave
    from fmpy.fmi3 import FMU3Model, FMU3Slave

    md = read_model_description(str(fmu))
    fmi3 = md.fmiVersion.startswith("3")
    me = interface == "ModelExchange"
    cls = {(False, False): FMU2Slave, (False, True): FMU2Model, (True, False): FMU3Slave,
           (True, True): FMU3Model}[(fmi3, me)]
    ident = (md.modelExchange if me else md.coSimulation).modelIdentifier
    inst = cls(guid=md.guid, unzipDirectory=fmpy_extract(str(fmu), str(tmp / f"cyc_{fmu.parent.name}_{fmu.stem}"
                                                                            f"_{interface}")),
               modelIdentifier=ident, instanceName="bench")
    inst.instantiate()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [vr["sensor_voltage"], vr["tip_displacement"], vr["tip_velocity"]]
    get = inst.getFloat64 if fmi3 else inst.getReal
    set_ = inst.setFloat64 if fmi3 else inst.setReal
    if fmi3:
        inst.enterInitializationMode(startTime=0.0)
    else:
        inst.setupExperiment(startTime=0.0)
        inst.enterInitializationMode()
    inst.exitInitializationMode()
    nx = len(md.derivatives)
    x = (ctypes.c_double * max(nx, 1))()
    dx = (ctypes.c_double * max(nx, 1))()
    if me:
        inst.updateDiscreteStates() if fmi3 else inst.newDiscreteStates()
        inst.enterContinuousTimeMode()
        inst.getContinuousStates(x, nx)
    get_dx = (inst.getContinuousStateDerivatives if fmi3 else inst.getDerivatives) if me else None
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for k in range(n):
            if me:
                inst.setTime(k * 1e-3)
                inst.setContinuousStates(x, nx)
                get_dx(dx, nx)
            else:
                set_([vr["actuator_voltage"]], [0.0])
                inst.doStep(k * 1e-3 + len(out) * n * 1e-3, 1e-3)
            get(outs)
        out.append((time.perf_counter() - t0) / n)
    inst.terminate()
    inst.freeInstance()
    return out


def c_step(fmu: Path, tmp: Path, steps: int, repeat: int):
    from smartbeam.export.standalone import find_compiler

    d = extract(fmu, tmp / f"cstep_{fmu.parent.parent.name}")
    exe = tmp / f"bench_cstep_{fmu.parent.parent.name}"
    subprocess.run([*find_compiler(), "-O2", "-std=c99", "-D_POSIX_C_SOURCE=200809L", f"-I{d / 'sources'}",
                    str(HERE / "csrc" / "bench_cstep.c"), "-o", str(exe), "-lm"], check=True)
    out = subprocess.run([str(exe), str(steps), str(repeat)], capture_output=True, text=True, check=True).stdout
    return {line.split()[0]: float(line.split()[1]) for line in out.splitlines()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--runs", type=int, default=50, help="bare C host runs")
    ap.add_argument("--quick", action="store_true", help="shorter runs (a smoke run)")
    ap.add_argument("--docs", action="store_true", help="also write the report to docs/_generated/bench_standalone.md")
    args = ap.parse_args(argv)
    from smartbeam.runtime.config import SmartBeamConfig, reference_config
    from smartbeam.export.pythonfmus import build_fmus
    from smartbeam.export.standalone import find_compiler

    stop = 1.0 if args.quick else 10.0
    print(f"machine: {platform.processor() or platform.machine()}, {platform.system()} {platform.release()}, "
          f"Python {platform.python_version()}; repeat {args.repeat}; median (min–max)\n", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        print("building the FMUs ...", flush=True)
        ref = build_fmus(tmp / "ref", verbose=False, ssp=False, standalone=True)
        fine = SmartBeamConfig.from_parameters({**reference_config(2).to_parameters(), "n_elements": 64})
        fine_fmus = build_fmus(tmp / "fine", fine, verbose=False, ssp=False, standalone=True, fmi_versions=("2.0",))
        null = (null_fmu(ref["standalone/SmartBeam"], tmp), null_fmu(ref["standalone/AvcController"], tmp))

        pairs = {"pythonfmu pair": (ref["SmartBeam"], ref["AvcController"]),
                 "standalone pair": (ref["standalone/SmartBeam"], ref["standalone/AvcController"]),
                 "null C pair": null}
        print(f"\nFMPy, closed loop, {stop:g} s at h = 1 ms, per communication step (both FMUs, the master's "
              "loop included):")
        res = {name: per_step(pair, stop, args.repeat) for name, pair in pairs.items()}
        for name, t in res.items():
            print(f"  {name:16s} {fmt(t, 1e6)}")
        med = {k: statistics.median(v) for k, v in res.items()}
        print(f"  standalone / null C pair:    {med['standalone pair'] / med['null C pair']:.3f}   (target <= 1.2)")
        print(f"  pythonfmu / standalone pair: {med['pythonfmu pair'] / med['standalone pair']:.2f}")

        cycles = 2_000 if args.quick else 20_000
        print(f"\nFMPy, the beam alone, per call cycle ({cycles} cycles; CS: set input, doStep, get 3 outputs; ME: "
              "setTime, setContinuousStates, getDerivatives, get 3 outputs), against a null C FMU of the same "
              "standard, interface and number of states:")
        for label, key in (("FMI 2.0", "standalone/SmartBeam"), ("FMI 3.0", "standalone/fmi3/SmartBeam")):
            null_beam = null[0] if key == "standalone/SmartBeam" else null_fmu(ref[key], tmp)
            for interface in ("CoSimulation", "ModelExchange"):
                ours = interface_cycle(ref[key], interface, tmp, cycles, args.repeat)
                floor = interface_cycle(null_beam, interface, tmp / "null", cycles, args.repeat)
                ratio = statistics.median(ours) / statistics.median(floor)
                print(f"  {label} {interface:14s} {fmt(ours, 1e6)}  null {fmt(floor, 1e6)}  ratio {ratio:.3f}   "
                      "(target <= 1.2)")

        steps = 20_000 if args.quick else 200_000
        print(f"\nC host, the beam alone, {steps} steps, per step: through FMI (setReal, fmi2DoStep, getReal of "
              "3 outputs) and the bare modal update:")
        for label, fmus in (("4 elements", ref), ("64 elements", fine_fmus)):
            r = c_step(fmus["standalone/SmartBeam"], tmp, steps, args.repeat)
            print(f"  {label:12s} ({int(r['modes']):3d} modes): FMI {r['fmi_ns_per_step']:8.1f} ns, bare "
                  f"{r['bare_ns_per_step']:8.1f} ns, ratio {r['fmi_ns_per_step'] / r['bare_ns_per_step']:.2f}")

        exe = tmp / "chost"
        subprocess.run([*find_compiler(), "-O2", "-std=c99", "-D_POSIX_C_SOURCE=200809L",
                        f"-I{Path(__import__('fmpy').__file__).parent / 'c-code'}", str(CHOST), "-o", str(exe),
                        "-ldl", "-lm"], check=True)
        clean, outputs = 0, set()
        for k in range(args.runs):
            run = tmp / "runs" / str(k)
            b = extract(ref["standalone/SmartBeam"], run / "b")
            c = extract(ref["standalone/AvcController"], run / "c")
            to_null = k % 2 == 1
            p = subprocess.run([str(exe), str(b), str(c), str(stop), "0.001"], env={}, text=True, timeout=120,
                               stdout=subprocess.DEVNULL if to_null else subprocess.PIPE, stderr=subprocess.PIPE)
            clean += p.returncode == 0
            if not to_null and p.returncode == 0:
                outputs.add(p.stdout)
        print(f"\nbare C host (empty environment, fresh extraction, every other run stdout to /dev/null): "
              f"{clean} of {args.runs} runs exited cleanly; {len(outputs)} distinct result(s)")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import _docs  # --docs: the report also goes to docs/_generated/bench_standalone.md, stamped

    command = " ".join(["python benchmarks/bench_standalone.py", *sys.argv[1:]])
    with _docs.captured("bench_standalone", command, "--docs" in sys.argv[1:]):
        rc = main()
    sys.exit(rc)
