"""The report's tables: as text (report.txt: :func:`study_tables`, :func:`law_table`) and as numbers
(summary.json: :func:`summary_numbers`, rounded by :func:`summary_for_json` to the precision each key states)."""
from __future__ import annotations

import math

import numpy as np

from smartbeam.runtime.config import ControllerSettings
from smartbeam.studies.report.runs import METHODS, OPEN_LOOP_LONG_RUN, CaseResult
from smartbeam.studies.text import table

__all__ = ["fmt_t", "study_tables", "law_table", "summary_numbers", "summary_keys", "summary_for_json", "key_path",
           "round_to"]


def fmt_t(t: float) -> str:
    """A settling time as the report prints it: 3 decimals, or ``not settled``.

    Parameters
    ----------
    t : float
        The settling time [s] (not finite: not settled).

    Returns
    -------
    str
        Its text.
    """
    return "not settled" if not np.isfinite(t) else f"{t:.3f}"


def study_tables(cases: list[CaseResult], settings: ControllerSettings) -> str:
    """report.txt's tables of the study: frequencies, retained modes, controller poles, settling, decay rates.

    Parameters
    ----------
    cases : list of CaseResult
        The report's cases.
    settings : ControllerSettings
        The design settings the cases ran with.

    Returns
    -------
    str
        The tables with their titles (no trailing newline).
    """
    lines = ["Natural frequencies [Hz] (full model, 4 elements)"]
    lines.append(table(["patch on", "f1", "f2", "f3"],
                        [(f"element {c.element}", *(f"{f:.4f}" for f in c.frequencies_hz)) for c in cases]))
    lines.append(f"\nReduced models (order {settings.reduction_order:d}): retained full-model modes")
    lines.append(table(["patch on", "method", "retained modes", "dropped low modes"],
                        [(f"element {c.element}", m, str(list(c.retained[m][0])),
                          str(list(c.retained[m][1])) if c.retained[m][1] else "none")
                         for c in cases for m in METHODS]))
    lines.append(f"\nController poles (z-plane, T_s = {settings.sample_period:g} s, "
                 f"zeta_d = {settings.target_damping_ratio:g}); largest |z| of full plant + compensator")
    rows: list[tuple[str, ...]] = []
    for c in cases:
        for m in METHODS:
            p = [z for z in c.poles[m] if z.imag >= 0]
            rows.append((f"element {c.element}", m, "  ".join(f"{abs(z):.5f}∠{np.angle(z):.4f}" for z in p),
                         f"{c.max_closed_loop_pole[m]:.6f}" + ("" if c.max_closed_loop_pole[m] < 1 else " UNSTABLE")))
    lines.append(table(["patch on", "method", "regulator poles |z|∠arg", "max |z| closed loop"], rows))
    lines.append(f"\nTip displacement, 2 % settling time [s] (band 0.2 mm of the 1 cm release) and peak "
                 f"actuator voltage [V] (limit {settings.voltage_limit:g} V)")
    rows = []
    for c in cases:
        rows.append((f"element {c.element}", "open loop", fmt_t(c.open_settling), "0", f"{c.ise_open:.3e}", "1"))
        for m in METHODS:
            ratio = c.open_settling / c.closed_settling[m] if np.isfinite(c.closed_settling[m]) else float("nan")
            rows.append((f"element {c.element}", f"closed ({m})", fmt_t(c.closed_settling[m]),
                         f"{c.peak_voltage[m]:.1f}", f"{c.ise_closed[m]:.3e}",
                         f"{ratio:.1f}" if np.isfinite(ratio) else "-"))
    lines.append(table(["patch on", "loop", "settling [s]", "peak |u| [V]",
                         f"∫w² dt ({cases[0].stop_time:g} s) [m²s]", "open/closed settling"], rows))
    lines.append(f"(open-loop settling from a {OPEN_LOOP_LONG_RUN[0]:g} s run of the beam FMU at "
                 f"{OPEN_LOOP_LONG_RUN[1]:g} s steps; closed loop from the "
                 f"{cases[0].closed_loop['balanced']['time'][-1]:g} s co-simulation)")
    lines.append("(time series: " + "; ".join(
        f"element {c.element}: " + ", ".join(c.csv[k] for k in ("open_loop", "open_loop_long", *METHODS) if k in c.csv)
        for c in cases if c.csv) + ")")
    lines.append("\nFirst mode's decay rate [1/s] (−ln|z|/T_s of the full closed loop's pole at mode 1)")
    lines.append(table(["patch on", "open loop", *(f"closed ({m})" for m in METHODS)],
                        [(f"element {c.element}", f"{c.open_first_decay:.4f}",
                          *(f"{c.first_decay[m]:.4f}" for m in METHODS)) for c in cases]))
    return "\n".join(lines)


