"""The standalone C FMUs: cost in FMPy and in a C host, and clean exits from a bare C host.

    python benchmarks/bench_standalone.py [--repeat 5] [--runs 50] [--quick]

Measured side by side in this one run (median and spread, min–max; nothing is asserted: machines
are shared and noisy):

* FMPy, closed loop, per communication step: the standalone pair against the pythonfmu pair, and
  against two null C FMUs of the same interface -- the standalone FMUs' own FMI plumbing and
  model_data.* with model hooks that do nothing (``benchmarks/csrc/null_model.c``): the floor of
  a C FMU of this interface in FMPy;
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
    """A copy of the standalone ``fmu`` whose library is the null model compiled against its own sources."""
    from smartbeam.export.standalone import compile_flags, find_compiler

    d = extract(fmu, tmp / f"null_{fmu.stem}")
    (lib,) = (d / "binaries" / "linux64").glob("*.so")
    src = d / "sources"
    subprocess.run([*find_compiler(), *compile_flags(), f"-I{src}", f"-I{HERE / 'csrc'}",
                    '-DMODEL_HEADER="null_model.h"', *(str(src / f) for f in ("fmi2.c", "core.c", "model_data.c")),
                    str(HERE / "csrc" / "null_model.c"), "-o", str(lib), "-lm"], check=True)
    out = tmp / f"Null{fmu.name}"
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
        fine_fmus = build_fmus(tmp / "fine", fine, verbose=False, ssp=False, standalone=True)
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
