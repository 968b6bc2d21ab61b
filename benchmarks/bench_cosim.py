"""Co-simulation cost: ours against the FMI floor and a monolithic simulation; cold runs; scaling; start-up.

    python benchmarks/bench_cosim.py [--repeat 5] [--quick]

Every figure is measured in this one run, side by side, repeated; reported as
median and spread (min–max). No timing is asserted anywhere: machines are shared.
"""
from __future__ import annotations

import argparse
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from smartbeam.cosim.master import CoSimulation, FMUInstance  # imports numpy/scipy/control before the FMUs

HERE = Path(__file__).resolve().parent

# One cold closed loop in a fresh process: the FMUs' import, instantiation, initialisation and first
# step are all in the timed part (the host's own imports are not: they are the host's business).
COLD = """
import sys, time
from smartbeam.cosim.master import CoSimulation
t0 = time.perf_counter()
with CoSimulation(sys.argv[1], sys.argv[2]) as cs:
    cs.run(float(sys.argv[3]), 1e-3)
print(time.perf_counter() - t0)
"""


def cold(beam, ctrl, stop):
    out = subprocess.run([sys.executable, "-c", COLD, str(beam), str(ctrl), str(stop)], capture_output=True,
                         text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def timed(fn, repeat):
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def fmt(samples, scale=1.0, unit="s"):
    med = statistics.median(samples) * scale
    return f"{med:10.3f} {unit}  ({min(samples) * scale:.3f}–{max(samples) * scale:.3f})"


def build_null(tmp: Path):
    from pythonfmu import FmuBuilder

    sys.path.insert(0, str(HERE))
    return (FmuBuilder.build_FMU(HERE / "null_slaves.py", dest=tmp / "NullBeam.fmu"),
            FmuBuilder.build_FMU(HERE / "null_ctrl.py", dest=tmp / "NullController.fmu"))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="fewer steps and sizes (a smoke run)")
    ap.add_argument("--docs", action="store_true", help="also write the report to docs/_generated/bench_cosim.md")
    args = ap.parse_args(argv)
    rep = args.repeat
    stop = 1.0 if args.quick else 10.0
    n_steps = int(round(stop / 1e-3))
    print(f"machine: {platform.processor() or platform.machine()}, {platform.system()} {platform.release()}, "
          f"Python {platform.python_version()}; repeat {rep}; median (min–max)\n")
    from smartbeam.design.compensator import design_compensator, simulate
    from smartbeam.runtime.config import ControllerSettings, reference_config
    from smartbeam.export.pythonfmus import build_fmus
    from smartbeam.design.reduction import balanced_truncation

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        ours = build_fmus(tmp / "ours", verbose=False)
        null_beam, null_ctrl = build_null(tmp)

        # 1. closed loop vs FMI floor
        with CoSimulation(ours["SmartBeam"], ours["AvcController"]) as cs:
            cs.run(0.01, 1e-3)
            t_ours = timed(lambda: cs.run(stop, 1e-3), rep)
        with CoSimulation(null_beam, null_ctrl) as cs:
            cs.run(0.01, 1e-3)
            t_null = timed(lambda: cs.run(stop, 1e-3), rep)
        cfg = reference_config(2)
        red = balanced_truncation(cfg, 6)
        comp = design_compensator(red.A, red.B, red.C, ControllerSettings())
        t_mono = timed(lambda: simulate(cfg, comp, stop), rep)
        c_ours, c_null = [], []
        for _ in range(rep):  # interleaved, so that both see the same machine load
            c_ours.append(cold(ours["SmartBeam"], ours["AvcController"], stop))
            c_null.append(cold(null_beam, null_ctrl, stop))
        us = 1e6 / n_steps
        print(f"0. cold closed loop, {stop:g} s at 1 ms in a fresh process (FMU load, instantiation, "
              "initialisation and first step included):")
        print(f"   ours: {fmt(c_ours)}   null FMUs: {fmt(c_null)}")
        print(f"   ratio ours / floor (cold): {statistics.median(c_ours) / statistics.median(c_null):.2f}   "
              "(target ≤ 1.3)\n")
        print(f"1. closed loop, {stop:g} s at 1 ms ({n_steps} communication steps), warm, per step:")
        print(f"   ours (SmartBeam + AvcController): {fmt(t_ours, us, 'µs')}")
        print(f"   FMI floor (null FMUs, same master): {fmt(t_null, us, 'µs')}")
        print(f"   ratio ours / floor: {statistics.median(t_ours) / statistics.median(t_null):.2f}   (target ≤ 1.3)")
        print(f"2. monolithic (smartbeam.design.compensator.simulate): {fmt(t_mono, us, 'µs')}")
        print(f"   ratio co-simulation / monolithic: {statistics.median(t_ours) / statistics.median(t_mono):.2f}\n")

        # 3. scaling with the mesh (beam FMU alone)
        sizes = [4, 16, 64] if args.quick else [4, 16, 64, 256]
        k_steps = 200 if args.quick else 1000
        rows = []
        for n in sizes:
            init_t, step_t, first_t = [], [], []
            for _ in range(max(1, rep // 2)):
                t0 = time.perf_counter()
                inst = FMUInstance(ours["SmartBeam"], "beam")
                inst.set("n_elements", n)
                inst.fmu.setupExperiment(startTime=0.0)
                inst.fmu.enterInitializationMode()
                inst.fmu.exitInitializationMode()
                t1 = time.perf_counter()
                inst.fmu.doStep(0.0, 1e-3)  # the first step computes (and caches) the discretisation
                t2 = time.perf_counter()
                init_t.append(t2 - t0)
                first_t.append(t2 - t1)
                vr = [inst.vr("tip_displacement")]
                t0 = time.perf_counter()
                for k in range(1, k_steps + 1):
                    inst.fmu.doStep(k * 1e-3, 1e-3)
                    inst.fmu.getReal(vr)
                step_t.append((time.perf_counter() - t0) / k_steps)
                inst.free()
            rows.append((n, 4 * n, statistics.median(init_t), statistics.median(step_t), init_t, step_t, first_t))
        print("3. beam FMU vs mesh (instantiate + initialise + first step; the first step alone; "
              "then per doStep + getReal):")
        print("   n_elements  states   init [s] (min–max)          first step [ms]        step [µs] (min–max)")
        for n, ns, ti, ts, til, tsl, tfl in rows:
            print(f"   {n:10d} {ns:7d}   {ti:8.4f} ({min(til):.4f}–{max(til):.4f})   "
                  f"{statistics.median(tfl) * 1e3:7.3f} ({min(tfl) * 1e3:.3f}–{max(tfl) * 1e3:.3f})   "
                  f"{ts * 1e6:9.1f} ({min(tsl) * 1e6:.1f}–{max(tsl) * 1e6:.1f})")
        states = np.array([r[1] for r in rows], float)
        steps = np.array([r[3] for r in rows])
        inits = np.array([r[2] for r in rows])
        print(f"   fitted growth exponents (log-log, all sizes): "
              f"step ∝ states^{np.polyfit(np.log(states), np.log(steps), 1)[0]:.2f}, "
              f"init ∝ states^{np.polyfit(np.log(states), np.log(inits), 1)[0]:.2f}")
        print(f"   step cost ratio largest / smallest mesh: {steps[-1] / steps[0]:.1f}   (target ≤ 5 at 256 vs 4)\n")

        # 4. start-up and sweeps
        n_runs = 20 if args.quick else 100
        sweep_stop = 0.05

        def start(path):
            inst = FMUInstance(path, "x")
            inst.fmu.setupExperiment(startTime=0.0)
            inst.fmu.enterInitializationMode()
            inst.fmu.exitInitializationMode()
            return inst

        for model in ("SmartBeam", "AvcController"):
            ts = []
            for _ in range(rep):
                t0 = time.perf_counter()
                inst = start(ours[model])
                ts.append(time.perf_counter() - t0)
                inst.free()
            print(f"4. {model}: instantiate + initialise {fmt(ts, 1e3, 'ms')}")
        betas = np.linspace(5e-5, 2e-4, n_runs)

        def reuse():
            with CoSimulation(ours["SmartBeam"], ours["AvcController"]) as cs:
                for b in betas:
                    cs.run(sweep_stop, 1e-3, {"rayleigh_beta": b})

        def fresh():
            for b in betas:
                with CoSimulation(ours["SmartBeam"], ours["AvcController"]) as cs:
                    cs.run(sweep_stop, 1e-3, {"rayleigh_beta": b})

        t_reuse = timed(reuse, max(1, rep // 2))
        t_fresh = timed(fresh, max(1, rep // 2))
        print(f"   sweep of {n_runs} closed-loop runs of {sweep_stop:g} s, per run: reuse (fmi2Reset) "
              f"{fmt(t_reuse, 1e3 / n_runs, 'ms')}, re-instantiate {fmt(t_fresh, 1e3 / n_runs, 'ms')}")
        print(f"   ratio reuse / re-instantiate: {statistics.median(t_reuse) / statistics.median(t_fresh):.2f}"
              "   (target ≤ 0.3)")


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import _docs  # --docs: the report also goes to docs/_generated/bench_cosim.md, stamped

    command = " ".join(["python benchmarks/bench_cosim.py", *sys.argv[1:]])
    with _docs.captured("bench_cosim", command, "--docs" in sys.argv[1:]):
        rc = main()
    sys.exit(rc)
