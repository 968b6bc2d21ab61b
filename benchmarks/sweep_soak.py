"""Soak: sweeps again and again in one process after pythonfmu FMUs were loaded in it.

    python benchmarks/sweep_soak.py [--iterations 20] [--fresh 3] [--timeout 600]

Dask's ``as_completed(..., with_results=True)`` has been seen to lose a completion once pythonfmu FMUs
were loaded in the client's process; the sweep bounds every wait instead. This script:

1. builds the pythonfmu FMUs (:func:`smartbeam.export.pythonfmus.build_fmus`, into a temporary folder) and
   runs one FMPy co-simulation of them in this process (:class:`smartbeam.cosim.master.CoSimulation`);
2. against one local cluster (2 single-threaded workers on 127.0.0.1), ``--iterations`` times: a small
   FMU-engine sweep and the same grid with the monolithic engine, each into an empty folder (nothing
   cached), each ``run_sweep`` in a thread joined with ``--timeout``; checks each returns every row, all
   ``ok``, equal to the first iteration's (and the two engines' to 1e-9);
3. ``--fresh`` more iterations, each with a fresh local cluster started by ``run_sweep`` itself.

Prints one line per iteration (status, seconds) and a summary; exits 1 on any failure or hang.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import threading
import time
from pathlib import Path


def bounded(fn, timeout: float):
    """``fn()`` in a thread joined with ``timeout``: ``(result, None)``, ``(None, exception)`` or ``(None, "hang")``."""
    box: dict = {}

    def target():
        try:
            box["result"] = fn()
        except BaseException as exc:  # noqa: BLE001 - reported
            box["error"] = exc

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(timeout)
    if t.is_alive():
        return None, "hang"
    return box.get("result"), box.get("error")


def close(a: dict, b: dict, rtol: float = 1e-9) -> bool:
    from smartbeam.studies.sweep import COLUMNS

    for c in COLUMNS:
        x, y = a.get(c), b.get(c)
        if isinstance(x, float) and isinstance(y, float):
            if abs(x - y) > rtol * max(abs(x), abs(y), 1e-300):
                return False
        elif x != y:
            return False
    return True


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=20)
    ap.add_argument("--fresh", type=int, default=3)
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds one run_sweep may take")
    args = ap.parse_args(argv)

    from dask.distributed import Client, LocalCluster

    from smartbeam.cosim.master import CoSimulation
    from smartbeam.export.pythonfmus import build_fmus
    from smartbeam.studies.sweep import Grid, n_cases, run_sweep

    grid = Grid(beam={"piezo_start": [0.075]}, controller={"control_law": ["pole_placement", "lqg", "ppf"]},
                stop_time=0.5)
    n = n_cases(grid)
    failures = 0
    reference: dict = {}
    with tempfile.TemporaryDirectory(prefix="sweep_soak_") as tmp:
        tmp = Path(tmp)
        t = time.perf_counter()
        paths = build_fmus(tmp / "fmus", check=False, verbose=False, ssp=False)
        with CoSimulation(paths["SmartBeam"], paths["AvcController"]) as cs:
            r = cs.run(0.5, 1e-3)
        print(f"pythonfmu FMUs built and co-simulated in this process ({len(r)} samples, "
              f"{time.perf_counter() - t:.1f} s)", flush=True)

        def one(label: str, k: int, **kw) -> None:
            nonlocal failures
            line = []
            for engine in ("fmu", "monolithic"):
                t0 = time.perf_counter()
                res, err = bounded(lambda engine=engine: run_sweep(grid, tmp / f"{label}-{k}-{engine}", engine=engine,
                                                                   **kw), args.timeout)
                dt = time.perf_counter() - t0
                if err is not None:
                    failures += 1
                    line.append(f"{engine} FAIL ({f'hung > {args.timeout:g} s' if err == 'hang' else repr(err)}, "
                                f"{dt:.1f} s)")
                    continue
                rows = list(res.rows)
                reference.setdefault(engine, rows)
                good = (len(rows) == n and res.computed == n and all(r.get("status") == "ok" for r in rows)
                        and rows == reference[engine]
                        and ("fmu" not in reference or all(map(close, rows, reference["fmu"]))))
                failures += not good
                line.append(f"{engine} {'ok' if good else 'FAIL'} {len(rows)}/{n} rows {dt:.1f} s")
            print(f"[{label} {k + 1:2d}] " + "; ".join(line), flush=True)

        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0",
                          host="127.0.0.1") as cluster, Client(cluster) as client:
            for k in range(args.iterations):
                one("one cluster", k, client=client)
        for k in range(args.fresh):
            one("fresh cluster", k, workers=2)
    total = 2 * (args.iterations + args.fresh)
    print(f"{total - failures}/{total} sweeps returned every row in time ({args.iterations} x 2 on one cluster, "
          f"{args.fresh} x 2 each on a fresh one), after pythonfmu FMUs were loaded in this process")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
