"""Design sweeps on Dask: the same numbers as one-by-one co-simulations, independent of the cluster.

References: `CoSimulation` runs of the standalone FMUs one case at a time (the same FMUs the sweep
builds); the monolithic engine (the library's simulate with the same design); the equality bound 1e-9
of range is the issue's. Clusters are local (127.0.0.1), bounded in time, and closed by the tests.
"""
from __future__ import annotations

import math
import socket
import warnings

import pytest

distributed = pytest.importorskip("dask.distributed")

from smartbeam.export.standalone import find_compiler  # noqa: E402
from smartbeam.studies.sweep import COLUMNS, Grid, expand, load_grid, run_case, run_sweep  # noqa: E402
from smartbeam.studies.sweep.scheduler import refuse_closed_port  # noqa: E402

pytestmark = [pytest.mark.integration,
              pytest.mark.skipif(find_compiler() is None, reason="no C compiler for the standalone FMUs")]

GRID = Grid(beam={"piezo_start": [0.0, 0.075]}, controller={"control_law": ["pole_placement", "lqg"]},
            stop_time=2.0)


@pytest.fixture(scope="module")
def cluster():
    """Two single-threaded worker processes on this machine, closed at the end."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0",
                                  host="127.0.0.1") as c, distributed.Client(c) as client:
        yield c, client


@pytest.fixture(scope="module")
def swept(cluster, tmp_path_factory):
    _, client = cluster
    return run_sweep(GRID, tmp_path_factory.mktemp("sweep"), client=client)


def test_grid_expands_to_its_full_factorial(tmp_path):
    path = tmp_path / "grid.toml"
    path.write_text('stop_time = 1.0\n[beam]\npiezo_start = [0.0, 0.075, 0.15]\n'
                    '[controller]\ncontrol_law = ["lqg", "ppf"]\nvoltage_limit = [50.0, 100.0]\n')
    grid = load_grid(path)
    cases = expand(grid)
    assert len(cases) == 12 and grid.varied == ["piezo_start", "control_law", "voltage_limit"]
    assert cases[0].params == {"piezo_start": 0.0, "control_law": "lqg", "voltage_limit": 50.0}
    assert cases[-1].params == {"piezo_start": 0.15, "control_law": "ppf", "voltage_limit": 100.0}
    path.write_text('[beam]\npiezo_strat = [0.0]\n')
    with pytest.raises(ValueError, match="unknown beam parameter 'piezo_strat'"):
        load_grid(path)


def _same(a: dict, b: dict, rtol: float = 1e-9):
    """Rows equal: text columns exactly, numbers to ``rtol`` (this process runs two BLAS threads, Dask's
    workers one: eigenvalues differ in the last bits)."""
    for col in COLUMNS:
        x, y = a.get(col), b.get(col)
        if isinstance(x, float) and isinstance(y, float):
            assert abs(x - y) <= rtol * max(abs(x), abs(y), 1e-300), (col, x, y)
        else:
            assert x == y, (col, x, y)


def test_sweep_equals_the_cases_run_one_by_one(swept, tmp_path):
    """Each row equals the same case run on its own in this process, every one with a fresh build and a fresh
    CoSimulation; and the rows' numbers are those of that run."""
    from smartbeam.studies.sweep import cases

    assert swept.computed == 4 and swept.builds == 2 and swept.cached == 0
    for case, row in zip(expand(GRID), swept.rows):
        cases._close_simulations()  # no instance kept from the last case
        alone = run_case(case, GRID, "fmu")
        assert row["status"] == alone["status"] == "ok"
        _same(row, alone)


@pytest.mark.slow
def test_multithreaded_workers_never_share_an_fmu_instance(swept, tmp_path):
    """One worker with two threads runs cases of one configuration at the same time: every row is still right."""
    grid = Grid(beam={"piezo_start": [0.075]}, controller={"control_law": ["pole_placement", "lqg", "ppf"],
                                                           "reduction_method": ["balanced", "modal"]},
                stop_time=2.0)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True, dashboard_address="127.0.0.1:0",
                                  host="127.0.0.1") as c, distributed.Client(c) as client:
        two = run_sweep(grid, tmp_path / "two", client=client)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0",
                                  host="127.0.0.1") as c, distributed.Client(c) as client:
        one = run_sweep(grid, tmp_path / "one", client=client)
    assert all(r["status"] == "ok" for r in two.rows)
    assert two.rows == one.rows


