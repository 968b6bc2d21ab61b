"""Shared fixtures, and the slow tier.

Tests marked ``slow`` (cross-tool and long end-to-end checks: Wine, the sanitizers, Dask clusters of
processes, CVode over 10 s, the whole report, the examples, the documentation's command snippets) are
left out of the default command, which stays a few minutes long; ``-m slow`` runs them alone (CI runs
it after the default command), ``--run-slow`` runs them with the rest.

The extension-heavy modules the tests use are imported before any FMU is
loaded: a Python host that first imports one of them after instantiating a
pythonfmu FMU can abort at interpreter exit (see smartbeam.cosim.master).
"""
import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot  # noqa: E402,F401
import pytest  # noqa: E402

import smartbeam.cosim.master  # noqa: E402,F401  (numpy, scipy, python-control, pythonfmu)
from smartbeam.export.compilecache import CACHE_ENV  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "fmu_src"))  # the slave templates, for the unit tier


def pytest_addoption(parser):
    parser.addoption("--run-slow", action="store_true",
                     help="also run the tests marked slow (the default command leaves them out; -m slow runs "
                          "them alone)")


def pytest_collection_modifyitems(config, items):
    """Leave the slow tier out, unless --run-slow is given or a marker expression (-m) chooses itself."""
    if config.getoption("--run-slow") or config.getoption("markexpr"):
        return
    slow = [item for item in items if item.get_closest_marker("slow")]
    if slow:
        config.hook.pytest_deselected(items=slow)
        items[:] = [item for item in items if not item.get_closest_marker("slow")]


def pytest_terminal_summary(terminalreporter, config):
    if not (config.getoption("--run-slow") or config.getoption("markexpr")):
        terminalreporter.write_line("the slow tier was left out: `python -m pytest -m slow` runs it "
                                    "(CI runs both)")


@pytest.fixture(scope="session", autouse=True)
def compile_cache(tmp_path_factory):
    """One compile cache for the whole run (smartbeam.export.compilecache), shared by pytest-xdist's workers
    and the commands the tests start: the suite builds the same standalone FMUs in many modules, and a
    library compiled from the same inputs is the same library. A cache the caller set is kept."""
    if os.environ.get(CACHE_ENV):
        yield Path(os.environ[CACHE_ENV])
        return
    base = tmp_path_factory.getbasetemp()
    folder = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "compile-cache"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(CACHE_ENV, str(folder))
        yield folder


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """Both FMUs of the reference case, built once into a temporary folder."""
    from smartbeam.export.pythonfmus import build_fmus

    return build_fmus(tmp_path_factory.mktemp("fmus"), verbose=False)


@pytest.fixture(scope="session")
def resources(tmp_path_factory):
    """Resources folders as the two FMUs carry them, for the slave classes run directly (unit tier)."""
    from smartbeam.export.pythonfmus import build_records, write_build_record

    records = build_records()
    out = {}
    for model, record in records.items():
        d = tmp_path_factory.mktemp(model)
        write_build_record(d, record)
        out[model] = d
    return out
