"""Regression of FMU outputs against tests/reference (written by `smartbeam regress --update`)."""
import subprocess
import sys

import pytest

pytestmark = pytest.mark.integration


def regress(fmu_dir, *extra):
    return subprocess.run([sys.executable, "-m", "smartbeam.cli", "regress", "--fmu-dir", str(fmu_dir), *extra],
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def fmu_dir(fmus, tmp_path_factory):
    d = tmp_path_factory.mktemp("regress_fmus")
    for p in fmus.values():
        (d / p.name).write_bytes(p.read_bytes())
    return d  # element 4's FMUs are built into d/element4 by the first run


def test_regress_passes_on_committed_references(fmu_dir):
    r = regress(fmu_dir)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "all 16 signals within tolerance" in r.stdout


def test_regress_fails_and_names_signal_when_damping_doubles(fmu_dir):
    r = regress(fmu_dir, "--param", "rayleigh_beta=2e-4")  # reference value 1e-4 (MODEL.md §1), doubled
    assert r.returncode == 1
    assert "REGRESSION" in r.stderr and "open_loop_element2.tip_displacement" in r.stderr
