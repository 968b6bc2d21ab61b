"""Build time against the number of elements: both FMUs (every design, the full-plant checks, packaging and
FMPy validation) for the reference beam, patch on element 2, at 4, 16, 64 and 256 elements.

    python benchmarks/bench_build.py [--elements 4 16 64 256] [--readme]

Measured side by side in one process (after one warm-up build, so imports are not counted): the seconds of
``build_fmus`` from cold design caches, of the designs alone (``build_records``, also cold: measured first),
and each build's ratio to the 4-element build. ``--readme`` writes the table into README.md between its
``bench_build`` markers, stamped with the machine and the commit (the README's table is this script's
output, never typed by hand).
"""
from __future__ import annotations

import argparse
import os
import platform
import re
import subprocess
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
    ap.add_argument("--readme", action="store_true", help="write the table into README.md")
    args = ap.parse_args(argv)
    measure(4)  # warm-up: imports, the first pythonfmu build
    rows = []
    for n in args.elements:
        design, total = measure(n)
        rows.append((n, design, total))
        print(f"{n:4d} elements: build {total:7.2f} s (designs {design:6.2f} s)", flush=True)
    base = next((t for n, _, t in rows if n == 4), rows[0][2])
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip() or "?"
    lines = ["| elements | states | build [s] | designs alone, cold [s] | build / 4-element build |",
             "|---|---|---|---|---|"]
    lines += [f"| {n} | {4 * n} | {t:.2f} | {d:.2f} | {t / base:.2f} |" for n, d, t in rows]
    lines.append("")
    lines.append(f"(`python benchmarks/bench_build.py --readme`, {platform.machine()}, {os.cpu_count()} cores, "
                 f"Python {platform.python_version()}, commit {commit}; one run, side by side)")
    table = "\n".join(lines)
    print("\n" + table)
    if args.readme:
        readme = ROOT / "README.md"
        text = readme.read_text()
        new, k = re.subn(r"(<!-- bench_build:start -->\n).*?(<!-- bench_build:end -->)",
                         lambda m: m.group(1) + table + "\n" + m.group(2), text, flags=re.S)
        if k != 1:
            print("README.md has no bench_build markers", file=sys.stderr)
            return 1
        readme.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
