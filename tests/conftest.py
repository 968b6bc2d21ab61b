"""Shared fixtures.

numpy, scipy and python-control are imported before any FMU is loaded: a
Python host whose pythonfmu FMUs are the first to import them can abort at
interpreter exit (see README, "Using the FMUs in another simulator").
"""
import json
import sys
from pathlib import Path

import control  # noqa: F401
import numpy  # noqa: F401
import scipy.linalg  # noqa: F401
import scipy.signal  # noqa: F401
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "fmu_src"))  # the slave modules, for the unit tier


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """Both FMUs of the reference case, built once into a temporary folder."""
    from smartbeam.fmubuild import build_fmus

    return build_fmus(tmp_path_factory.mktemp("fmus"), verbose=False)


@pytest.fixture(scope="session")
def controller_resources(tmp_path_factory):
    """A resources folder as the controller FMU carries it (for the unit tier)."""
    from smartbeam.config import ControllerSettings, SmartBeamConfig
    from smartbeam.fmubuild import _controller_resource

    d = tmp_path_factory.mktemp("resources")
    (d / "reduced_plant.json").write_text(json.dumps(_controller_resource(SmartBeamConfig(), ControllerSettings())))
    return d
