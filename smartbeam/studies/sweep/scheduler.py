"""Running a sweep on Dask (:func:`run_sweep`).

Without a scheduler address a local Dask cluster of processes (one single-threaded worker per core); with
one, an existing cluster. Rows are sorted by case index: results do not depend on the number of workers or
their order. Finished cases are cached (:mod:`.cache`): an interrupted sweep resumes without repeating them.
"""
from __future__ import annotations

import hashlib
import ipaddress
import json
import logging
import os
import queue
import socket
import time
import uuid
from dataclasses import asdict
from pathlib import Path
from typing import Any

from smartbeam.cosim.master import Progress
from smartbeam.studies.sweep.cache import cache_read, cache_write, code_hash
from smartbeam.studies.sweep.cases import Configurations, build_configuration, worker_case
from smartbeam.studies.sweep.grid import Grid, n_cases, submission_order
from smartbeam.studies.sweep.results import Rows, SweepResult, write_sweep

__all__ = ["run_sweep", "refuse_closed_port", "POLL_S", "CASE_TIMEOUT_S", "BUILDS_IDLE"]

#: Longest a sweep waits for the cluster to report progress before it checks every pending case itself [s].
POLL_S = 2.0
#: A case (or a build) not finished this long after its submission becomes an ``error`` row [s] (not cached).
CASE_TIMEOUT_S = 3600.0


def run_sweep(grid: Grid, out: str | Path, scheduler: str | None = None, engine: str = "fmu",
              workers: int | None = None, progress: bool = False, client=None, window: int | None = None,
              case_timeout: float = CASE_TIMEOUT_S) -> SweepResult:
    """Run every case of ``grid`` on Dask; write ``out/sweep.csv`` (and ``sweep.parquet`` with pyarrow).

    ``scheduler``: the address of an existing Dask scheduler; else a local cluster of ``workers`` processes
    (default: one per core), closed at the end. ``client``: an existing ``distributed.Client`` instead.

    The grid is walked lazily, one case at a time, and submission is bounded: at most ``window`` cases
    (default 64 per worker thread, at least 256) are on the cluster at a time, so the client holds nothing per
    case beyond its row (no list of cases, keys or configurations; the CSV is written as a stream), the first
    case is submitted as soon as the cluster is up, and each finished case is cached the moment it completes
    (rows with status ``error`` are not), so a killed sweep resumes where it was. Every wait is bounded
    (:data:`POLL_S`): a completion the client was not told of is found by asking each pending future its
    status, and a case running longer than ``case_timeout`` seconds becomes an ``error`` row. Cases with
    identical parameters run once. A sweep whose every case is cached starts no cluster.

    Parameters
    ----------
    grid : Grid
        The sweep's grid.
    out : path-like
        The folder of ``sweep.csv`` and of the cache (``out/cache``).
    scheduler : str, optional
        The address of an existing Dask scheduler.
    engine : str, optional
        ``"fmu"`` (the FMUs, built per configuration) or ``"monolithic"``.
    workers : int, optional
        The local cluster's worker processes (default: one per core).
    progress : bool, optional
        Show a progress bar.
    client : distributed.Client, optional
        An existing client, used instead of a cluster of this call's (and not closed).
    window : int, optional
        The most cases on the cluster at a time.
    case_timeout : float, optional
        Seconds after its submission a case becomes an ``error`` row.

    Returns
    -------
    SweepResult

    Raises
    ------
    ValueError
        For an unknown ``engine``.
    OSError
        If the scheduler cannot be reached (distributed raises OSError and its subclasses).
    """
    if engine not in ("fmu", "monolithic"):
        raise ValueError(f"engine = {engine!r} is invalid: must be fmu or monolithic")
    run = _Run(grid, Path(out), engine, window, case_timeout, Progress if progress else None)
    own = cluster = None

    def connect():
        nonlocal client, own, cluster
        from dask.distributed import Client, LocalCluster

        if client is None:
            if scheduler:
                refuse_closed_port(scheduler)
                client = own = Client(scheduler, timeout="10s")
            else:
                # the HTTP server on a free loopback port (not 8787, which another cluster may hold); the
                # workers' warnings silenced (cancelled tasks after Ctrl-C), their errors not
                cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                                       processes=True, dashboard_address="127.0.0.1:0", host="127.0.0.1",
                                       silence_logs=logging.ERROR)
                client = own = Client(cluster)
        run.cache.mkdir(parents=True, exist_ok=True)  # only now: a sweep that cannot start writes nothing
        return client

    try:
        run.execute(connect)
    finally:
        if own is not None:
            own.close()
        if cluster is not None:
            cluster.close()
    path = write_sweep(run.out, grid, run.rows)
    return SweepResult(run.rows, run.computed, run.cached, run.built, path)


