"""SSP and FMU archives as untrusted files: every input fed once, broken archives, zip slip, zip bombs.

Every file here is one a user may have been sent: validate_ssp must return
its problems (never raise), the SSP runners must refuse it with a CosimError
before they run anything, and nothing may be written outside the folder an
archive is extracted to.
"""
import importlib.util
import shutil
import zipfile

import pytest

from smartbeam.tools.cosim import CosimError
from smartbeam.tools.engines import run_fmpy_ssp, run_libcosim
from smartbeam.tools.fmufiles import rewrite_zip
from smartbeam.tools.ssp import validate_ssp

pytestmark = pytest.mark.integration
H = 1e-3
HAVE_LIBCOSIM = importlib.util.find_spec("libcosimpy") is not None


def runners(ssp):
    """Both SSP runners on ``ssp`` (libcosim where libcosimpy is installed), each a short run."""
    out = [("fmpy", lambda: run_fmpy_ssp(ssp, 0.01, H))]
    if HAVE_LIBCOSIM:
        out.append(("libcosim", lambda: run_libcosim(0.01, H, ssp=ssp)))
    return out


def assert_refused(ssp, expected):
    """validate_ssp reports ``expected`` and every runner raises CosimError naming it."""
    problems = validate_ssp(ssp)
    assert any(expected in p for p in problems), problems
    for name, run in runners(ssp):
        with pytest.raises(CosimError, match="is not the closed loop") as info:
            run()
        assert expected in str(info.value), (name, str(info.value))


def edit_ssd(ssp, old: bytes, new: bytes):
    def edit(name, data):
        if name != "SystemStructure.ssd":
            return data
        assert old in data
        return data.replace(old, new)

    rewrite_zip(ssp, edit)
    return ssp


# --- every input fed exactly once ----------------------------------------------------------

FEEDBACK = (b'<ssd:Connection startElement="controller" startConnector="actuator_voltage" endElement="beam" '
            b'endConnector="actuator_voltage" />')


def test_an_input_fed_twice_is_refused(fmus, tmp_path):
    """A second connection into beam.actuator_voltage: simulate_ssp ran it open loop in silence (issue #20)."""
    bad = shutil.copy(fmus["ssp"], tmp_path / "twice.ssp")
    second = b'<ssd:Connection startElement="disturbance" startConnector="tip_force" endElement="beam" ' \
             b'endConnector="actuator_voltage" />'
    edit_ssd(bad, FEEDBACK, FEEDBACK + b"\n      " + second)
    assert_refused(bad, "input beam.actuator_voltage is fed by 2 connections (controller.actuator_voltage, "
                        "disturbance.tip_force)")


def test_the_same_connection_twice_is_refused(fmus, tmp_path):
    bad = shutil.copy(fmus["ssp"], tmp_path / "dup.ssp")
    edit_ssd(bad, FEEDBACK, FEEDBACK + b"\n      " + FEEDBACK)
    assert_refused(bad, "input beam.actuator_voltage is fed by 2 connections")


def test_our_ssp_still_passes(fmus):
    assert validate_ssp(fmus["ssp"]) == []
