"""Every generated artefact takes its names, units, bounds, choices and start values from the one
interface description (``smartbeam/runtime/interface.py``).

A copy of the package is edited in four places -- a parameter's default, a variable's unit, a
variable's description, a parameter's bounds -- and built: both kinds of model description, the C
variable table, the SSP's connectors and parameter sets and the result columns must all follow.
The unedited build's artefacts are checked against the interface table entry by entry.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest

from smartbeam.export.standalone import find_compiler
from smartbeam.runtime import interface

ROOT = Path(__file__).resolve().parents[1]
SSP_NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
          "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}

#: The edits, each a (file, old text, new text) of the copy.
EDITS = [
    ("runtime/interface.py", 'field="damping.beta", default=1e-4)', 'field="damping.beta", default=3e-4)'),
    ("runtime/interface.py", '"transverse velocity of the free end", "m/s"',
     '"transverse velocity of the free end", "mps"'),
    ("runtime/interface.py", '"m/s": {"m": 1, "s": -1},', '"m/s": {"m": 1, "s": -1},\n    "mps": {"m": 1, "s": -1},'),
    ("runtime/interface.py", '"actuator saturation V_max (|actuator_voltage| <= V_max)"',
     '"actuator saturation V_max, edited"'),
    ("runtime/bounds.py", '("Damping", "alpha"): (0.0, 1e6,', '("Damping", "alpha"): (0.0, 5e5,'),
]

BUILD = textwrap.dedent("""
    import json, sys
    import numpy as np
    from smartbeam.export.pythonfmus import build_fmus
    from smartbeam.cosim.master import write_results_csv
    from smartbeam.runtime.interface import RESULT_COLUMNS
    out = sys.argv[1]
    built = build_fmus(out, check=False, verbose=False, windows=False, ssp=True, standalone=True, fmi_versions=("2.0",))
    r = np.zeros(2, dtype=[(n, float) for n in ("time", *RESULT_COLUMNS)])
    write_results_csv(out + "/result.csv", r)
    print(json.dumps({k: str(v) for k, v in built.items()}))