def law_table(cases: list[CaseResult]) -> str:
    """report.txt's comparison of every control law and design model, per patch position.

    Parameters
    ----------
    cases : list of CaseResult
        The report's cases, with their law rows.

    Returns
    -------
    str
        The comparison: a heading, then a table per case (no trailing newline).
    """
    lines = ["Control laws compared (each co-simulated through the FMUs: AvcController.fmu's control_law and "
             "reduction_method; the largest closed-loop pole modulus is with the full plant, unsaturated):"]
    for c in cases:
        rows: list[tuple[str | None, ...]] = []
        for r in c.laws:
            if r.result is None:
                rows.append((r.label, f"{r.max_closed_loop_pole:.6f}", "refused by the FMU: unstable", "-", "-", "-",
                             "-"))
            else:
                rows.append((r.label, f"{r.max_closed_loop_pole:.6f}", "yes" if r.max_closed_loop_pole < 1 else "NO",
                             fmt_t(r.settling), f"{r.ise:.3g}", f"{r.peak_voltage:.1f}", r.csv))
        lines.append(f"\npatch on element {c.element} (open loop: 2 % settling {fmt_t(c.open_settling)} s, "
                     f"integral w^2 {c.ise_open:.3g} m^2 s over {c.stop_time:g} s):")
        lines.append(table(["law (design model)", "max |z|", "stable", "2 % settling [s]", "integral w^2 [m^2 s]",
                            "peak |u| [V]", "time series (CSV)"], rows))
    return "\n".join(lines)




# summary.json: every key's meaning, unit and precision. Keys are paths: "element<N>" stands for element2 and
# element4, "[]" for every row of a list. Precision: "exact" (inputs, counts, names), "<n> significant digits",
# "<n> decimals". Settling times sit on the sample grid of their run (1 ms closed loop, 2 ms open loop): 3
# decimals; a pole modulus matters by its distance from 1: 6 decimals, as report.txt prints it; every other
# computed number 4 significant digits (the runs reproduce to ~1e-6 of range across BLAS builds, the model is
# no better than that).
_SIG4, _DEC3, _DEC6, _EXACT = "4 significant digits", "3 decimals", "6 decimals", "exact"
_SETTLING = ("2 % settling time of the tip displacement: from then on |w| stays within 2 % of the initial 1 cm "
             "(±0.2 mm; smartbeam.design.analysis.settling_time); null: still outside at the end of the run")
_POLE = ("largest pole modulus |z| of the full 16-state plant with this controller, discrete time, unsaturated "
         "(< 1: stable)")
