"""Shared fixtures, and the slow tier.

Tests marked ``slow`` (long end-to-end runs and other tools' whole pipelines: Wine, the sanitizer builds, the
whole report, the whole-study examples, the sweep's command-line runs, CVode over 10 s of the element-4 beam,
the documentation's ``sh`` and FMU-building snippets; docs/dev/contributing.md has the list) are
left out of the default command, which stays a few minutes long; ``-m slow`` runs them alone (CI runs
it after the default command), ``--run-slow`` runs them with the rest, and so does naming their files or
test ids (``pytest tests/test_windows.py``). Any other ``-m`` expression leaves them out too.

The extension-heavy modules the tests use are imported before any FMU is
loaded: a Python host that first imports one of them after instantiating a
pythonfmu FMU can abort at interpreter exit (see smartbeam.cosim.master).
"""
import os
import re
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot  # noqa: E402,F401
import pytest  # noqa: E402

import smartbeam.cosim.master  # noqa: E402,F401  (numpy, scipy, python-control, pythonfmu)
from smartbeam.export.compilecache import CACHE_ENV, cache_folder  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "fmu_src"))  # the slave templates, for the unit tier


def pytest_addoption(parser):
    parser.addoption("--run-slow", action="store_true",
                     help="also run the tests marked slow (the default command leaves them out; -m slow runs "
                          "them alone)")


def _slow_chosen(config) -> bool:
    """Whether the run chooses the slow tier itself: --run-slow, a marker expression (-m) that names slow, or
    files and test ids named on the command line (what is named runs)."""
    return bool(config.getoption("--run-slow") or re.search(r"\bslow\b", config.getoption("markexpr") or "")
                or config.args_source == pytest.Config.ArgsSource.ARGS)


def pytest_collection_modifyitems(config, items):
    """Leave the slow tier out, unless the run chooses it (:func:`_slow_chosen`)."""
    if _slow_chosen(config):
        return
    slow = [item for item in items if item.get_closest_marker("slow")]
    if slow:
        config.hook.pytest_deselected(items=slow)
        items[:] = [item for item in items if not item.get_closest_marker("slow")]


def pytest_terminal_summary(terminalreporter, config):
    if not _slow_chosen(config) and not config.getoption("collectonly"):
        terminalreporter.write_line("the slow tier was left out: `python -m pytest -m slow` runs it "
                                    "(CI runs both)")


@pytest.fixture(scope="session", autouse=True)
def compile_cache(tmp_path_factory):
    """One compile cache for the whole run (smartbeam.export.compilecache), shared by pytest-xdist's workers
    and the commands the tests start: the suite builds the same standalone FMUs in many modules, and a
    library compiled from the same inputs is the same library. A cache the caller set is kept."""
    chosen = cache_folder()
    if chosen is not None:
        yield chosen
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
