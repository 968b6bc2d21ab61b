"""Regression of FMU outputs against the committed references in smartbeam/studies/reference
(written by `smartbeam regress --update`)."""
import contextlib
import io
from types import SimpleNamespace

import pytest

pytestmark = pytest.mark.integration


def regress(fmu_dir, *extra):
    """`smartbeam regress --fmu-dir DIR ...` in this process (main() returns the console script's exit code;
    tests/test_cosim.py runs the command line once in a subprocess): its exit code, stdout and stderr."""
    from smartbeam.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(["regress", "--fmu-dir", str(fmu_dir), *extra])
        except SystemExit as exc:
            rc = exc.code
    return SimpleNamespace(returncode=rc, stdout=out.getvalue(), stderr=err.getvalue())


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
    # the reference case's 1e-4 s (runtime.config.Damping), doubled
    r = regress(fmu_dir, "--param", "rayleigh_beta=2e-4")
    assert r.returncode == 1
    assert "REGRESSION" in r.stderr and "open_loop_element2.tip_displacement" in r.stderr


@pytest.mark.parametrize("param, failing", [
    ("beam_thickness=0.000505", "open_loop_element2.tip_displacement"),  # +1 % of the reference 0.5 mm
    # -5 % of the reference 0.1 (+5 % makes both element-4 designs unstable with the full plant, max |z|
    # 1.0000016 and 1.0019: the controller FMU refuses them, so regress stops with an error instead)
    ("target_damping_ratio=0.095", "closed_loop_element2.tip_displacement"),
    ("initial_tip_displacement=0.02", "closed_loop_element4.actuator_voltage"),  # twice the 1 cm release
])
def test_regress_is_sharp(fmu_dir, param, failing):
    """Small physical changes fail, far above the loops' measured round-off sensitivity."""
    r = regress(fmu_dir, "--param", param)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "REGRESSION" in r.stderr and failing in r.stderr
    assert "round-off sensitivity" in r.stdout


def test_regress_named_fmus_run_the_cases_they_serve(fmu_dir, fmus):
    # the controller FMU of the session fixture is designed for the reference patch (element 2)
    r = regress(fmu_dir, str(fmus["AvcController"]))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "all 4 signals within tolerance" in r.stdout and "closed_loop_element2" in r.stdout
    assert "open_loop" not in r.stdout
    r = regress(fmu_dir, str(fmus["SmartBeam"]))  # the parametric beam: all four cases
    assert r.returncode == 0 and "all 16 signals within tolerance" in r.stdout, r.stdout + r.stderr


def test_regress_rejects_a_file_that_is_not_our_fmu(fmu_dir, fmus):
    r = regress(fmu_dir, str(fmus["ssp"]))
    assert r.returncode == 2
    assert "SmartBeamAVC.ssp" in r.stderr and "error" in r.stderr
