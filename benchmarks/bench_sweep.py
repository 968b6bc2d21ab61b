"""Sweep throughput on Dask: cases per second, scaling from 1 to 2 workers, Dask's overhead, a projection.

    python benchmarks/bench_sweep.py [--repeat 3]

The grid: the patch at 0, 7.5 and 15 cm × control_law (pole placement, LQG, PPF) × reduction_method
(balanced, modal) = 18 cases of 10 s in 3 configurations (3 builds of the standalone pair for the FMU
engine). Measured side by side in this one run, median of ``--repeat`` (clusters started before the
clock: their start-up is printed apart), every run with an empty cache:

* cases per second, FMU engine and monolithic engine, with 1 and 2 local workers (one process each);
* scaling efficiency 1 → 2 workers: (t₁ / t₂) / 2;
* Dask's per-case overhead: a 1-worker sweep against the same cases run by a plain loop in this process;
* a projection of a 100,000-case study on a 64-worker cluster, from the measured per-case cost on one
  cold worker and the measured efficiency (builds amortised as in this grid: one per 6 cases), with the
  client's own per-case cost beside it.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from smartbeam.cosim.master import CoSimulation  # noqa: F401  (numpy, scipy, control before any FMU)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--docs", action="store_true", help="also write the report to docs/_generated/bench_sweep.md")
    args = ap.parse_args(argv)
    from dask.distributed import Client, LocalCluster

    from smartbeam.studies.sweep import Grid, expand, run_case, run_sweep

    grid = Grid(beam={"piezo_start": [0.0, 0.075, 0.15]},
                controller={"control_law": ["pole_placement", "lqg", "ppf"], "reduction_method": ["balanced", "modal"]},
                stop_time=10.0)
    n = len(expand(grid))
    times: dict = {}
    startup: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for workers in (1, 2):
            for engine in ("fmu", "monolithic"):
                for k in range(args.repeat):
                    # a new cluster for every run (cold workers: no FMUs loaded), started before the clock
                    t0 = time.perf_counter()
                    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                      dashboard_address="127.0.0.1:0", host="127.0.0.1") as cluster, \
                            Client(cluster) as client:
                        client.wait_for_workers(workers)
                        startup.setdefault(workers, []).append(time.perf_counter() - t0)
                        out = tmp / f"{engine}-{workers}-{k}"
                        t = time.perf_counter()
                        res = run_sweep(grid, out, engine=engine, client=client)
                        times.setdefault((engine, workers), []).append(time.perf_counter() - t)
                        assert res.computed == n
            print(f"local cluster of {workers} worker(s): started in {statistics.median(startup[workers]):.2f} s "
                  "(median; not in the times below)", flush=True)
        plain = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            for case in expand(grid):
                run_case(case, grid, "monolithic")
            plain.append(time.perf_counter() - t)
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"\n{n} cases of {grid.stop_time:g} s, 3 configurations; median of {args.repeat} (min–max)\n")
    print("| engine | workers | wall [s] | cases/s |\n|---|---|---|---|")
    for (engine, workers), v in sorted(times.items()):
        print(f"| {engine} | {workers} | {med[engine, workers]:.2f} ({min(v):.2f}–{max(v):.2f}) | "
              f"{n / med[engine, workers]:.2f} |")
    for engine in ("fmu", "monolithic"):
        eff = med[engine, 1] / med[engine, 2] / 2
        print(f"scaling 1 -> 2 workers, {engine}: efficiency {eff:.2f} (target >= 0.8)")
    pl = statistics.median(plain)
    over = (med["monolithic", 1] - pl) / n
    print(f"plain loop in this process (monolithic): {pl:.2f} s; Dask's overhead per case (1 worker): "
          f"{1e3 * over:.1f} ms ({med['monolithic', 1] / pl:.2f}x the plain loop)")
    per_case = med["fmu", 1] / n  # worker-seconds per case on one worker, builds included (cold workers)
    eff = med["fmu", 1] / med["fmu", 2] / 2
    hours = 100_000 * per_case / (64 * eff) / 3600
    from smartbeam.studies.sweep import case_key, code_hash

    t = time.perf_counter()
    code = code_hash()
    for case in expand(grid):
        case_key(case, grid, "fmu", code)
    client_cost = (time.perf_counter() - t) / n
    print(f"projection: 100,000 cases (one build per 6) on 64 workers at {per_case:.2f} worker-s per case "
          f"(1 worker) and the 1 -> 2 efficiency {eff:.2f} held up: {hours:.1f} h; the client's own cost per case "
          f"(its cache key) is {1e3 * client_cost:.2f} ms, {100_000 * client_cost:.0f} s for the study")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import _docs  # --docs: the report also goes to docs/_generated/bench_sweep.md, stamped

    command = " ".join(["python benchmarks/bench_sweep.py", *sys.argv[1:]])
    with _docs.captured("bench_sweep", command, "--docs" in sys.argv[1:]):
        rc = main()
    sys.exit(rc)
