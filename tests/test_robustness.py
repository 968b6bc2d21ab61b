"""Table-driven robustness: every hostile case, in its own Python host, survives, says why and recovers.

Each row: the case (tests/robust_cases.py), the FMI statuses it must get, a text
its messages must contain, and whether the instance must end as a clean run
does. pythonfmu 0.7.0 can return only fmi2OK or fmi2Fatal from setters and
initialisation (and its fatal path corrupts the host), so a refused value
returns ok, is logged, and the next doStep returns discard.
"""
from __future__ import annotations

import json
from pathlib import Path

import fresh
import pytest

from smartbeam.runtime.config import reference_config

pytestmark = pytest.mark.integration
HERE = Path(__file__).resolve().parent

D, OK = "discard", "ok"
TABLE = [
    ("repeated_bad_parameters", [OK] * 10 + [D], "parameter n_elements = 0 is invalid"),
    ("nonfinite_inputs", [OK, D] * 3, "input actuator_voltage = -inf is invalid: must be a finite number"),
    ("bad_steps", [D] * 6, "communicationStepSize = 10000000000.0 s is invalid: must be a finite number in (0, 1e+09]"),
    ("huge_step_is_exact", [OK], ""),
    ("hostile_parameters", [OK] * 5, "rayleigh_beta = 1e+300 is invalid: must lie in [0, 1]"),
    ("fixed_parameter_after_init_and_terminate", [OK, D, OK, D], "doStep after fmi2Terminate"),
    ("bad_states", [OK, D] * 3, "the state comes from another build"),
    ("sweep_with_refusals", [OK, OK, D] * 4, "rayleigh_beta = -1.0 is invalid"),
    ("controller_overflowing_input", [D], "the observer state would become non-finite"),
    ("controller_bad_steps_and_parameters", [OK, OK, OK, OK, OK, OK, D],  # the 1e-13 s sliver: ok (held)
     "s is invalid: must equal the FMU's current time 1020000.00001 s"),
    ("set_string_not_utf8", [OK] * 9,
     "fmi2SetString refused: value reference 0 (value bytes that are not UTF-8): this FMU has no String variables"),
    ("null_model_parts", ["refused", D] * 3, "the state's plant state x is null"),
    ("huge_inputs", [D, OK, D, OK],
     "input tip_force = 1e+308 refused for this step: the modal load of mode 1 would not be a finite number"),
    ("state_fuzzing", [[True, True]] * 3, ""),
    ("format_strings_in_logged_text", ["refused"] * 4 + [OK], "control_law = '%n%n%s%s%x' is invalid"),
]
MORE_TEXT = {  # further texts some cases must log
    "bad_steps": ["communicationStepSize = 0.0 s", "communicationStepSize = nan s",
                  "currentCommunicationPoint = 0.005 s is invalid"],
    "hostile_parameters": ["beam_youngs_modulus = 1e+308 is invalid", "piezo_length = 1e-12 is invalid",
                           "n_elements = 2147483647 is invalid", "n_elements = 2000 is invalid"],
    "bad_states": ["not a smartbeam FMU state", "NaN in the state"],
    "null_model_parts": ["the state's time grid is null", "the state's control law does not fit its mode"],
    "huge_inputs": ["input tip_force = -1e+308 refused for this step"],
    "controller_bad_steps_and_parameters": ["sample_period = 1e-300 refused", "voltage_limit = inf is invalid",
                                            "reduction_method = 9 is invalid"],
}


@pytest.fixture(scope="module")
def other_beam(tmp_path_factory):
    from smartbeam.export.pythonfmus import build_fmus

    return build_fmus(tmp_path_factory.mktemp("other"), reference_config(4), verbose=False, ssp=False)["SmartBeam"]


#: Rows that crash the host on some Pythons (none now). pythonfmu 0.7.0's fmi2SetString looks our method up with
#: a decode error pending; on 3.10 (and for the controller, whose instances keep their attributes in a dict of
#: their own, on 3.11+) the lookup's miss in the instance's attributes took that error for its own and the host
#: crashed: the slaves now keep ``set_string`` in the instance itself (smartbeam.runtime.slave._SetString).
KNOWN_HOST_CRASHES: dict = {}


@pytest.mark.parametrize("case, statuses, text",
                         [pytest.param(*row, id=row[0], marks=KNOWN_HOST_CRASHES.get(row[0], ())) for row in TABLE])
def test_hostile_case(fmus, other_beam, case, statuses, text):
    # a fresh host process (forked from one that has only made the imports: tests/fresh.py)
    p = fresh.run("script", HERE / "robust_cases.py", [case, str(fmus["SmartBeam"]), str(fmus["AvcController"]),
                                                      str(other_beam)], timeout=300)
    assert p.returncode == 0, (p.returncode, p.stderr[-3000:])  # the host survives and exits normally
    r = json.loads(p.stdout.strip().splitlines()[-1])
    assert r["statuses"] == statuses
    for t in [text, *MORE_TEXT.get(case, [])]:
        assert t in r["message"], (t, r["message"])
    assert r["kept"], "the previous values and state are kept"
    assert r["clean_after"], "afterwards the instance gives what a clean run gives"
