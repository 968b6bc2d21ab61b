"""Build time against the number of elements: both FMUs (every design, the full-plant checks, packaging and
FMPy validation) for the reference beam, patch on element 2, at 4, 16, 64 and 256 elements.

    python benchmarks/bench_build.py [--elements 4 16 64 256] [--docs]

Measured side by side in one process (after one warm-up build, so imports are not counted): the seconds of
``build_fmus`` from cold design caches, of the designs alone (``build_records``, also cold: measured first),
and each build's ratio to the 4-element build. ``--docs`` writes the table to
``docs/_generated/bench_build.md``, stamped with the machine, the Python and the commit (the documentation
includes that file: its table is this script's output, never typed by hand).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def measure(n: int) -> tuple[float, float]:
    from smartbeam.runtime.config import SmartBeamConfig, reference_config
    from smartbeam.export.pythonfmus import build_fmus, build_records

    cfg = reference_config(2) if n == 4 else SmartBeamConfig.from_parameters({"n_elements": n}, reference_config(2))
    t0 = time.perf_counter()
    build_records(cfg)
    design = time.perf_counter() - t0
    from smartbeam.design import compensator, reduction, statespace  # a cold build: nothing cached

    for f in (statespace.full_modal_model, statespace.sampled_plant, reduction._balanced):
        f.cache_clear()
    compensator._POLES.clear()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        build_fmus(tmp, cfg, verbose=False)
        total = time.perf_counter() - t0
    return design, total


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--elements", type=int, nargs="+", default=[4, 16, 64, 256])
    ap.add_argument("--docs", action="store_true", help="write the table to docs/_generated/bench_build.md")
    args = ap.parse_args(argv)
    measure(4)  # warm-up: imports, the first pythonfmu build
    rows = []
    for n in args.elements:
        design, total = measure(n)
        rows.append((n, design, total))
        print(f"{n:4d} elements: build {total:7.2f} s (designs {design:6.2f} s)", flush=True)
    base = next((t for n, _, t in rows if n == 4), rows[0][2])
    lines = ["| elements | states | build [s] | designs alone, cold [s] | build / 4-element build |",
             "|---|---|---|---|---|"]
    lines += [f"| {n} | {4 * n} | {t:.2f} | {d:.2f} | {t / base:.2f} |" for n, d, t in rows]
    table = "\n".join(lines)
    print("\n" + table)
    if args.docs:
        sys.path.insert(0, str(ROOT / "benchmarks"))
        import _docs

        elements = " ".join(str(n) for n in args.elements)
        _docs.write("bench_build", table + "\n\nOne run, side by side, after a warm-up build.",
                    f"python benchmarks/bench_build.py --elements {elements} --docs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