def refuse_closed_port(address: str) -> None:
    """Raise ConnectionRefusedError at once if ``address`` is a ``tcp://host:port`` nobody listens on.

    Dask's client retries a refused connection until its timeout (10 s here); a port that refuses is
    answered in a millisecond, so a mistyped port is told at once. Only an IP address or ``localhost``
    is probed (no name lookup, which may itself hang), for at most a second; any other answer
    (accepted, a timeout, an address that is not plain TCP, a port out of range) is left to the client.

    Parameters
    ----------
    address : str
        A Dask scheduler address.

    Raises
    ------
    ConnectionRefusedError
        If the host refuses a TCP connection to the port.
    """
    if not address.startswith("tcp://"):
        return
    host, sep, port = address[len("tcp://"):].rpartition(":")
    if not sep or not port.isdigit():
        return
    host = host.strip("[]")  # an IPv6 literal
    if not 0 < int(port) < 65536:
        return
    try:
        ipaddress.ip_address(host)
    except ValueError:
        if host != "localhost":
            return
    try:
        with socket.create_connection((host, int(port)), timeout=1.0):
            pass
    except ConnectionRefusedError:
        raise ConnectionRefusedError(f"connection refused by {host}:{port}") from None
    except OSError:  # unreachable, unresolvable, slow: the client's own timeout and message decide
        return


