"""A sweep at scale: 100,000 trivial cases, killed and resumed; the client's memory and its first row.

    python benchmarks/sweep_scale.py [--beta 1000 --alpha 100] [--workers 2] [--kill-after 40]
                                     [--probe-cases 1000000] [--spot 60] [--keep DIR]

Each case is trivial (monolithic engine, ``stop_time = step_size = 1e-3`` s, the direct law with a small
stable gain: the modal model, the frequencies, the placement measures and one sample, a few ms) so the
numbers are those of the sweep's machinery. The grid is ``rayleigh_beta`` (``--beta`` values) ×
``rayleigh_alpha`` (``--alpha`` values), 100,000 cases by default. Every run is ``smartbeam sweep`` in a
subprocess of its own session (as a user runs it: its local Dask cluster of ``--workers`` processes, whose
scheduler lives in the command's process); this script samples the command's RSS every 0.1 s (psutil).

1. *First row at any size*: a sweep of ``--probe-cases`` cases (10^6 by default) is started and killed once
   its first row is cached: the time from the start of the command to the first cached row, and its RSS then.
2. *Killed*: the 100,000-case sweep, SIGKILL to its whole process group ``--kill-after`` seconds after its
   first cached row: the time to the first cached row, the rows cached at the kill, the peak RSS.
3. *Resumed*: the same command again, run to the end: its "N run, M from the cache" must be
   ``total - cached at the kill`` and ``cached at the kill``, no cache file of before the kill rewritten
   (same mtime), ``sweep.csv`` one line per case; the peak RSS (stated bound: the RSS of the probe at its
   first rows + ``--allowance`` MB (default 100: the scheduler's and the comms' own state, independent of
   the grid) + the rows, ``--row-bytes-bound`` bytes each, default 1500) and the RSS per row.
4. *Spot check*: ``--spot`` cases (half cached before the kill, half run by the resume) run again by a fresh
   in-process sweep (explicit ``[[case]]``s into an empty folder): their rows equal the resumed sweep's.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import psutil


class Sampler:
    """The RSS of a process, sampled in a thread (peak and the last value) [bytes]."""

    def __init__(self, pid: int, period: float = 0.1):
        self.proc, self.period = psutil.Process(pid), period
        self.peak = self.last = 0
        self.series: list[tuple[float, int]] = []  # (seconds since the start, RSS)
        self._t0 = time.perf_counter()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            try:
                rss = self.proc.memory_info().rss
            except psutil.Error:
                return
            if rss == 0:  # a zombie: exited
                return
            self.last = rss
            self.series.append((time.perf_counter() - self._t0, rss))
            self.peak = max(self.peak, self.last)
            self._stop.wait(self.period)

    def at(self, frac: float) -> int:
        """The RSS sampled at fraction ``frac`` of the run."""
        return self.series[min(int(frac * len(self.series)), len(self.series) - 1)][1] if self.series else 0

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=5)


def write_grid(path: Path, n_beta: int, n_alpha: int) -> int:
    betas = [1e-4 * (0.5 + i / n_beta) for i in range(n_beta)]
    alphas = [1e-3 * (0.5 + i / n_alpha) for i in range(n_alpha)]
    path.write_text("stop_time = 1e-3\nstep_size = 1e-3\n[beam]\n"
                    f"rayleigh_beta = [{', '.join(map(repr, betas))}]\n"
                    f"rayleigh_alpha = [{', '.join(map(repr, alphas))}]\n"
                    '[controller]\ncontrol_law = ["direct"]\ndirect_gain = [1000.0]\n')
    return n_beta * n_alpha


def start(grid: Path, out: Path, workers: int, stdout=subprocess.DEVNULL):
    cmd = [sys.executable, "-m", "smartbeam.cli", "sweep", "--grid", str(grid), "--out", str(out),
           "--engine", "monolithic", "--workers", str(workers), "--quiet"]
    return subprocess.Popen(cmd, stdout=stdout, stderr=subprocess.PIPE, text=True, start_new_session=True)


def kill(proc) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=60)


def cached(out: Path) -> list[Path]:
    cache = out / "cache"
    return list(cache.glob("*.json")) if cache.is_dir() else []


def wait_first_row(proc, out: Path, timeout: float) -> float | None:
    """Seconds from now to the first cached row (None: not within ``timeout`` or the command ended)."""
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout and proc.poll() is None:
        if (out / "cache").is_dir() and next((out / "cache").glob("*.json"), None) is not None:
            return time.perf_counter() - t0
        time.sleep(0.01)
    return None


def mb(n: float) -> str:
    return f"{n / 2**20:.0f} MB"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--beta", type=int, default=1000)
    ap.add_argument("--alpha", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--kill-after", type=float, default=40.0, help="seconds after the first cached row")
    ap.add_argument("--probe-cases", type=int, default=1_000_000, help="0: no probe")
    ap.add_argument("--spot", type=int, default=60)
    ap.add_argument("--row-bytes-bound", type=float, default=1500.0)
    ap.add_argument("--allowance", type=float, default=100.0, help="MB for Dask's own state (scheduler, comms)")
    ap.add_argument("--keep", help="a folder to keep the outputs in (default: a temporary one)")
    args = ap.parse_args(argv)
    ok = True
    with tempfile.TemporaryDirectory(prefix="sweep_scale_") as tmp:
        root = Path(args.keep or tmp)
        root.mkdir(parents=True, exist_ok=True)

        # 1. the first row of a sweep of 10^6 cases
        base_rss = None
        if args.probe_cases:
            side = int(round(args.probe_cases ** 0.5))
            total_probe = write_grid(root / "probe.toml", side, args.probe_cases // side)
            t0 = time.perf_counter()
            proc = start(root / "probe.toml", root / "probe", args.workers)
            s = Sampler(proc.pid)
            first = wait_first_row(proc, root / "probe", 300)
            rss_first = s.last
            time.sleep(1.0)
            kill(proc)
            s.stop()
            base_rss = s.peak
            print(f"[probe] {total_probe:,} cases: first row cached {time.perf_counter() - t0 - 1.0:.2f} s after "
                  f"the command started ({first if first is None else round(first, 2)} s measured from Popen); "
                  f"RSS of the command then {mb(rss_first)}, peak over its first second of rows {mb(s.peak)}",
                  flush=True)
            ok &= first is not None

        # 2. the 100,000-case sweep, killed
        grid = root / "grid.toml"
        total = write_grid(grid, args.beta, args.alpha)
        out = root / "out"
        t0 = time.perf_counter()
        proc = start(grid, out, args.workers)
        s = Sampler(proc.pid)
        first = wait_first_row(proc, out, 300)
        if first is None:
            kill(proc)
            print("FAIL: no cached row within 300 s:", proc.stderr.read()[-2000:])
            return 1
        rss_first = s.last
        time.sleep(args.kill_after)
        kill(proc)
        elapsed = time.perf_counter() - t0
        s.stop()
        at_kill = {p.name: p.stat().st_mtime_ns for p in cached(out)}
        n_kill = len(at_kill)
        print(f"[killed] {total:,} cases: first row cached {first:.2f} s after the command started (RSS then "
              f"{mb(rss_first)}); SIGKILL to its process group {elapsed:.1f} s after its start with {n_kill:,} rows "
              f"cached ({n_kill / args.kill_after:.0f} rows/s once running); peak RSS {mb(s.peak)}", flush=True)
        ok &= 0 < n_kill < total

        # 3. resumed, to the end
        t0 = time.perf_counter()
        proc = start(grid, out, args.workers, stdout=subprocess.PIPE)
        s = Sampler(proc.pid)
        stdout, stderr = proc.communicate(timeout=24 * 3600)
        wall = time.perf_counter() - t0
        s.stop()
        m = re.search(r"\((\d+) run, (\d+) from the cache", stdout)
        if proc.returncode != 0 or m is None:
            print(f"FAIL: the resumed sweep exited {proc.returncode}: {stderr[-2000:]} {stdout[-500:]}")
            return 1
        run, from_cache = int(m.group(1)), int(m.group(2))
        rewritten = sum((out / "cache" / name).stat().st_mtime_ns != t for name, t in at_kill.items())
        lines = sum(1 for _ in open(out / "sweep.csv")) - 1
        resume_ok = run == total - n_kill and from_cache == n_kill and rewritten == 0 and lines == total
        ok &= resume_ok
        print(f"[resumed] {wall:.1f} s: {run:,} run + {from_cache:,} from the cache (expected {total - n_kill:,} + "
              f"{n_kill:,}); cache files of before the kill rewritten: {rewritten}; sweep.csv rows: {lines:,}: "
              f"{'OK' if resume_ok else 'FAIL'}", flush=True)
        base = base_rss or rss_first
        rows_bound = base + args.allowance * 2**20 + total * args.row_bytes_bound
        print(f"[memory] RSS of the resumed command at 10/25/50/75/100 % of its run: "
              f"{', '.join(mb(s.at(f)) for f in (0.1, 0.25, 0.5, 0.75, 1.0))}; peak {mb(s.peak)}; stated bound: "
              f"RSS of the 10^6-case probe at its first rows {mb(base)} + {args.allowance:.0f} MB + {total:,} rows x "
              f"{args.row_bytes_bound:.0f} B = {mb(rows_bound)}: {'OK' if s.peak <= rows_bound else 'FAIL'} "
              f"({(s.peak - base) / total:.0f} B per case over the probe's RSS)", flush=True)
        ok &= s.peak <= rows_bound

        # 4. spot check against a fresh sweep of some of the cases
        from smartbeam.studies.sweep import Case, Grid, case_key, code_hash, iter_cases, load_grid, run_sweep

        g = load_grid(grid)
        code = code_hash()

        def key(params):  # the cache key the sweep gave the case
            return case_key(Case(0, params), g, "monolithic", code)

        rng = random.Random(20)

        before, after = [], []
        want = set(rng.sample(range(total), min(total, 40 * args.spot)))
        for case in iter_cases(g):
            if case.index in want:
                (before if f"{key(case.params)}.json" in at_kill else after).append(case.params)
        pick = rng.sample(before, min(len(before), args.spot // 2)) + rng.sample(after, min(len(after), args.spot // 2))
        spot = Grid(beam={}, controller={}, cases=tuple(pick), stop_time=g.stop_time, step_size=g.step_size)
        fresh = run_sweep(spot, root / "spot", engine="monolithic", workers=args.workers)
        equal = sum(json.loads((out / "cache" / f"{key(p)}.json").read_text()) == r
                    for p, r in zip(pick, fresh.rows))
        statuses = {r["status"] for r in fresh.rows}
        print(f"[spot check] {len(pick)} cases ({min(len(before), args.spot // 2)} cached before the kill, the "
              f"others by the resume) run again into an empty folder: {equal} rows equal; statuses {statuses}",
              flush=True)
        ok &= equal == len(pick) and fresh.computed == len(pick)
    print("all OK" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