""")


def _build(package_root: Path, out: Path) -> dict[str, Path]:
    env = {**os.environ, "PYTHONPATH": str(package_root)}
    proc = subprocess.run([sys.executable, "-c", BUILD, str(out)], capture_output=True, text=True, env=env,
                          cwd=package_root, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return {k: Path(v) for k, v in json.loads(proc.stdout.strip().splitlines()[-1]).items()}


def _copy_package(dest: Path) -> Path:
    shutil.copytree(ROOT / "smartbeam", dest / "smartbeam", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "fmu_src", dest / "smartbeam" / "fmu_src", ignore=shutil.ignore_patterns("__pycache__"))
    return dest


def _md(fmu: Path) -> dict[str, ET.Element]:
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    out = {sv.get("name"): sv for sv in root.iter("ScalarVariable")}
    out["__units__"] = root.find("UnitDefinitions")
    return out


def _model_data(fmu: Path) -> str:
    """The generated tables and value references (model_data.c and model_data.h) of a standalone FMU."""
    with zipfile.ZipFile(fmu) as z:
        return z.read("sources/model_data.c").decode() + z.read("sources/model_data.h").decode()


def _c_row(text: str, name: str) -> str:
    return next(line for line in text.splitlines() if line.strip().startswith(f'{{"{name}",'))


def _ssd(ssp: Path) -> ET.Element:
    with zipfile.ZipFile(ssp) as z:
        return ET.fromstring(z.read("SystemStructure.ssd"))


def _connector_unit(ssd: ET.Element, component: str, name: str) -> str:
    comp = next(c for c in ssd.iter(f"{{{SSP_NS['ssd']}}}Component") if c.get("name") == component)
    conn = next(c for c in comp.iter(f"{{{SSP_NS['ssd']}}}Connector") if c.get("name") == name)
    return conn.find("ssc:Real", SSP_NS).get("unit")


def _ssv_value(ssd: ET.Element, name: str) -> float:
    par = next(p for p in ssd.iter(f"{{{SSP_NS['ssv']}}}Parameter") if p.get("name") == name)
    return float(par.find("ssv:Real", SSP_NS).get("value"))


pytestmark = [pytest.mark.integration,
              pytest.mark.slow,  # two whole builds in fresh processes: the slow tier (tests/conftest.py)
              pytest.mark.skipif(find_compiler() is None, reason="no C compiler for the standalone FMUs")]


@pytest.fixture(scope="module")
def builds(tmp_path_factory):
    base = tmp_path_factory.mktemp("interface")
    plain = _build(_copy_package(base / "plain"), base / "plain_fmus")
    edited_root = _copy_package(base / "edited")
    for rel, old, new in EDITS:
        path = edited_root / "smartbeam" / rel
        text = path.read_text()
        assert text.count(old) == 1, (rel, old)  # the edit applies to exactly one entry
        path.write_text(text.replace(old, new))
    edited = _build(edited_root, base / "edited_fmus")
    return plain, edited


def test_unedited_artefacts_match_the_interface_table(builds):
    plain, _ = builds
    for model, key in (("SmartBeam", "SmartBeam"), ("AvcController", "AvcController")):
        for fmu in (plain[key], plain[f"standalone/{key}"]):
            md = _md(fmu)
            for vr, v in enumerate(interface.INTERFACES[model]):
                sv = md[v.name]
                assert int(sv.get("valueReference")) == vr and sv.get("description") == v.description
                assert (sv.get("causality"), sv.get("variability")) == (v.causality, v.variability)
                el = sv[0]
                if v.type == "Real":
                    assert el.get("unit") == v.unit
                if v.items:
                    assert (el.get("min"), el.get("max")) == ("1", str(len(v.items)))
                elif v.bounds and v.causality == "parameter":
                    assert float(el.get("min")) == v.bounds[0] and float(el.get("max")) == v.bounds[1]
        data = _model_data(plain[f"standalone/{key}"])
        for v in interface.INTERFACES[model]:
            row = _c_row(data, v.name)
            if v.items:  # the choice items, by value
                assert ", ".join(f"{i} = {n}" for i, n in enumerate(v.items, 1)) in row
    data = _model_data(plain["standalone/AvcController"])
    for choice in ("control_law", "reduction_method"):
        names = ", ".join(f'"{n}"' for n in interface.choice_items("AvcController", choice))
        assert f"{choice.upper()}_NAMES[" in data and f"= {{{names}}};" in data
    ssd = _ssd(plain["ssp"])
    for a, av, b, bv in interface.component_connections():
        conn = [c for c in ssd.iter(f"{{{SSP_NS['ssd']}}}Connection")
                if (c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
                == (a, av, b, bv)]
        assert len(conn) == 1, (a, av, b, bv)


def test_edited_default_reaches_every_start_value(builds):
    plain, edited = builds
    for fmu in (edited["SmartBeam"], edited["standalone/SmartBeam"]):
        assert float(_md(fmu)["rayleigh_beta"][0].get("start")) == 3e-4
    for fmu in (plain["SmartBeam"], plain["standalone/SmartBeam"]):
        assert float(_md(fmu)["rayleigh_beta"][0].get("start")) == 1e-4
    assert ", 0.0003, " in _c_row(_model_data(edited["standalone/SmartBeam"]), "rayleigh_beta")
    assert _ssv_value(_ssd(edited["ssp"]), "rayleigh_beta") == 3e-4
    assert _ssv_value(_ssd(plain["ssp"]), "rayleigh_beta") == 1e-4


def test_edited_unit_reaches_descriptions_connectors_and_columns(builds):
    plain, edited = builds
    for fmu in (edited["SmartBeam"], edited["standalone/SmartBeam"]):
        md = _md(fmu)
        assert md["tip_velocity"][0].get("unit") == "mps"
        assert "mps" in [u.get("name") for u in md["__units__"]]
    assert _connector_unit(_ssd(edited["ssp"]), "beam", "tip_velocity") == "mps"
    assert _connector_unit(_ssd(plain["ssp"]), "beam", "tip_velocity") == "m/s"
    header = (edited["SmartBeam"].parent / "result.csv").read_text().splitlines()[0]
    assert '"tip_velocity [mps]"' in header
    assert '"tip_velocity [m/s]"' in (plain["SmartBeam"].parent / "result.csv").read_text().splitlines()[0]


def test_edited_description_and_bounds_follow(builds):
    plain, edited = builds
    for fmu in (edited["AvcController"], edited["standalone/AvcController"]):
        assert _md(fmu)["voltage_limit"].get("description") == "actuator saturation V_max, edited"
    for fmu in (edited["SmartBeam"], edited["standalone/SmartBeam"]):
        assert float(_md(fmu)["rayleigh_alpha"][0].get("max")) == 5e5
    for fmu in (plain["SmartBeam"], plain["standalone/SmartBeam"]):
        assert float(_md(fmu)["rayleigh_alpha"][0].get("max")) == 1e6
    # the standalone beam checks rayleigh_alpha at run time against the same bound
    assert ", 500000.0, " in _c_row(_model_data(edited["standalone/SmartBeam"]), "rayleigh_alpha")
    assert ", 1000000.0, " in _c_row(_model_data(plain["standalone/SmartBeam"]), "rayleigh_alpha")
