"""Shared fixtures.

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