_DESIGN_KEYS = {
    "sample_period": ("controller sample period T_s", "s"),
    "target_damping_ratio": ("closed-loop damping ratio of every retained mode (pole placement)", "1"),
    "observer_speed": ("observer decay rate / regulator decay rate at the same frequencies", "1"),
    "voltage_limit": ("actuator saturation V_max", "V"),
    "reduction_order": ("order of the reduced design model", "1"),
    "reduction_method": ("the design model the controller FMU runs by default (balanced | modal)", None),
    "control_law": ("the law the controller FMU runs by default", None),
    "lqg_state_weight": ("LQG: weight q of the retained modes' energy E/E0", "1"),
    "lqg_input_weight": ("LQG: weight r of (u/V_max)^2", "1"),
    "lqg_process_noise": ("LQG Kalman predictor: process noise per sample, fraction of sqrt(2 E0)", "1"),
    "lqg_sensor_noise": ("LQG Kalman predictor: sensor noise, fraction of the release's peak |V_s|", "1"),
    "ppf_damping": ("PPF: damping ratio of every filter", "1"),
    "ppf_gain_fraction": ("PPF: the rule's first gain, fraction of the static bound 1/P0 (halved until stable)", "1"),
    "ppf_washout": ("PPF: leaky-integrator corner, fraction of the lowest filter frequency", "1"),
}


def summary_keys() -> dict:
    """Path -> (meaning, unit or None, precision) of every key summary.json has.

    Returns
    -------
    dict of str to tuple
        Per key path (as :func:`key_path` gives them), its meaning, its unit (None: no unit) and its
        precision (as :func:`round_to` takes it).
    """
    E = "element<N>"
    k: dict[str, tuple[str, str | None, str]] = {
        "design_settings": ("the controller design settings of every build the report ran (inputs)", None, _EXACT)}
    k.update({f"design_settings.{n}": (m, u, _EXACT) for n, (m, u) in _DESIGN_KEYS.items()})
    k.update({
        E: ("results with the piezo patch on element N (2 or 4) of the 4-element reference beam", None, _EXACT),
        f"{E}.frequencies_hz": ("first three natural frequencies of the full FEM model", "Hz", _SIG4),
        f"{E}.stop_time_s": ("length of every closed-loop co-simulation, and of the open-loop run open_loop_ise "
                             "comes from", "s", _EXACT),
        f"{E}.open_loop_settling_s": (_SETTLING + "; without control, measured on the open_loop_settling_from_run_s "
                                      "run", "s", _DEC3),
        f"{E}.open_loop_settling_from_run_s": (
            "length of the separate open-loop run (beam FMU alone, 2 ms steps, file open_loop_long_csv) that "
            "open_loop_settling_s is measured on: the open loop hardly decays within stop_time_s", "s", _EXACT),
        f"{E}.open_loop_ise": ("∫ w² dt of the tip displacement without control over stop_time_s", "m^2 s", _SIG4),
        f"{E}.open_loop_first_mode_decay_per_s": ("decay rate ζ1 ω1 of mode 1, beam alone", "1/s", _SIG4),
        f"{E}.open_loop_csv": ("CSV file (in this folder) of the open-loop run over stop_time_s", None, _EXACT),
        f"{E}.open_loop_long_csv": ("CSV file of the open_loop_settling_from_run_s open-loop run", None, _EXACT),
    })
    for m in METHODS:
        d = f"the study's pole-placement controller designed on the {m} reduced model"
        k.update({
            f"{E}.{m}_retained_modes": (f"full-model modes (numbered from 1) the {m} reduced model keeps", None,
                                        _EXACT),
            f"{E}.{m}_closed_loop_settling_s": (_SETTLING + f"; with {d}, over stop_time_s", "s", _DEC3),
            f"{E}.{m}_peak_actuator_voltage_V": (f"largest |actuator voltage| with {d}", "V", _SIG4),
            f"{E}.{m}_max_closed_loop_pole": (_POLE + f": {d}", "1", _DEC6),
            f"{E}.{m}_first_mode_decay_per_s": (f"decay rate −ln|z|/T_s of the slowest closed-loop pole at mode 1's "
                                                f"frequency, with {d}", "1/s", _SIG4),
            f"{E}.{m}_ise": (f"∫ w² dt of the tip displacement over stop_time_s with {d}", "m^2 s", _SIG4),
            f"{E}.{m}_closed_loop_csv": (f"CSV file of the closed-loop run with {d}", None, _EXACT),
        })
    L = f"{E}.laws[]"
    k.update({
        f"{E}.laws": ("one row per control law and design model, each co-simulated through the FMUs over "
                      "stop_time_s (AvcController.fmu's control_law and reduction_method)", None, _EXACT),
        f"{L}.law": ("control law: pole_placement | lqg | ppf | pid | direct", None, _EXACT),
        f"{L}.reduction_method": ("design model: balanced | modal; null for direct (no model)", None, _EXACT),
        f"{L}.max_closed_loop_pole": (_POLE, "1", _DEC6),
        f"{L}.refused": ("true: the controller FMU refused the design as unstable with the full plant (no run; "
                         "settling_s, ise, peak_actuator_voltage_V and csv are null)", None, _EXACT),
        f"{L}.settling_s": (_SETTLING, "s", _DEC3),
        f"{L}.ise": ("∫ w² dt of the tip displacement over stop_time_s", "m^2 s", _SIG4),
        f"{L}.ppf_gain_fraction": ("PPF: the gain its rule settled on, fraction of the static bound 1/P0; null "
                                   "for the other laws", "1", "6 significant digits"),
        f"{L}.pid_gain_fraction": ("PID: the fraction of its rule's first-order gains kept (halved until stable); "
                                   "null for the other laws", "1", "6 significant digits"),
        f"{L}.peak_actuator_voltage_V": ("largest |actuator voltage| of the run", "V", _SIG4),
        f"{L}.csv": ("CSV file of the run; the pole_placement rows are the study's closed-loop runs and share "
                     "their files", None, _EXACT),
        "keys": ("this description: every key of summary.json (a path, element<N> for element2 and element4, [] "
                 "for every row of a list) with its meaning, unit and the precision its values are rounded to",
                 None, _EXACT),
    })
    return k