MORE = Grid(beam={"piezo_start": [0.075]},
            controller={"control_law": ["ppf", "direct"], "reduction_method": ["modal"],
                        "direct_gain": [1e7, 1e9], "enabled": [True, False]}, stop_time=2.0)


def test_csv_has_a_row_per_case_with_the_varied_parameters_first(swept):
    lines = swept.csv.read_text().splitlines()
    assert lines[0].split(",")[:2] == ["piezo_start", "control_law"]
    assert lines[0].split(",")[2:] == list(COLUMNS)
    assert len(lines) == 1 + 4


def test_monolithic_engine_equals_the_fmu_engine(swept, cluster, tmp_path):
    """Every law, both design models, an unstable direct gain (refused), the controller switched off."""
    _, client = cluster
    mono = run_sweep(GRID, tmp_path / "a", engine="monolithic", client=client)
    for a, b in zip(swept.rows, mono.rows):
        _same(a, b)
    fmu = run_sweep(MORE, tmp_path / "b", client=client)
    mono = run_sweep(MORE, tmp_path / "c", engine="monolithic", client=client)
    statuses = [r["status"] for r in fmu.rows]
    assert statuses.count("ok") == 6 and sum(s.startswith("refused: direct_gain = 1e+09") for s in statuses) == 2
    for a, b in zip(fmu.rows, mono.rows):
        _same(a, b)


@pytest.mark.slow
def test_results_do_not_depend_on_the_cluster(swept, cluster, tmp_path):
    """One local worker, and the two-worker cluster addressed by its scheduler address (a --scheduler run)."""
    c, _ = cluster
    one = run_sweep(GRID, tmp_path / "one", workers=1)
    addressed = run_sweep(GRID, tmp_path / "addressed", scheduler=c.scheduler_address)
    assert one.rows == swept.rows == addressed.rows


def test_resume_repeats_no_finished_case(cluster, tmp_path):
    """A sweep interrupted after part of its cases (here: run on a sub-grid sharing the cases) resumes without
    repeating them; their cached rows are the ones a fresh run gives."""
    _, client = cluster
    part = Grid(beam={"piezo_start": [0.0]}, controller={"control_law": ["pole_placement", "lqg"]}, stop_time=2.0)
    first = run_sweep(part, tmp_path, client=client)
    assert first.computed == 2
    rest = run_sweep(GRID, tmp_path, client=client)
    assert rest.cached == 2 and rest.computed == 2
    again = run_sweep(GRID, tmp_path, client=client)
    assert again.cached == 4 and again.computed == 0 and again.rows == rest.rows


def test_an_invalid_case_is_a_row_with_its_reason(cluster, tmp_path):
    _, client = cluster
    grid = Grid(beam={"piezo_start": [0.08, 0.075]}, controller={}, stop_time=1.0)
    res = run_sweep(grid, tmp_path, client=client)
    bad, good = res.rows
    assert bad["status"].startswith("invalid: ") and "piezo_start = 0.08 m does not fall on an element node" \
        in bad["status"]
    assert good["status"] == "ok"
    assert res.csv.read_text().splitlines()[1].startswith("0.08,")


@pytest.mark.parametrize("engine", ["fmu", "monolithic"])
def test_a_case_invalid_only_for_the_design_is_a_row_too(cluster, tmp_path, engine):
    """One element (2 modes) cannot carry the order-6 design: found at build time, a row with the reason."""
    _, client = cluster
    grid = Grid(beam={"n_elements": [1, 4], "piezo_start": [0.0], "piezo_length": [0.3]}, controller={},
                stop_time=1.0)
    res = run_sweep(grid, tmp_path, engine=engine, client=client)
    assert res.rows[0]["status"].startswith("invalid: ") and "order" in res.rows[0]["status"]
    assert res.rows[1]["status"] == "ok"


