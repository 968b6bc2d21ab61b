"""Exits of the closed loop in a non-Python host: the C host of tests/chost, run many times.

    python benchmarks/bench_hosts.py [--runs 50] [--stop-time 10]

Builds both FMUs, compiles tests/chost/chost.c against FMPy's FMI 2.0 headers,
and runs the closed loop (10 s at 1 ms) in fresh processes, each on freshly
extracted FMUs (as fmusim and OMSimulator load them), with the environment
`smartbeam host-env` prints (libpython preloaded, site-packages on the path).
Counts clean exits (code 0, the expected numbers) and abnormal ones (a signal or
another code), and prints the wall time per run. Every other run sends the
host's stdout to /dev/null, where damage to the heap at exit shows more often.
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import tempfile
import time
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
CHOST = HERE.parent / "tests" / "chost" / "chost.c"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--stop-time", type=float, default=10.0)
    args = ap.parse_args(argv)
    import fmpy

    from smartbeam.export.pythonfmus import build_fmus
    from smartbeam.cosim.hostenv import libpython, site_packages

    lib = libpython()
    if lib is None:
        raise SystemExit("this Python has no shared libpython: a non-Python host cannot run pythonfmu FMUs")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        fmus = build_fmus(tmp / "fmus", verbose=False, ssp=False)
        exe = tmp / "chost"
        subprocess.run([shutil.which("cc") or "gcc", "-O2", "-std=c99", "-D_POSIX_C_SOURCE=200809L",
                        f"-I{Path(fmpy.__file__).parent / 'c-code'}", str(CHOST), "-o", str(exe), "-ldl", "-lm"],
                       check=True)
        def extract():  # afresh for every run, as fmusim and OMSimulator do
            dirs = []
            for model in ("SmartBeam", "AvcController"):
                d = tmp / model
                shutil.rmtree(d, ignore_errors=True)
                with zipfile.ZipFile(fmus[model]) as z:
                    z.extractall(d)
                dirs.append(str(d))
            return dirs

        env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
        env.update(LD_PRELOAD=lib, PYTHONPATH=os.pathsep.join(site_packages()))
        clean, abnormal, times, outputs = 0, [], [], set()
        for k in range(args.runs):
            # every other run with stdout on /dev/null: heap damage at exit shows there more often
            # (bundled hash-checked bytecode aborted 20 of 20 such runs, 1 of 30 piped ones)
            to_null = k % 2 == 1
            dirs = extract()
            t0 = time.perf_counter()
            p = subprocess.run([str(exe), *dirs, repr(args.stop_time), "0.001"], text=True, env=env, timeout=600,
                               stdout=subprocess.DEVNULL if to_null else subprocess.PIPE, stderr=subprocess.PIPE)
            times.append(time.perf_counter() - t0)
            if p.returncode == 0:
                clean += 1
                if not to_null:
                    outputs.add(p.stdout)
            else:
                abnormal.append((k, p.returncode, (p.stderr.strip().splitlines() or [""])[-1]))
        print(f"C host, closed loop {args.stop_time:g} s at 1 ms, {args.runs} runs: {clean} clean exits, "
              f"{len(abnormal)} abnormal; {len(outputs)} distinct result(s); wall time per run "
              f"{statistics.median(times):.3f} s ({min(times):.3f}–{max(times):.3f})")
        for k, rc, line in abnormal:
            print(f"  run {k}: exit {rc}: {line}")
        for out in outputs:
            print("  " + out.strip().replace("\n", "; "))


if __name__ == "__main__":
    main()