def summary_numbers(cases: list[CaseResult], settings: ControllerSettings) -> dict:
    """The numbers of summary.json, unrounded (:func:`summary_for_json` rounds them and adds ``keys``).

    Parameters
    ----------
    cases : list of CaseResult
        The report's cases.
    settings : ControllerSettings
        The design settings the cases ran with.

    Returns
    -------
    dict
        ``design_settings`` and, per case, ``element<N>``: its numbers by the keys :func:`summary_keys`
        describes.
    """
    summary = {"design_settings": dict(settings.__dict__)}
    for c in cases:
        csv = c.csv or {}
        summary[f"element{c.element}"] = {
            "frequencies_hz": c.frequencies_hz.tolist(),
            "open_loop_settling_s": c.open_settling,
            **{f"{m}_retained_modes": list(c.retained[m][0]) for m in METHODS},
            **{f"{m}_closed_loop_settling_s": c.closed_settling[m] for m in METHODS},
            **{f"{m}_peak_actuator_voltage_V": c.peak_voltage[m] for m in METHODS},
            **{f"{m}_max_closed_loop_pole": c.max_closed_loop_pole[m] for m in METHODS},
            "open_loop_ise": c.ise_open,
            "stop_time_s": c.stop_time,
            "open_loop_settling_from_run_s": OPEN_LOOP_LONG_RUN[0],
            "open_loop_first_mode_decay_per_s": c.open_first_decay,
            **{f"{m}_first_mode_decay_per_s": c.first_decay[m] for m in METHODS},
            **{f"{m}_ise": c.ise_closed[m] for m in METHODS},
            "open_loop_csv": csv.get("open_loop"),
            "open_loop_long_csv": csv.get("open_loop_long"),
            **{f"{m}_closed_loop_csv": csv.get(m) for m in METHODS},
            "laws": [{"law": r.law, "reduction_method": r.method, "max_closed_loop_pole": r.max_closed_loop_pole,
                      "refused": r.result is None, "settling_s": r.settling, "ise": r.ise,
                      "ppf_gain_fraction": r.gain_fraction if r.law == "ppf" else None,
                      "pid_gain_fraction": r.gain_fraction if r.law == "pid" else None,
                      "peak_actuator_voltage_V": r.peak_voltage, "csv": r.csv} for r in c.laws],
        }
    return summary