def test_placement_measure_explains_what_balanced_truncation_keeps():
    """The modes' Hankel singular values (Hać & Liu's input-output measure) rank them as balanced truncation
    does: with the patch on element 4 mode 1 has the smallest of modes 1-4, so order 6 keeps modes 2-4 (what
    the study's design drops); on element 2 mode 1 has the largest."""
    from smartbeam.design.reduction import DroppedModeWarning, reduce_model
    from smartbeam.runtime.config import reference_config
    from smartbeam.design.placement import placement_measures

    for element, kept in ((4, (2, 3, 4)), (2, (1, 2, 3))):
        cfg = reference_config(element)
        hsv = [placement_measures(cfg, 4)[f"hsv_mode{i}"] for i in range(1, 5)]
        ranked = tuple(sorted(sorted(range(1, 5), key=lambda i: -hsv[i - 1])[:3]))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DroppedModeWarning)  # element 4: mode 1 dropped, as asserted
            assert ranked == kept == reduce_model(cfg, 6, "balanced").retained_modes
        assert all(math.isfinite(v) and v > 0 for v in hsv)


@pytest.mark.slow
def test_resume_after_a_killed_sweep_repeats_no_finished_case(tmp_path):
    """`smartbeam sweep` killed (SIGKILL to its whole process group: the command, its scheduler and workers)
    once some cases are cached -- each is cached as it completes, with the progress bar on -- the resumed sweep
    runs only the others, and its rows equal a fresh sweep's."""
    import os
    import signal
    import subprocess
    import sys
    import time

    grid = tmp_path / "grid.toml"
    grid.write_text("stop_time = 5.0\n[beam]\npiezo_start = [0.0, 0.075, 0.15, 0.225]\n[controller]\n"
                    "control_law = [\"pole_placement\", \"lqg\", \"ppf\"]\nvoltage_limit = [50.0, 100.0]\n")
    out = tmp_path / "out"
    cache = out / "cache"
    proc = subprocess.Popen([sys.executable, "-m", "smartbeam.cli", "sweep", "--grid", str(grid), "--out",
                             str(out), "--engine", "monolithic", "--workers", "1"],  # the progress bar on
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(list(cache.glob("*.json"))) < 3 and proc.poll() is None:
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finished = len(list(cache.glob("*.json")))
    assert 3 <= finished < 24, finished  # killed part-way
    g = load_grid(grid)
    resumed = run_sweep(g, out, engine="monolithic", workers=1)
    assert resumed.cached == finished and resumed.computed == 24 - finished
    fresh = run_sweep(g, tmp_path / "fresh", engine="monolithic", workers=1)
    assert resumed.rows == fresh.rows


# --- issue 19/20: a sweep that never hangs, loses nothing and fails with one line ----------------------------

def test_thread_cache_never_closes_an_instance_another_thread_runs(monkeypatch):
    """More configurations than the cache holds, on two threads at once: a thread evicts only its own
    instances, each closed exactly once and never while its thread is running a case on it (before the fix
    the LRU spanned threads and evicted the oldest of any)."""
    import threading

    from smartbeam.studies.sweep import cases

    events = []

    class FakeSim:
        def __init__(self, beam, ctrl):
            self.owner, self.busy, self.closed = threading.get_ident(), False, 0

        def close(self):
            events.append((self, threading.get_ident(), self.busy))
            self.closed += 1

    monkeypatch.setattr(cases, "CoSimulation", FakeSim)  # what cases._simulation loads
    monkeypatch.setattr(cases, "WORKER_SIMS_MAX", 3)
    builds = [{"stamp": f"{k:016x}", "files": {"SmartBeam": b"x", "AvcController": b"y"}} for k in range(10)]
    barrier = threading.Barrier(2)
    made = []

    def run():
        barrier.wait()
        for _ in range(3):
            for b in builds:
                cs = cases._simulation(b)
                cs.busy = True
                made.append(cs)
                barrier.wait(timeout=30)  # both threads hold an instance at the same time
                cs.busy = False

    threads = [threading.Thread(target=run) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert not any(t.is_alive() for t in threads)
    assert len(events) == 2 * (3 * 10 - 3)  # every miss past the first three evicts one, per thread
    assert all(closer == sim.owner and not busy for sim, closer, busy in events)
    assert all(sim.closed <= 1 for sim in made)
    cases._close_simulations()
    assert all(sim.closed == 1 for sim in set(made))


def _cli(*args, timeout=300):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "smartbeam.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.slow
def test_a_fully_cached_rerun_is_a_no_op_that_exits_0(tmp_path):
    """Run again into the same folder, every case cached: no cluster, exit 0, the same CSV (it exited 1 with
    `ValueError: No clients found`)."""
    grid = tmp_path / "grid.toml"
    grid.write_text("stop_time = 0.5\n[beam]\npiezo_start = [0.0, 0.075]\n")
    out = tmp_path / "out"
    first = _cli("sweep", "--grid", str(grid), "--out", str(out), "--engine", "monolithic", "--workers", "1",
                 "--quiet")
    assert first.returncode == 0, first.stderr
    csv = (out / "sweep.csv").read_bytes()
    again = _cli("sweep", "--grid", str(grid), "--out", str(out), "--engine", "monolithic", "--workers", "1",
                 "--quiet")
    assert again.returncode == 0, again.stderr
    assert "(0 run, 2 from the cache, 0 configurations built)" in again.stdout
    assert (out / "sweep.csv").read_bytes() == csv


def test_duplicate_cases_run_once_and_each_has_its_row(cluster, tmp_path):
    """A value listed twice, and two identical [[case]] tables: every case a row (it crashed with KeyError
    after every case had run, and wrote no sweep.csv)."""
    _, client = cluster
    grid = Grid(beam={}, controller={}, cases=({"piezo_start": 0.075}, {"piezo_start": 0.0},
                                               {"piezo_start": 0.075}), stop_time=0.5)
    res = run_sweep(grid, tmp_path, engine="monolithic", client=client)
    assert [r["status"] for r in res.rows] == ["ok"] * 3
    assert res.rows[0] == res.rows[2] != res.rows[1]
    assert len(list((tmp_path / "cache").glob("*.json"))) == 2
    assert len(res.csv.read_text().splitlines()) == 1 + 3


@pytest.mark.slow
def test_ctrl_c_during_a_sweep_is_one_line_exit_130_and_no_partial_file(tmp_path):
    """SIGINT (as Ctrl-C sends it) once a case is cached: one line on stderr, exit 130, every file left whole
    (no temporary file, every cached row readable), and the rerun resumes from the cache."""
    import json
    import signal
    import subprocess
    import sys
    import time

    grid = tmp_path / "grid.toml"
    grid.write_text("stop_time = 20.0\n[beam]\npiezo_start = [0.0, 0.075, 0.15, 0.225]\n[controller]\n"
                    "control_law = [\"pole_placement\", \"lqg\"]\n")
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "smartbeam.cli", "sweep", "--grid", str(grid), "--out",
                             str(out), "--engine", "monolithic", "--workers", "1"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and not list((out / "cache").glob("*.json")) and proc.poll() is None:
        time.sleep(0.05)
    assert proc.poll() is None, "the sweep ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == ["smartbeam sweep: interrupted"], err
    files = [p for p in out.rglob("*") if p.is_file()]
    assert not [p for p in files if p.name.startswith(".") or p.suffix in (".tmp", ".part")]
    cached = list((out / "cache").glob("*.json"))
    assert cached and all(json.loads(p.read_text())["status"] == "ok" for p in cached)
    assert len(cached) < 8


# --- issue 20: the client holds nothing per case beyond its row ---------------------------------------------

class _FakeFuture:
    """A future of :class:`_FakeClient`: run at submission; its done callback fires unless ``lose``."""

    def __init__(self, client, fn, args, key):
        self.client, self.key, self.status, self._exc = client, key, "finished", None
        try:
            self._result = fn(*(a._result if isinstance(a, _FakeFuture) else a for a in args))
        except Exception as exc:  # noqa: BLE001
            self.status, self._exc = "error", exc

    def add_done_callback(self, fn):
        if not self.client.lose(self):
            fn(self)

    def result(self, timeout=None):
        return self._result

    def exception(self, timeout=None):
        return self._exc

    def release(self):
        self.client.live.discard(self)

    def cancel(self):
        self.client.live.discard(self)


class _FakeClient:
    """What run_sweep asks of a distributed.Client, in this thread; counts the case futures alive at once."""

    def __init__(self, lose=lambda f: False):
        self.live, self.most, self.lose, self.submitted = set(), 0, lose, []

    def nthreads(self):
        return {"w": 1}

    def submit(self, fn, *args, key, pure):
        f = _FakeFuture(self, fn, args, key)
        self.live.add(f)
        self.submitted.append(key)
        self.most = max(self.most, sum(k.startswith("case-") for k in (g.key for g in self.live)))
        return f


def _stub_case(index, params, grid_dict, engine, build):
    return index, {"status": "ok", "f1_hz": float(params.get("rayleigh_beta", 0.0)), "retained_modes": str(build)}


def _fake_sweep(monkeypatch, grid, tmp_path, client, **kw):
    from smartbeam.studies.sweep import scheduler

    monkeypatch.setattr(scheduler, "worker_case", _stub_case)  # what the scheduler submits
    monkeypatch.setattr(scheduler, "build_configuration", lambda params: f"built {params.get('piezo_start')}")
    return run_sweep(grid, tmp_path, client=client, **kw)


BETAS = Grid(beam={"rayleigh_beta": [1e-4 * (1 + i / 100) for i in range(60)]}, controller={},
             stop_time=1e-3, step_size=1e-3)


def test_window_bounds_the_cases_on_the_cluster(monkeypatch, tmp_path):
    client = _FakeClient()
    res = _fake_sweep(monkeypatch, BETAS, tmp_path, client, engine="monolithic", window=4)
    assert client.most == 4 and not client.live  # at most 4 at once, every one released
    assert res.computed == 60 and [r["f1_hz"] for r in res.rows] == BETAS.beam["rayleigh_beta"]
    assert len(list((tmp_path / "cache").glob("*.json"))) == 60


def test_the_grid_is_walked_lazily(monkeypatch, tmp_path):
    """No list of cases and no key of a case not yet reached: the first submission comes after the first key."""
    import sys

    from smartbeam.studies.sweep import scheduler

    def no_list(grid):
        raise AssertionError("expand() called by run_sweep")

    keys = []
    real_key = scheduler._Run.key
    for name, module in list(sys.modules.items()):  # every module of the package that has expand()
        if (name == "smartbeam.studies.sweep" or name.startswith("smartbeam.studies.sweep.")) and \
                hasattr(module, "expand"):
            monkeypatch.setattr(module, "expand", no_list)
    monkeypatch.setattr(scheduler._Run, "key", lambda self, params: keys.append(1) or real_key(self, params))
    client = _FakeClient()
    first = []
    submit = client.submit
    client.submit = lambda *a, **kw: first.append(len(keys)) or submit(*a, **kw)
    big = Grid(beam={"rayleigh_beta": [1e-4 * (1 + i / 1e4) for i in range(1000)]}, controller={},
               stop_time=1e-3, step_size=1e-3)
    res = _fake_sweep(monkeypatch, big, tmp_path, client, engine="monolithic", window=2)
    assert first[0] == 1 and len(keys) == 1000 and res.computed == 1000


def test_configurations_are_computed_at_submission_and_built_once(monkeypatch, tmp_path):
    """FMU engine: a run-time parameter listed before a design setting; each configuration is worked out (its
    design split) once, when its first case is submitted, built once, its cases submitted one after the other,
    and the build released at the end."""
    from smartbeam.studies.sweep import cases

    splits = []
    real = cases._split_design
    monkeypatch.setattr(cases, "_split_design", lambda p: splits.append(dict(p)) or real(p))
    grid = Grid(beam={"piezo_start": [0.0, 0.075]},
                controller={"control_law": ["lqg", "ppf", "pole_placement"], "voltage_limit": [50.0, 100.0]},
                stop_time=1e-3, step_size=1e-3)
    client = _FakeClient()
    res = _fake_sweep(monkeypatch, grid, tmp_path, client, engine="fmu", window=2)
    assert res.builds == 4 and len(splits) == 4 and not client.live
    kinds = [k.split("-")[0] for k in client.submitted]
    assert kinds == ["build", "case", "case", "case"] * 4  # a configuration's cases in a row
    assert all(r["retained_modes"] == f"built {c.params['piezo_start']}" for c, r in zip(expand(grid), res.rows))


def test_a_lost_completion_is_found_by_polling(monkeypatch, tmp_path):
    """A done callback that never comes (as as_completed lost one after pythonfmu FMUs were loaded): the
    sweep asks the pending futures their status within POLL_S and returns every row."""
    from smartbeam.studies.sweep import scheduler

    monkeypatch.setattr(scheduler, "POLL_S", 0.01)
    client = _FakeClient(lose=lambda f: f.key.startswith("case-") and len(client.submitted) % 7 == 3)
    res = _fake_sweep(monkeypatch, BETAS, tmp_path, client, engine="monolithic", window=5)
    assert res.computed == 60 and all(r["status"] == "ok" for r in res.rows) and not client.live


def test_duplicates_run_once_with_a_lazy_walk(monkeypatch, tmp_path):
    """A value listed twice (the second case reached while the first is pending, or after it finished)."""
    grid = Grid(beam={"rayleigh_beta": [1e-4, 2e-4, 1e-4, 3e-4, 1e-4]}, controller={}, stop_time=1e-3,
                step_size=1e-3)
    client = _FakeClient()
    res = _fake_sweep(monkeypatch, grid, tmp_path / "a", client, engine="monolithic", window=1)
    assert res.computed == 5 and res.cached == 0 and sum(k.startswith("case-") for k in client.submitted) == 3
    assert [r["f1_hz"] for r in res.rows] == grid.beam["rayleigh_beta"]
    again = _fake_sweep(monkeypatch, grid, tmp_path / "a", _FakeClient(), engine="monolithic")
    assert again.cached == 5 and again.computed == 0 and again.rows == res.rows


@pytest.mark.slow
def test_client_memory_per_case_is_its_row(monkeypatch, tmp_path):
    """tracemalloc: what the sweep package's modules still hold at the end of a sweep twice as large is its extra
    rows (a tuple each, ~200 B, and its slot in the list); a list of cases, keys or configurations would show as
    more."""
    import gc
    import tracemalloc

    from pathlib import Path

    from smartbeam.studies import sweep

    package = str(Path(sweep.__file__).parent / "*")  # every module of smartbeam/studies/sweep/

    def held(n, where):
        grid = Grid(beam={"rayleigh_beta": [1e-4 * (1 + i / 1e5) for i in range(n)]}, controller={},
                    stop_time=1e-3, step_size=1e-3)
        gc.collect()
        tracemalloc.start()
        try:
            res = _fake_sweep(monkeypatch, grid, where, _FakeClient(), engine="monolithic", window=8)
            gc.collect()
            snap = tracemalloc.take_snapshot().filter_traces([tracemalloc.Filter(True, package)])
            return sum(st.size for st in snap.statistics("filename")), res
        finally:
            tracemalloc.stop()

    held(50, tmp_path / "warm")
    small, _ = held(1500, tmp_path / "small")
    large, res = held(3000, tmp_path / "large")
    assert res.computed == 3000
    assert 0 < (large - small) / 1500 < 400, (small, large)  # bytes per extra case


def _default_sigint() -> None:
    """In the child: Ctrl-C's default action, as in a terminal (a shell's background job, CI's for one, may
    have started this process with SIGINT ignored, which a child inherits and Python then keeps)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_a_refused_scheduler_port_is_told_at_once(monkeypatch, tmp_path):
    """A port nobody listens on is refused by the host in a millisecond; Dask's client would retry it for its
    whole timeout (10 s). The sweep asks no client, writes nothing, and names the address."""
    import dask.distributed

    def no_client(*args, **kwargs):
        raise AssertionError("a Dask client was asked to connect to a refused port")

    monkeypatch.setattr(dask.distributed, "Client", no_client)
    with socket.socket() as s:  # bound, never listening: the host refuses connections to it (held till the end)
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        with pytest.raises(ConnectionRefusedError, match=f"connection refused by 127.0.0.1:{port}"):
            run_sweep(GRID, tmp_path / "out", scheduler=f"tcp://127.0.0.1:{port}")
    assert not (tmp_path / "out").exists()


def test_a_listening_scheduler_passes_the_port_check(cluster):
    """The check lets a scheduler that listens through (the addressed-cluster sweep itself: the slow tier)."""
    c, _ = cluster
    assert c.scheduler_address.startswith("tcp://127.0.0.1:")
    assert refuse_closed_port(c.scheduler_address) is None