class _Run:
    """One call of :func:`run_sweep`: the lazy walk of the grid, the window of submitted cases, the cache."""

    SCAN_MAX = 2000  # cases looked up in the cache between two looks at the cluster

    def __init__(self, grid: Grid, out: Path, engine: str, window: int | None, case_timeout: float, progress):
        self.grid, self.out, self.cache, self.engine = grid, out, out / "cache", engine
        self.window, self.case_timeout = window, case_timeout
        self.code = code_hash()
        self.total = n_cases(grid)
        self.rows = Rows(self.total)
        self.cached = self.computed = self.built = 0
        self.bar = progress(self.total, "sweep") if progress else None
        self.token = uuid.uuid4().hex[:8]  # Dask keys unique to this call (one client may run many sweeps)
        # the constant part of every case key (:func:`case_key` gives the same keys)
        self._key_head = {"engine": engine, "stop": grid.stop_time, "step": grid.step_size, "code": self.code}
        # cases with identical parameters: only possible with explicit cases or a value listed twice; then the
        # row of each key run by this call is kept by key (what the cache has, and error rows it has not)
        lists = [*grid.beam.values(), *grid.controller.values()]
        self.ran: dict | None = {} if grid.cases or any(
            len({json.dumps(v, default=repr) for v in vs}) < len(vs) for vs in lists) else None

    def key(self, params: dict) -> str:
        text = json.dumps({"params": params, **self._key_head}, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:20]

    def _progress(self) -> None:
        if self.bar is not None:
            self.bar.update(self.done)

    def execute(self, connect) -> None:
        """Walk the grid; ``connect()`` gives the client, called at the first case not in the cache."""
        self.done = 0
        cases = submission_order(self.grid, self.engine == "fmu")
        exhausted = False
        client = None
        conf_of = Configurations(self.code) if self.engine == "fmu" else None
        grid_dict = asdict(self.grid)
        waiting: dict[str, list[int]] = {}  # key of a submitted case -> indices of the cases with its parameters
        pending: dict = {}  # future -> (key, configuration key, submitted at)
        builds: dict[str, list] = {}  # configuration -> [build future, submitted cases not finished]
        idle: dict[str, Any] = {}  # configurations no pending case needs: LRU, at most BUILDS_IDLE kept
        completed: queue.Queue = queue.Queue()  # futures, put by their done callbacks (run by the client)
        window = self.window
        try:
            while True:
                scanned = 0
                while not exhausted and (window is None or len(pending) < window) and \
                        (not pending or scanned < self.SCAN_MAX):
                    try:
                        index, params = next(cases)
                    except StopIteration:
                        exhausted = True
                        break
                    scanned += 1
                    key = self.key(params)
                    if key in waiting:  # the same parameters as a submitted case
                        waiting[key].append(index)
                        self.computed += 1
                        continue
                    if self.ran is not None and key in self.ran:  # ... as a case this call ran
                        self.rows.set(index, self.ran[key])
                        self.computed += 1
                        self.done += 1
                        self._progress()
                        continue
                    row = cache_read(self.cache / f"{key}.json")
                    if row is not None:
                        self.rows.set(index, self.rows.pack(row))
                        self.cached += 1
                        self.done += 1
                        self._progress()
                        continue
                    if client is None:
                        client = connect()
                        if window is None:
                            threads = sum((client.nthreads() or {}).values()) or 1
                            window = max(256, 64 * threads)
                    build = None
                    conf = conf_of(params) if conf_of is not None else None
                    if conf is not None:
                        entry = builds.get(conf)
                        if entry is None:
                            fut = idle.pop(conf, None)
                            if fut is None:
                                fut = client.submit(build_configuration, params,
                                                    key=f"build-{conf}-{self.token}-{self.built}", pure=False)
                                self.built += 1
                            entry = builds[conf] = [fut, 0]
                        entry[1] += 1
                        build = entry[0]
                    f = client.submit(worker_case, 0, params, grid_dict, self.engine, build,
                                      key=f"case-{key}-{self.token}", pure=False)
                    pending[f] = (key, conf, time.monotonic())
                    waiting[key] = [index]
                    self.computed += 1
                    f.add_done_callback(completed.put)
                if not pending:
                    if exhausted:
                        break
                    continue
                assert window is not None  # set at the connection, before the first case was submitted
                finished = set()
                try:
                    finished.add(completed.get(timeout=POLL_S if exhausted or len(pending) >= window else 0.0))
                    while True:
                        finished.add(completed.get_nowait())
                except queue.Empty:
                    pass
                finished &= pending.keys()
                now = time.monotonic()
                if not finished and (exhausted or len(pending) >= window):
                    # a completion the client was not told of, or a case that hangs
                    finished = {f for f in pending if f.status in ("finished", "error", "cancelled")
                                or now - pending[f][2] > self.case_timeout}
                for f in finished:
                    self._finish(f, pending.pop(f), waiting, builds, idle)
        finally:
            for f in pending:
                f.cancel()
            for fut in [*(e[0] for e in builds.values()), *idle.values()]:
                fut.cancel()
            if self.bar is not None:
                self.bar.close()

    def _finish(self, f, entry, waiting, builds, idle) -> None:
        key, conf, _ = entry
        row = None
        try:
            if f.status == "finished":
                _, row = f.result(timeout=POLL_S * 10)
            elif f.status == "error":
                exc = f.exception(timeout=POLL_S * 10)
                row = {"status": f"error: {type(exc).__name__}: {' '.join(str(exc).split())[:300]}"}
        except Exception as exc:  # noqa: BLE001 - the result did not arrive in time: an error row
            row = {"status": f"error: result not received ({type(exc).__name__})"}
        if row is None:
            row = {"status": f"error: not finished within {self.case_timeout:g} s (or cancelled)"}
            f.cancel()
        f.release()
        if not str(row.get("status", "")).startswith("error"):
            cache_write(self.cache / f"{key}.json", row)
        packed = self.rows.pack(row)
        indices = waiting.pop(key)
        for index in indices:
            self.rows.set(index, packed)
        if self.ran is not None:
            self.ran[key] = packed
        self.done += len(indices)
        if conf is not None:
            e = builds[conf]
            e[1] -= 1
            if e[1] == 0:  # no submitted case needs it: kept a while for the next (few builds are released)
                del builds[conf]
                idle[conf] = e[0]
                while len(idle) > BUILDS_IDLE:
                    idle.pop(next(iter(idle))).release()
        self._progress()


#: Builds no submitted case needs that stay on the cluster for cases still to come (a configuration's cases
#: are submitted one after the other: a build is released soon after its last case, at most this many kept).
BUILDS_IDLE = 4