def key_path(path: tuple) -> str:
    """The ``keys`` entry of a location in summary.json: ``("element4", "laws", 3, "ise")`` ->
    ``"element<N>.laws[].ise"``.

    Parameters
    ----------
    path : tuple
        The keys (str) and list indices (int) leading to the value.

    Returns
    -------
    str
        The key of :func:`summary_keys` describing it.
    """
    out = ""
    while path and isinstance(path[-1], int):  # an item of a list of numbers: the list's key
        path = path[:-1]
    for p in path:
        if isinstance(p, int):
            out += "[]"
        else:
            out += ("." if out else "") + ("element<N>" if p.startswith("element") and p[7:].isdigit() else p)
    return out


def round_to(value, precision: str):
    """``value`` rounded to ``precision`` ("exact", "<n> significant digits", "<n> decimals"); non-finite -> None
    (JSON has no NaN or Infinity: a settling time that is not one is null).

    Parameters
    ----------
    value : object
        The value; only a float is rounded.
    precision : str
        A precision of :func:`summary_keys`.

    Returns
    -------
    object
        The rounded float (None if not finite), or ``value`` itself if it is no float.
    """
    if isinstance(value, bool) or not isinstance(value, float):
        return value
    if not math.isfinite(value):
        return None
    n, _, kind = precision.partition(" ")
    if kind == "significant digits":
        return float(f"{value:.{int(n)}g}")
    if kind == "decimals":
        return round(value, int(n)) + 0.0  # + 0.0: no -0.0
    return value


def summary_for_json(summary: dict) -> dict:
    """``summary`` with every number rounded to the precision its key states, and the ``keys`` description.

    Parameters
    ----------
    summary : dict
        :func:`summary_numbers`' numbers.

    Returns
    -------
    dict
        What summary.json holds.
    """
    keys = summary_keys()

    def walk(v, path):
        if isinstance(v, dict):
            return {k: walk(x, (*path, k)) for k, x in v.items()}
        if isinstance(v, list):
            return [walk(x, (*path, i)) for i, x in enumerate(v)]
        return round_to(v, keys[key_path(path)][2])

    out = walk(summary, ())
    out["keys"] = {k: {"meaning": m, "unit": u, "precision": p} for k, (m, u, p) in keys.items()}
    return out


def transmissibility_table(peaks: dict) -> str:
    """report.txt's table of the base excitation's resonance peaks, open and closed loop, and their reduction.

    Parameters
    ----------
    peaks : dict
        ``{element: {"open": [(f, |H|), ...], method: [...]}}`` (:func:`.plots.transmissibility_study`).

    Returns
    -------
    str
    """
    rows = []
    for element, by_loop in peaks.items():
        for k, (fo, ho) in enumerate(by_loop["open"]):
            row = [f"element {element}", str(k + 1), f"{fo:.2f}", f"{20 * np.log10(ho):.1f}"]
            for m in METHODS:
                fc, hc = by_loop[m][k]
                row += [f"{20 * np.log10(hc):.1f}", f"{20 * np.log10(ho / hc):+.1f}"]
            rows.append(tuple(row))
    heads = ["case", "mode", "f [Hz]", "open [dB]"] + [h for m in METHODS for h in (f"{m} [dB]", f"{m} reduction [dB]")]
    return ("Base excitation: transmissibility peaks, |tip displacement / base acceleration| in dB re 1 s^2, open loop "
            "and closed by pole placement on each design model (transmissibility.png, transmissibility.csv)\n"
            + table(heads, rows))
