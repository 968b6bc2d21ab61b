"""Regression of FMU outputs against committed reference results (``smartbeam regress``).

References live in ``smartbeam/studies/reference/`` (package data): one CSV per run (every
``DECIMATE``-th communication point of the run, where results are compared) and ``reference.json``
saying which FMUs, parameters, step and tolerance produced them. Results are
compared with FMPy's ``validate_signal`` (the FMI Cross-Check tolerance tube
around the reference) and, as FMPy's tube also tolerates time shifts that
oscillatory signals hide in, the largest deviation must stay below
``RANGE_TOL`` of the signal's range: a signal passes when both hold.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import read_model_description
from fmpy.util import validate_signal

from smartbeam.runtime.interface import RESULT_COLUMNS
from smartbeam.runtime.config import ControllerSettings, reference_config
from smartbeam.export.archives import check_archive
from smartbeam.export.records import read_build_info
from smartbeam.cosim.master import CoSimulation, atomic_write, read_results_csv, write_results_csv
from smartbeam.studies.report import ensure_fmus
from smartbeam.studies.text import table

__all__ = ["CASES", "REFERENCE_DIR", "run_cases", "compare", "update", "regress", "Regression",
           "classify_fmus", "source_checkout"]

#: The committed references: package data, installed with smartbeam.
REFERENCE_DIR = Path(__file__).resolve().parent / "reference"


def source_checkout() -> Path | None:
    """The project folder when smartbeam runs from a source checkout (editable install), else None.

    Returns
    -------
    Path or None
        The folder holding smartbeam's ``pyproject.toml``, or None for an installed package.
    """
    root = Path(__file__).resolve().parents[2]
    pyproject = root / "pyproject.toml"
    return root if pyproject.is_file() and 'name = "smartbeam"' in pyproject.read_text() else None
SIGNALS = RESULT_COLUMNS  # from the interface description
CASES = {f"{loop}_loop_element{e}": (e, loop == "closed") for e in (2, 4) for loop in ("open", "closed")}
STOP_TIME, STEP = 10.0, 1e-3
DECIMATE = 10
#: Largest deviation allowed, as a fraction of the reference signal's range. Why this number:
#: the loops' own sensitivity to round-off, measured at every run (a 4-ulp change of the initial
#: state moves every signal, the saturated actuator voltage included, by at most ~2e-13 of range),
#: and the spread across Pythons 3.10-3.13, numpy and scipy versions (<= 5e-13 of range, measured
#: with benchmarks/check_pythons.py) are far below it. The largest effect is the machine's: the
#: controller design (balanced truncation, pole placement) is rebuilt with the machine's BLAS, and
#: its kernel moves the closed-loop actuator voltage by 1.8e-7 to 1.13e-6 of range (five OpenBLAS
#: kernels forced with OPENBLAS_CORETYPE: Nehalem, Sandybridge, Haswell, Zen, Prescott -- the last
#: failed the earlier 1e-6). 1e-5 is 9x above that; the physical changes tested deviate by 2e-2 to
#: 9e-1 of range, 2000x and more above it (a doubled rayleigh_beta, beam_thickness +1 %,
#: target_damping_ratio -5 %, a doubled release: all fail, tested).
#: A run whose measured sensitivity comes within 1/100 of it is reported as not conclusive.
#: FMPy's tube alone lets a doubled rayleigh_beta pass (it also allows a time shift).
RANGE_TOL = 1e-5
#: The measured round-off sensitivity must stay this far below RANGE_TOL for a run to be conclusive.
SENSITIVITY_MARGIN = 100.0


def _case_of(path: Path, beam: dict, what: str) -> int:
    """The reference case (element 2 or 4) whose beam parameters are ``beam``, for the FMU ``path``."""
    elements = [e for e in (2, 4) if reference_config(e).to_parameters() == beam]
    if not elements:
        raise ValueError(f"FMU {path}: {what} neither reference case (piezo_start = "
                         f"{beam.get('piezo_start')!r} m; the cases use element 2 or 4)")
    return elements[0]


def classify_fmus(paths) -> dict[int, dict[str, Path]]:
    """Which cases the given FMU files serve: ``{element: {"SmartBeam"|"AvcController": path}}``.

    The beam FMU is parametric in the patch position, so a SmartBeam FMU
    serves both elements (a standalone one only the case it was generated for); a controller FMU serves the
    element whose beam it was designed for (the beam parameters in its build record).

    Parameters
    ----------
    paths : iterable of path-like or None
        The FMU files (none: no FMU given).

    Returns
    -------
    dict of int to dict of str to Path
        Per reference case (element 2 and 4), the given FMUs that serve it, by model name.

    Raises
    ------
    ValueError
        For a file that is not one of our FMUs or a controller built for neither reference case.
    """
    out: dict[int, dict[str, Path]] = {2: {}, 4: {}}
    for path in map(Path, paths or []):
        if not path.is_file():
            raise ValueError(f"FMU {path}: no such file")
        problems = check_archive(path, f"FMU {path}")
        if problems:  # an untrusted file: refused before anything of it is read
            raise ValueError(f"FMU {path}: not an FMU the tools will open ("
                             + "; ".join(q.removeprefix(f"FMU {path}: ") for q in problems) + ")")
        try:
            name = read_model_description(str(path)).modelName
        except Exception as exc:  # noqa: BLE001 - not a zip, no modelDescription.xml, invalid XML ...
            raise ValueError(f"FMU {path}: not an FMU ({' '.join(str(exc).split())})") from None
        if name == "SmartBeam":
            info = read_build_info(path)
            if info.get("kind") == "standalone":  # its patch is the build's: it serves that case only
                out[_case_of(path, info.get("start_values", {}), "a standalone beam generated for")][name] = path
            else:
                out[2][name] = out[4][name] = path
        elif name == "AvcController":
            out[_case_of(path, read_build_info(path)["beam_parameters"], "a controller designed for")][name] = path
        else:
            raise ValueError(f"FMU {path}: model {name!r} is neither SmartBeam nor AvcController")
    return out


def run_cases(fmu_dir: Path, plant_overrides: dict | None = None, fmus=None,
              design_overrides: dict | None = None) -> dict[str, Any]:
    """Run the cases through FMUs built for them (from ``fmu_dir``, or matched builds below it).

    ``plant_overrides``: beam parameters set into the beam FMU (the controller stays the
    reference design: a perturbed beam). ``design_overrides``: controller design settings
    (``ControllerSettings`` fields), for which matching FMUs are built. ``fmus``: FMU files to
    regress instead of those in ``fmu_dir`` (see :func:`classify_fmus`); then only the cases they
    take part in are run.

    Each closed-loop case is also run a second time with the initial tip displacement moved by
    4 ulps: the difference (in ``results["sensitivity"]``: case -> signal -> fraction of range) is
    the loop's own sensitivity to round-off, against which the tolerance is judged.

    Parameters
    ----------
    fmu_dir : Path
        The FMU folder (FMUs built for other settings go below it).
    plant_overrides : dict, optional
        Beam parameters set into the beam FMU.
    fmus : list of path-like, optional
        FMU files to regress instead of those in ``fmu_dir``.
    design_overrides : dict, optional
        Controller design settings, for which matching FMUs are built.

    Returns
    -------
    dict
        Case name -> its result (a structured array), and ``"sensitivity"`` (case -> signal -> fraction
        of range) and ``"fmus"`` (element -> the FMU files that ran, by model name).

    Raises
    ------
    ValueError
        For an FMU file :func:`classify_fmus` refuses, or an invalid design setting.
    """
    given = classify_fmus(fmus) if fmus else None
    settings = replace(ControllerSettings(), **(design_overrides or {}))
    out: dict[str, Any] = {}  # case -> result, and "sensitivity", "fmus"
    sensitivity, used = {}, {}
    for element in (2, 4):
        if given is not None and not given[element]:
            continue
        fmus_e = dict(ensure_fmus(fmu_dir, element, settings, verbose=False))
        fmus_e.update(given[element] if given else {})
        used[element] = fmus_e
        cfg = reference_config(element)
        (patch,) = cfg.patches  # the reference cases have one pair
        params = {"piezo_start": patch.start, "piezo_length": patch.length, **(plant_overrides or {})}
        with CoSimulation(fmus_e["SmartBeam"], fmus_e["AvcController"]) as cs:
            for name, (e, closed) in CASES.items():
                if e == element and (given is None or closed or "SmartBeam" in given[element]):
                    out[name] = cs.run(STOP_TIME, STEP, params, None if closed else {"enabled": False})
                    if closed:  # the same run, its initial state moved by 4 ulps
                        w0 = float(out[name]["tip_displacement"][0]) * (1 + 4 * np.finfo(float).eps)
                        twin = cs.run(STOP_TIME, STEP, {**params, "initial_tip_displacement": w0})
                        sensitivity[name] = {sig: float(np.max(np.abs(twin[sig] - out[name][sig])))
                                             / (float(np.ptp(out[name][sig])) or 1.0) for sig in SIGNALS}
    out["sensitivity"] = sensitivity
    out["fmus"] = used  # element -> the FMU files that ran
    return out


def compare(results: dict, ref_dir: Path = REFERENCE_DIR) -> list[tuple]:
    """Rows ``(case, signal, outlier fraction, max deviation / range, passed)``.

    Parameters
    ----------
    results : dict
        :func:`run_cases`' results (its ``"sensitivity"`` and ``"fmus"`` entries are skipped).
    ref_dir : Path, optional
        The reference folder, holding ``<case>.csv`` for every case in ``results``.

    Returns
    -------
    list of tuple
        One row per case and signal, ``passed`` when the signal has no outlier from the validation tube
        and deviates by at most :data:`RANGE_TOL` of the reference's range.
    """
    rows = []
    for name, res in results.items():
        if name in ("sensitivity", "fmus"):
            continue
        res = res[::DECIMATE]  # the references hold every DECIMATE-th communication point
        ref = read_results_csv(ref_dir / f"{name}.csv")
        for sig in SIGNALS:
            _, _, _, outliers = validate_signal(t=res["time"], y=res[sig], t_ref=ref["time"], y_ref=ref[sig])
            frac = float(np.sum(outliers)) / len(outliers)
            y_ref = np.interp(res["time"], ref["time"], ref[sig])
            span = float(np.ptp(ref[sig])) or 1.0
            dev = float(np.max(np.abs(res[sig] - y_ref))) / span
            rows.append((name, sig, frac, dev, frac == 0.0 and dev <= RANGE_TOL))
    return rows


def update(results: dict, fmu_dir: Path, ref_dir: Path = REFERENCE_DIR) -> list[str]:
    """Rewrite the references; return what changed (against the old ones, where there were).

    Parameters
    ----------
    results : dict
        :func:`run_cases`' results.
    fmu_dir : Path
        The FMU folder, whose FMUs ``reference.json`` names when ``results`` does not say which ran.
    ref_dir : Path, optional
        The reference folder (made if missing).

    Returns
    -------
    list of str
        The changes: ``references created``, ``no change``, or each signal's largest deviation.
    """
    ref_dir.mkdir(parents=True, exist_ok=True)
    changes = []
    cases = [n for n in results if n in CASES]
    old = compare({n: results[n] for n in cases}, ref_dir) \
        if all((ref_dir / f"{n}.csv").is_file() for n in cases) else None
    for name, res in results.items():
        if name not in CASES:
            continue
        write_results_csv(ref_dir / f"{name}.csv", res[::DECIMATE])
    if old is None:
        changes.append("references created")
    else:
        changes += [f"{c}.{s}: max deviation {d:.3e} of range" for c, s, _, d, _ in old if d > 0]
        changes = changes or ["no change"]
    ran = results.get("fmus", {}).get(2) or {m: fmu_dir / f"{m}.fmu" for m in ("SmartBeam", "AvcController")}
    mds = {m: read_model_description(str(ran[m])) for m in ("SmartBeam", "AvcController")}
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
    with atomic_write(ref_dir / "reference.json") as f:
        f.write(json.dumps(meta, indent=2, default=str))
    return changes


@dataclass(frozen=True)
class Regression:
    """A regression run (:func:`regress`): what it found and what to say.

    Parameters
    ----------
    results : dict
        :func:`run_cases`' results.
    rows : list of tuple
        :func:`compare`'s rows (none after an update).
    changes : list of str
        What an update changed (:func:`update`; none without one).
    notes : list of str
        Remarks for stderr, before anything else: the cases whose FMUs were not those in ``fmu_dir``.
    text : str
        What to print on stdout: the comparison's table and the round-off line (only the table when
        not conclusive), or the update's changes and where the references were written.
    inconclusive : str or None
        Why the comparison is not conclusive (the loops' own round-off sensitivity comes within
        ``1/SENSITIVITY_MARGIN`` of ``RANGE_TOL``), else None.
    failed : list of str
        The signals out of tolerance, as ``case.signal``.
    """

    results: dict
    rows: list
    changes: list
    notes: list
    text: str
    inconclusive: str | None
    failed: list

    @property
    def passed(self) -> bool:
        """Whether the run is conclusive and every signal is within tolerance."""
        return self.inconclusive is None and not self.failed


def regress(fmu_dir: Path, plant_overrides: dict | None = None, fmus=None, design_overrides: dict | None = None,
            ref_dir: Path | None = None, update_references: bool = False) -> Regression:
    """Run the reference cases (:func:`run_cases`) and compare them with the references, or rewrite them.

    Parameters
    ----------
    fmu_dir : path-like
        The FMU folder (FMUs built for other cases go below it).
    plant_overrides : dict, optional
        Beam parameters set into the beam FMU (a perturbed beam under the reference controller).
    fmus : list of path-like, optional
        FMU files to regress instead of those in ``fmu_dir`` (:func:`classify_fmus`).
    design_overrides : dict, optional
        Controller design settings, for which matching FMUs are built.
    ref_dir : path-like, optional
        The reference folder (default: :data:`REFERENCE_DIR`).
    update_references : bool, optional
        Rewrite the references from this run (:func:`update`) instead of comparing with them.

    Returns
    -------
    Regression
        Its ``text`` ends with ``all N signals within tolerance`` when every signal passed.

    Raises
    ------
    ValueError
        For a file in ``fmus`` that is not one of our FMUs, invalid design settings, or (when comparing)
        a reference folder without ``reference.json``; checked before anything is run.
    smartbeam.cosim.master.CosimError
        If an FMU refuses a value (such as a ``plant_overrides`` one) or a co-simulation fails.
    """
    fmu_dir = Path(fmu_dir)
    ref_dir = Path(ref_dir) if ref_dir is not None else REFERENCE_DIR
    classify_fmus(fmus)  # the FMU files: ours, and for a reference case?
    ControllerSettings(**(design_overrides or {}))  # the design settings: valid?
    if not update_references and not (ref_dir / "reference.json").is_file():
        raise ValueError(f"no references in {ref_dir}: run `smartbeam regress --update` first")
    results = run_cases(fmu_dir, plant_overrides, fmus, design_overrides)
    notes = []
    for element, paths in sorted(results.get("fmus", {}).items()):
        where = sorted({str(p.parent) for p in paths.values()})
        if where != [str(fmu_dir)]:
            notes.append(f"element {element}: ran the FMUs in {', '.join(where)} (built for the case; those in "
                         f"{fmu_dir} were not)")
    if update_references:
        changes = update(results, fmu_dir, ref_dir)
        return Regression(results, [], changes, notes, "\n".join([*changes, f"references written to {ref_dir}"]),
                          None, [])
    rows = compare(results, ref_dir)
    sens = results.get("sensitivity", {})
    lines = [table(["case", "signal", "outliers", "max dev / range", "round-off sensitivity", "result"],
                   [(c, s, f"{f:.1%}", f"{d:.2e}", f"{sens[c][s]:.1e}" if c in sens else "-",
                     "pass" if ok else "FAIL") for c, s, f, d, ok in rows])]
    failed = [f"{c}.{s}" for c, s, _, _, ok in rows if not ok]
    worst = max((v for case in sens.values() for v in case.values()), default=0.0)
    if worst * SENSITIVITY_MARGIN > RANGE_TOL:
        why = (f"not conclusive: the closed loop's own round-off sensitivity here ({worst:.1e} of range) "
               f"is within 1/{SENSITIVITY_MARGIN:g} of the tolerance {RANGE_TOL:g}")
        return Regression(results, rows, [], notes, lines[0], why, failed)
    lines.append(f"closed loops' round-off sensitivity (a 4-ulp change of the initial state): at most {worst:.1e} "
                 f"of range, {RANGE_TOL / max(worst, 1e-300):.0e} times below the tolerance {RANGE_TOL:g}")
    if not failed:
        lines.append(f"all {len(rows)} signals within tolerance")
    return Regression(results, rows, [], notes, "\n".join(lines), None, failed)
