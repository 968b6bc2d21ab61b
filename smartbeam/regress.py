"""Regression of FMU outputs against committed reference results (``smartbeam regress``).

References live in ``tests/reference/``: one CSV per run (every
``DECIMATE``-th communication point of the run, where results are compared) and ``reference.json``
saying which FMUs, parameters, step and tolerance produced them. Results are
compared with FMPy's ``validate_signal`` (the FMI Cross-Check tolerance tube
around the reference) and, as FMPy's tube also tolerates time shifts that
oscillatory signals hide in, the largest deviation must stay below
``RANGE_TOL`` of the signal's range: a signal passes when both hold.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .config import ControllerSettings, reference_config
from .cosim import CoSimulation, write_csv

__all__ = ["CASES", "REFERENCE_DIR", "run_cases", "compare", "update"]

REFERENCE_DIR = Path(__file__).resolve().parents[1] / "tests" / "reference"
SIGNALS = ("tip_displacement", "tip_velocity", "sensor_voltage", "actuator_voltage")
CASES = {f"{loop}_loop_element{e}": (e, loop == "closed") for e in (2, 4) for loop in ("open", "closed")}
STOP_TIME, STEP = 10.0, 1e-3
DECIMATE = 10
#: Largest deviation allowed, as a fraction of the reference signal's range. The FMUs are
#: deterministic (results repeat bit for bit here); 1e-6 leaves room for other BLAS builds.
#: FMPy's tube alone lets a doubled rayleigh_beta pass (it also allows a time shift).
RANGE_TOL = 1e-6


def run_cases(fmu_dir: Path, plant_overrides: dict | None = None) -> dict[str, np.ndarray]:
    """Run every case through the FMUs (element 4's from ``fmu_dir/element4``)."""
    from .report import ensure_fmus

    out = {}
    for element in (2, 4):
        d = fmu_dir if element == 2 else fmu_dir / f"element{element}"
        fmus = ensure_fmus(d, element, ControllerSettings(), verbose=False)
        cfg = reference_config(element)
        params = {"piezo_start": cfg.patch.start, "piezo_length": cfg.patch.length, **(plant_overrides or {})}
        with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as cs:
            for name, (e, closed) in CASES.items():
                if e == element:
                    out[name] = cs.run(STOP_TIME, STEP, params, None if closed else {"enabled": False})
    return out


def compare(results: dict, ref_dir: Path = REFERENCE_DIR) -> list[tuple]:
    """Rows ``(case, signal, outlier fraction, max deviation / range, passed)``."""
    from fmpy.util import read_csv, validate_signal

    rows = []
    for name, res in results.items():
        res = res[::DECIMATE]  # the references hold every DECIMATE-th communication point
        ref = read_csv(str(ref_dir / f"{name}.csv"))
        for sig in SIGNALS:
            _, _, _, outliers = validate_signal(t=res["time"], y=res[sig], t_ref=ref["time"], y_ref=ref[sig])
            frac = float(np.sum(outliers)) / len(outliers)
            y_ref = np.interp(res["time"], ref["time"], ref[sig])
            span = float(np.ptp(ref[sig])) or 1.0
            dev = float(np.max(np.abs(res[sig] - y_ref))) / span
            rows.append((name, sig, frac, dev, frac == 0.0 and dev <= RANGE_TOL))
    return rows


def update(results: dict, fmu_dir: Path, ref_dir: Path = REFERENCE_DIR) -> list[str]:
    """Rewrite the references; return what changed (against the old ones, where there were)."""
    from fmpy import read_model_description

    ref_dir.mkdir(parents=True, exist_ok=True)
    changes = []
    old = compare(results, ref_dir) if all((ref_dir / f"{n}.csv").is_file() for n in results) else None
    for name, res in results.items():
        write_csv(str(ref_dir / f"{name}.csv"), res[::DECIMATE])
    if old is None:
        changes.append("references created")
    else:
        changes += [f"{c}.{s}: max deviation {d:.3e} of range" for c, s, _, d, _ in old if d > 0]
        changes = changes or ["no change"]
    mds = {m: read_model_description(str(fmu_dir / f"{m}.fmu")) for m in ("SmartBeam", "AvcController")}
    meta = {
        "produced_by": "smartbeam regress --update",
        "fmus": {m: {"version": md.version, "generationTool": md.generationTool} for m, md in mds.items()},
        "cases": {n: {"patch_element": e, "controller": "enabled (balanced design)" if c else "disabled",
                      "beam_parameters": reference_config(e).to_parameters()} for n, (e, c) in CASES.items()},
        "controller_settings": ControllerSettings().__dict__,
        "stop_time_s": STOP_TIME, "communication_step_s": STEP, "stored_every_nth_point": DECIMATE,
        "tolerance": "no outlier from the fmpy.util.validate_signal tube (FMI Cross-Check) and "
                     f"max |result - reference| <= {RANGE_TOL:g} x range of the reference signal",
    }
    (ref_dir / "reference.json").write_text(json.dumps(meta, indent=2, default=str))
    return changes
