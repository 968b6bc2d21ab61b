"""The standalone build with and without the compile cache (``SMARTBEAM_COMPILE_CACHE``).

    python benchmarks/bench_compile_cache.py [--runs 3] [--docs]

The reference case's standalone FMUs (every model, FMI 2.0 and 3.0, and the Windows library when MinGW-w64
is installed), built ``--runs`` times with no cache and ``--runs`` times from a warm cache, alternating, in
one process (the build records are made once, before the clock). Prints the median and spread of each and
their ratio. ``--docs`` writes the table to ``docs/_generated/bench_compile_cache.md``, stamped with the
machine, the Python and the commit.
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    from smartbeam.export.compilecache import CACHE_ENV
    from smartbeam.export.pythonfmus import build_records
    from smartbeam.export.standalone import build_standalone

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--docs", action="store_true", help="write the table to docs/_generated/bench_compile_cache.md")
    args = ap.parse_args(argv)
    records = build_records()
    cache = Path(tempfile.mkdtemp(prefix="smartbeam_bench_cache_"))
    times: dict[str, list[float]] = {"no cache": [], "warm cache": []}
    try:
        os.environ[CACHE_ENV] = str(cache)
        with tempfile.TemporaryDirectory() as tmp:  # fill the cache (not timed)
            built = build_standalone(tmp, records, verbose=False, check=False)
        n_fmus = len(built)
        for k in range(args.runs):
            for label in times:
                if label == "no cache":
                    os.environ.pop(CACHE_ENV, None)
                else:
                    os.environ[CACHE_ENV] = str(cache)
                with tempfile.TemporaryDirectory() as tmp:
                    t0 = time.perf_counter()
                    build_standalone(tmp, records, verbose=False, check=False)
                    times[label].append(time.perf_counter() - t0)
                print(f"run {k + 1}: {label:10s} {times[label][-1]:6.2f} s", flush=True)
    finally:
        os.environ.pop(CACHE_ENV, None)
        shutil.rmtree(cache, ignore_errors=True)
    med = {label: statistics.median(t) for label, t in times.items()}
    lines = ["| build | median [s] | min–max [s] | against no cache |", "|---|---|---|---|"]
    lines += [f"| {label} | {med[label]:.2f} | {min(t):.2f}–{max(t):.2f} | {med[label] / med['no cache']:.3f} |"
              for label, t in times.items()]
    table = "\n".join(lines)
    note = (f"\n\n{n_fmus} FMUs (the reference case, every model, FMI 2.0 and 3.0"
            f"{', with the Windows library' if shutil.which('x86_64-w64-mingw32-gcc') else ''}); "
            f"{args.runs} runs of each, alternating, in one process; FMPy validation off.")
    print("\n" + table + note)
    if args.docs:
        sys.path.insert(0, str(ROOT / "benchmarks"))
        import _docs

        _docs.write("bench_compile_cache", table + note,
                    f"python benchmarks/bench_compile_cache.py --runs {args.runs} --docs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
