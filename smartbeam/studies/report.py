"""The reference-case report (``smartbeam report``): the study's figures, reproduced from the FMUs.

Every time response in the report comes from the FMUs co-simulated by FMPy
(:mod:`smartbeam.cosim.master`); frequency responses come from the library's models.
"""
from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

# matplotlib (an extension-heavy import) before any FMU is loaded: see smartbeam.cosim.master.
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot  # noqa: E402,F401
import numpy as np  # noqa: E402

from smartbeam.design.analysis import integrated_squared, settling_time
from smartbeam.design.compensator import closed_loop_poles, design_compensator
from smartbeam.runtime.config import ControllerSettings, reference_config
from smartbeam.cosim.master import CoSimulation, atomic_write, write_results_csv
from smartbeam.runtime.fem import natural_frequencies
from smartbeam.design.reduction import DroppedModeWarning, reduce_model
from smartbeam.design.statespace import state_space_matrices, zoh

__all__ = ["CaseResult", "LawResult", "run_report", "ensure_fmus"]

ELEMENTS = (2, 4)
METHODS = ("balanced", "modal")
# Open loop barely decays in 10 s (first-mode damping ratio ~1e-3): its settling
# time comes from a longer run of the beam FMU alone (exact for any step size).
OPEN_LOOP_LONG_RUN = (400.0, 2e-3)
# Settling: |w| stays within this fraction of the initial tip displacement (smartbeam.design.analysis.settling_time).
SETTLING_BAND = 0.02


@dataclass
class CaseResult:
    element: int
    frequencies_hz: np.ndarray
    retained: dict  # method -> (retained modes, dropped low modes)
    poles: dict  # method -> regulator z-poles
    max_closed_loop_pole: dict  # method -> max |z| of full plant + compensator
    open_loop: np.ndarray
    closed_loop: dict  # method -> result
    open_settling: float
    closed_settling: dict
    peak_voltage: dict
    ise_open: float
    ise_closed: dict
    open_first_decay: float = float("nan")  # ζ1 ω1 [1/s] of the beam alone
    first_decay: dict = None  # method -> decay rate [1/s] of the closed loop's pole at mode 1
    stop_time: float = 10.0
    laws: list = None  # LawResult rows: every control law and design model through the FMUs
    open_loop_long: np.ndarray | None = None  # the OPEN_LOOP_LONG_RUN the open-loop settling comes from
    csv: dict = None  # run ("open_loop", "open_loop_long", method) -> the CSV file holding it (a name in out)


@dataclass
class LawResult:
    """One control law and design model on one case, co-simulated through the FMUs (or refused)."""

    law: str
    method: str | None  # None for direct feedback (no design model)
    max_closed_loop_pole: float
    result: np.ndarray | None  # None: the FMU refused the design (unstable with the full plant)
    settling: float = float("nan")
    ise: float = float("nan")
    peak_voltage: float = float("nan")
    gain_fraction: float | None = None  # PPF: the γ its rule settled on
    csv: str | None = None  # the CSV file holding the run (shared with the study's run it equals)

    @property
    def label(self) -> str:
        extra = [self.method] if self.method else []
        if self.gain_fraction is not None:
            extra.append(f"gamma {self.gain_fraction:g}")
        return self.law + (f" ({', '.join(extra)})" if extra else "")


def _first_mode_decay(cfg, comp, omega1: float) -> float:
    """Decay rate [1/s] of the slowest full closed-loop pole at mode 1's frequency (−ln|z| / T_s)."""
    T = comp.sample_period
    z = closed_loop_poles(cfg, comp)
    z = z[z.imag >= 0]
    near = np.abs(np.angle(z) - omega1 * T) <= 0.3 * omega1 * T  # the poles at mode 1's frequency
    if not near.any():
        near = np.abs(np.angle(z) - omega1 * T) == np.abs(np.angle(z) - omega1 * T).min()
    return float(-np.log(np.abs(z[near]).max()) / T)  # the slowest of them governs


def ensure_fmus(fmu_dir: Path, element: int, settings: ControllerSettings, verbose: bool = True) -> dict:
    """FMUs built for the reference beam with the patch on ``element`` and ``settings``.

    Those in ``fmu_dir`` if their build records say so, else a matching pair
    (built once) in ``fmu_dir/matched/<key>`` (:func:`~smartbeam.export.matched.matched_fmus`).
    """
    from smartbeam.export.matched import matched_fmus

    return matched_fmus(reference_config(element), settings, fmu_dir, verbose=verbose)


class _CsvFiles:
    """The report's CSV files: one per distinct result. A run bit-identical to one already written (the law
    comparison's pole_placement rows are the study's closed-loop runs) is not written again; its rows point at
    the first file."""

    def __init__(self, out: Path):
        self.out = out
        self._written: dict[bytes, str] = {}  # result bytes (dtype and values) -> file name

    def write(self, name: str, result: np.ndarray) -> str:
        key = str(result.dtype).encode() + result.tobytes()
        if key not in self._written:
            write_results_csv(self.out / name, result)
            self._written[key] = name
        return self._written[key]


def _settling(r: np.ndarray, w0: float) -> float:
    return settling_time(r["time"], r["tip_displacement"], w0, SETTLING_BAND)


def _case(element: int, fmu_dir: Path, settings: ControllerSettings, stop_time: float, out: Path,
          progress: bool, laws: bool = True, files: _CsvFiles | None = None) -> CaseResult:
    files = files or _CsvFiles(out)
    csv = {}
    cfg = reference_config(element)
    fmus = ensure_fmus(fmu_dir, element, settings, verbose=progress)
    w0 = cfg.experiment.initial_tip_displacement
    retained, poles, maxpole, closed, t_closed, peak, ise_closed = {}, {}, {}, {}, {}, {}, {}
    from smartbeam.design.reduction import full_modes

    omega, zeta = full_modes(cfg)
    decay = {}
    beam_params = {"piezo_start": cfg.patch.start, "piezo_length": cfg.patch.length}
    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as cs:
        for method in METHODS:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DroppedModeWarning)  # reported in the table instead
                red = reduce_model(cfg, settings.reduction_order, method)
            comp = design_compensator(red.A, red.B, red.C, settings)
            retained[method] = (red.retained_modes, red.dropped_low_modes)
            poles[method] = comp.regulator_poles
            maxpole[method] = float(np.abs(closed_loop_poles(cfg, comp)).max())
            decay[method] = _first_mode_decay(cfg, comp, float(omega[0]))
            r = cs.run(stop_time, settings.sample_period, beam_params, {"reduction_method": method}, progress=progress)
            closed[method] = r
            csv[method] = files.write(f"closed_loop_element{element}_{method}.csv", r)
            t_closed[method] = _settling(r, w0)
            peak[method] = float(np.abs(r["actuator_voltage"]).max())
            ise_closed[method] = integrated_squared(r["time"], r["tip_displacement"])
    laws = _laws(cfg, fmus, beam_params, settings, stop_time, files, progress) if laws else []
    with CoSimulation(fmus["SmartBeam"], controller_fmu=False) as cs:
        opened = cs.run(stop_time, settings.sample_period, beam_params, progress=progress)
        csv["open_loop"] = files.write(f"open_loop_element{element}.csv", opened)
        long_stop, long_step = OPEN_LOOP_LONG_RUN
        long = cs.run(long_stop, long_step, beam_params, progress=progress)
        csv["open_loop_long"] = files.write(f"open_loop_element{element}_long.csv", long)
    return CaseResult(element, natural_frequencies(cfg, 3), retained, poles, maxpole, opened, closed,
                      _settling(long, w0), t_closed, peak,
                      integrated_squared(opened["time"], opened["tip_displacement"]), ise_closed,
                      float(zeta[0] * omega[0]), decay, stop_time, laws, long, csv)


def _laws(cfg, fmus, beam_params, settings, stop_time, files: _CsvFiles, progress) -> list[LawResult]:
    """Every control law the controller FMU carries, with both design models, through the FMUs; a design the
    build found unstable with the full plant is asked for too, and its refusal by the FMU is recorded."""
    from smartbeam.runtime.laws import DirectFeedback
    from smartbeam.cosim.master import CosimError
    from smartbeam.export.records import read_build_info

    build = read_build_info(fmus["AvcController"])
    designs, direct_gain = build["designs"], build["start_values"]["direct_gain"]
    w0 = cfg.experiment.initial_tip_displacement
    rows = []
    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as cs:
        for law in ("pole_placement", "lqg", "ppf", "direct"):
            for method in (METHODS if law != "direct" else (None,)):
                if law == "direct":
                    radius = float(np.abs(closed_loop_poles(cfg, DirectFeedback(direct_gain, settings.sample_period,
                                                                               settings.voltage_limit))).max())
                else:
                    radius = designs[method]["laws"][law]["max_closed_loop_pole"]
                gamma = designs[method]["laws"][law].get("gain_fraction") if method else None
                params = {"control_law": law, **({"reduction_method": method} if method else {})}
                try:
                    r = cs.run(stop_time, settings.sample_period, beam_params, params, progress=progress)
                except CosimError as exc:
                    if "is refused" not in str(exc) or radius < 1:
                        raise
                    rows.append(LawResult(law, method, radius, None, gain_fraction=gamma))
                    continue
                name = f"law_{law}" + (f"_{method}" if method else "")
                csv = files.write(f"{name}_element{cfg_element(cfg)}.csv", r)
                rows.append(LawResult(law, method, radius, r, _settling(r, w0),
                                      integrated_squared(r["time"], r["tip_displacement"]),
                                      float(np.abs(r["actuator_voltage"]).max()), gamma, csv))
    return rows


def cfg_element(cfg) -> int:
    """The reference patch element of ``cfg`` (1-based)."""
    return int(round(cfg.patch.start / cfg.element_length)) + 1


def _fmt_t(t: float) -> str:
    return "not settled" if not np.isfinite(t) else f"{t:.3f}"


def _settles(t: float, stop: float) -> str:
    return f"settles in {t:.3f} s" if np.isfinite(t) else f"does not settle within {stop:g} s"


def _tables(cases: list[CaseResult], settings: ControllerSettings) -> str:
    from smartbeam.studies.text import table as _table

    lines = ["Natural frequencies [Hz] (full model, 4 elements)"]
    lines.append(_table(["patch on", "f1", "f2", "f3"],
                        [(f"element {c.element}", *(f"{f:.4f}" for f in c.frequencies_hz)) for c in cases]))
    lines.append("\nReduced models (order %d): retained full-model modes" % settings.reduction_order)
    lines.append(_table(["patch on", "method", "retained modes", "dropped low modes"],
                        [(f"element {c.element}", m, str(list(c.retained[m][0])),
                          str(list(c.retained[m][1])) if c.retained[m][1] else "none")
                         for c in cases for m in METHODS]))
    lines.append(f"\nController poles (z-plane, T_s = {settings.sample_period:g} s, "
                 f"zeta_d = {settings.target_damping_ratio:g}); largest |z| of full plant + compensator")
    rows = []
    for c in cases:
        for m in METHODS:
            p = [z for z in c.poles[m] if z.imag >= 0]
            rows.append((f"element {c.element}", m, "  ".join(f"{abs(z):.5f}∠{np.angle(z):.4f}" for z in p),
                         f"{c.max_closed_loop_pole[m]:.6f}" + ("" if c.max_closed_loop_pole[m] < 1 else " UNSTABLE")))
    lines.append(_table(["patch on", "method", "regulator poles |z|∠arg", "max |z| closed loop"], rows))
    lines.append(f"\nTip displacement, 2 % settling time [s] (band 0.2 mm of the 1 cm release) and peak "
                 f"actuator voltage [V] (limit {settings.voltage_limit:g} V)")
    rows = []
    for c in cases:
        rows.append((f"element {c.element}", "open loop", _fmt_t(c.open_settling), "0", f"{c.ise_open:.3e}", "1"))
        for m in METHODS:
            ratio = c.open_settling / c.closed_settling[m] if np.isfinite(c.closed_settling[m]) else float("nan")
            rows.append((f"element {c.element}", f"closed ({m})", _fmt_t(c.closed_settling[m]),
                         f"{c.peak_voltage[m]:.1f}", f"{c.ise_closed[m]:.3e}",
                         f"{ratio:.1f}" if np.isfinite(ratio) else "-"))
    lines.append(_table(["patch on", "loop", "settling [s]", "peak |u| [V]",
                         f"∫w² dt ({cases[0].stop_time:g} s) [m²s]", "open/closed settling"], rows))
    lines.append(f"(open-loop settling from a {OPEN_LOOP_LONG_RUN[0]:g} s run of the beam FMU at "
                 f"{OPEN_LOOP_LONG_RUN[1]:g} s steps; closed loop from the {cases[0].closed_loop['balanced']['time'][-1]:g} s "
                 "co-simulation)")
    lines.append("(time series: " + "; ".join(
        f"element {c.element}: " + ", ".join(c.csv[k] for k in ("open_loop", "open_loop_long", *METHODS) if k in c.csv)
        for c in cases if c.csv) + ")")
    lines.append(f"\nFirst mode's decay rate [1/s] (−ln|z|/T_s of the full closed loop's pole at mode 1)")
    lines.append(_table(["patch on", "open loop", *(f"closed ({m})" for m in METHODS)],
                        [(f"element {c.element}", f"{c.open_first_decay:.4f}",
                          *(f"{c.first_decay[m]:.4f}" for m in METHODS)) for c in cases]))
    return "\n".join(lines)


def _law_table(cases: list[CaseResult]) -> str:
    from smartbeam.studies.text import table

    lines = ["Control laws compared (each co-simulated through the FMUs: AvcController.fmu's control_law and "
             "reduction_method; the largest closed-loop pole modulus is with the full plant, unsaturated):"]
    for c in cases:
        rows = []
        for r in c.laws:
            if r.result is None:
                rows.append((r.label, f"{r.max_closed_loop_pole:.6f}", "refused by the FMU: unstable", "-", "-", "-",
                             "-"))
            else:
                rows.append((r.label, f"{r.max_closed_loop_pole:.6f}", "yes" if r.max_closed_loop_pole < 1 else "NO",
                             _fmt_t(r.settling), f"{r.ise:.3g}", f"{r.peak_voltage:.1f}", r.csv))
        lines.append(f"\npatch on element {c.element} (open loop: 2 % settling {_fmt_t(c.open_settling)} s, "
                     f"integral w^2 {c.ise_open:.3g} m^2 s over {c.stop_time:g} s):")
        lines.append(table(["law (design model)", "max |z|", "stable", "2 % settling [s]", "integral w^2 [m^2 s]",
                            "peak |u| [V]", "time series (CSV)"], rows))
    return "\n".join(lines)


def _law_conclusion(cases: list[CaseResult]) -> str:
    out = []
    for c in cases:
        ran = [r for r in c.laws if r.result is not None]
        settled = [r for r in ran if np.isfinite(r.settling)]
        refused = [r.label for r in c.laws if r.result is None]
        worse = [r.label for r in ran if r.ise >= c.ise_open]
        text = f"Element {c.element}: "
        if settled:
            best = min(settled, key=lambda r: r.settling)
            text += (f"{best.label} settles fastest ({best.settling:.2f} s, "
                     f"{c.open_settling / best.settling:.0f}x faster than open loop)")
        else:
            text += f"no law settles within {c.stop_time:g} s"
        if refused:
            text += f"; refused as unstable with the full plant: {', '.join(refused)}"
        if worse:
            text += f"; no better than open loop by integral w^2: {', '.join(worse)}"
        out.append(text + ".")
    return "\n".join(out)


def _conclusion(cases: list[CaseResult]) -> str:
    by = {c.element: c for c in cases}
    e2, e4 = by.get(2), by.get(4)
    if e2 is None or e4 is None:
        return ""
    stop = e2.stop_time
    t2, t4 = e2.closed_settling["balanced"], e4.closed_settling["balanced"]
    better = (np.isfinite(t2) and not np.isfinite(t4)) or (np.isfinite(t2) and np.isfinite(t4) and t2 < t4)
    lines = []
    if not np.isfinite(t2) and not np.isfinite(t4):
        i2, i4 = e2.ise_closed["balanced"], e4.ise_closed["balanced"]
        lines.append(f"With the study's (balanced) design neither patch position settles within {stop:g} s; by "
                     f"∫w² dt the patch on element {2 if i2 < i4 else 4} does better ({i2:.3e} against {i4:.3e} "
                     "m²s for elements 2 and 4).")
    elif better:
        lines.append(f"With the study's (balanced) design the patch on element 2 suppresses vibration better than on "
                     f"element 4: element 2 {_settles(t2, stop)}, element 4 {_settles(t4, stop)}.")
    else:
        lines.append(f"Our physics does NOT confirm the study here: with the balanced design element 2 "
                     f"{_settles(t2, stop)}, element 4 {_settles(t4, stop)}.")
    lines.append(f"With modal designs element 2 {_settles(e2.closed_settling['modal'], stop)}, element 4 "
                 f"{_settles(e4.closed_settling['modal'], stop)}; by ∫w² dt over {stop:g} s they are "
                 f"{e2.ise_closed['modal']:.3e} and {e4.ise_closed['modal']:.3e} m²s.")
    for c in (e2, e4):
        dropped = c.retained["balanced"][1]
        if not dropped:
            continue
        worse = c.ise_closed["balanced"] > c.ise_open
        lines.append(
            f"For element {c.element}, balanced truncation keeps modes {list(c.retained['balanced'][0])} and drops "
            f"lower mode(s) {list(dropped)}"
            + (", among them mode 1, which dominates the tip displacement" if 1 in dropped else "")
            + "; the first mode's decay rate goes from "
            f"{c.open_first_decay:.4f} 1/s open loop to {c.first_decay['balanced']:.4f} 1/s, and ∫w² dt is "
            f"{c.ise_closed['balanced']:.3e} m²s against {c.ise_open:.3e} m²s open loop: "
            + ("the balanced design is WORSE THAN NO CONTROL." if worse else
               "the balanced design does less than it should.")
            + f" The modal design, which keeps modes {list(c.retained['modal'][0])}, gives "
            f"{c.ise_closed['modal']:.3e} m²s and a first-mode decay rate of {c.first_decay['modal']:.4f} 1/s.")
    return " ".join(lines)


# Okabe & Ito's colour-blind-safe palette (Color Universal Design, 2008); one colour per role in every figure.
_BLACK, _ORANGE, _SKY, _GREEN, _YELLOW, _BLUE, _VERMILLION, _PURPLE = (
    "#000000", "#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00", "#CC79A7")
_OPEN = "#8c8c8c"  # the uncontrolled beam: neutral grey
_METHOD_STYLE = {"balanced": dict(color=_BLUE, ls="-"), "modal": dict(color=_VERMILLION, ls=(0, (4, 1.5)))}
_BODE_STYLE = {"balanced": dict(color=_BLUE, ls="--"), "modal": dict(color=_VERMILLION, ls=(0, (1, 1.5)))}
_BAND_COLOUR = _YELLOW
_RC = {"axes.prop_cycle": matplotlib.cycler(color=[_BLUE, _VERMILLION, _GREEN, _ORANGE, _PURPLE, _SKY, _BLACK]),
       "axes.grid": True, "grid.alpha": 0.3, "axes.titlesize": 9, "axes.labelsize": 9, "xtick.labelsize": 8,
       "ytick.labelsize": 8, "legend.fontsize": 8, "figure.titlesize": 11}
_ZOOM = 5  # the zoomed panels show ±_ZOOM times the 2 % band


def _band(ax, w0_mm: float) -> None:
    """The ±2 % settling band of the initial tip displacement (w0_mm, in mm) behind the curves."""
    b = SETTLING_BAND * w0_mm
    ax.axhspan(-b, b, color=_BAND_COLOUR, alpha=0.55, lw=0, zorder=0.5)
    for y in (-b, b):
        ax.axhline(y, color="#a08c00", lw=0.5, zorder=0.6)


def _mark_settling(ax, t: float, colour, ls=":") -> None:
    """The settling instant: a vertical line and a triangle at the top of the axes (nothing if not settled)."""
    if not np.isfinite(t):
        return
    ax.axvline(t, color=colour, lw=1.1, ls=ls, zorder=3)
    ax.plot([t], [1.0], marker="v", ms=6, color=colour, clip_on=False, transform=ax.get_xaxis_transform(),
            zorder=4)


def _band_handles(settled_colour=_BLACK):
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    return [Patch(facecolor=_BAND_COLOUR, alpha=0.55, edgecolor="#a08c00", lw=0.5,
                  label=f"±{100 * SETTLING_BAND:g} % band of the initial 1 cm (±{10 * SETTLING_BAND:g} mm)"),
            Line2D([], [], color=settled_colour, ls=":", marker="v", ms=6, lw=1.1,
                   label="settling instant: inside the band from then on")]


def _t_text(t: float, stop: float) -> str:
    return f"settles at {t:.3f} s" if np.isfinite(t) else f"not settled in {stop:g} s"


def _time_rows(fig, rows, w0_mm: float, stop: float, title: str):
    """One row per run: the tip displacement at full scale (left) and zoomed to ±_ZOOM bands (right), with the
    2 % band and the settling instant. rows: (label, result, settling time, style[, note after the time])."""
    axes = fig.subplots(len(rows), 2, sharex="row", squeeze=False, gridspec_kw={"width_ratios": (1, 1)})
    for (label, r, t_s, style, *note), (ax_full, ax_zoom) in zip(rows, axes):
        for ax in (ax_full, ax_zoom):
            _band(ax, w0_mm)
            ax.plot(r["time"], 1e3 * r["tip_displacement"], lw=0.7, zorder=2, **style)
            _mark_settling(ax, t_s, style.get("color", _BLACK))
            ax.set_xlim(r["time"][0], r["time"][-1])
        ax_full.set_ylim(-1.08 * w0_mm, 1.08 * w0_mm)
        ax_zoom.set_ylim(-_ZOOM * SETTLING_BAND * w0_mm, _ZOOM * SETTLING_BAND * w0_mm)
        ax_full.set_ylabel("tip displacement [mm]")
        ax_full.set_title(f"{label}: {_t_text(t_s, r['time'][-1])}" + "".join(note), loc="left")
        ax_zoom.set_title(f"zoom to ±{_ZOOM * SETTLING_BAND * w0_mm:g} mm", loc="left")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title)
    fig.legend(handles=_band_handles(), loc="outside lower center", ncol=2, frameon=False)
    return axes


def _plots(cases: list[CaseResult], settings: ControllerSettings, out: Path) -> list[Path]:
    with matplotlib.rc_context(_RC):
        return _plots_styled(cases, settings, out)


def _plots_styled(cases: list[CaseResult], settings: ControllerSettings, out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    files = []
    T = settings.sample_period
    c2 = cases[0]
    cfg = reference_config(c2.element)
    w0_mm = 1e3 * cfg.experiment.initial_tip_displacement
    m = state_space_matrices(cfg)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DroppedModeWarning)
        red = {meth: reduce_model(cfg, settings.reduction_order, meth) for meth in METHODS}
    f = np.logspace(0, np.log10(0.5 / T), 800)
    s = 2j * np.pi * f

    def freqresp(A, B, C, s):
        n = A.shape[0]
        return np.array([(C @ np.linalg.solve(si * np.eye(n) - A, B)).item() for si in s])

    def db(H):
        return 20 * np.log10(np.abs(H))

    G = freqresp(m.A, m.B[:, :1], m.C[:1], s)
    Gb = freqresp(red["balanced"].A, red["balanced"].B, red["balanced"].C, s)

    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True, layout="constrained")
    for H, lab, style in ((G, f"full model ({m.n_states} states)", dict(color=_BLACK, lw=2.2)),
                          (Gb, f"balanced reduced model ({red['balanced'].order} states, modes "
                               f"{list(red['balanced'].retained_modes)})",
                           dict(lw=1.4, **_BODE_STYLE["balanced"]))):
        ax[0].semilogx(f, db(H), label=lab, **style)
        ax[1].semilogx(f, np.degrees(np.unwrap(np.angle(H))), **style)
    ax[0].set_ylabel("|V_s / V_a| [dB]")
    ax[1].set_ylabel("phase [deg]")
    ax[1].set_xlabel("frequency [Hz]")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    fig.suptitle(f"Actuator → sensor, patch on element {c2.element}: full vs balanced-reduced model")
    fig.legend(loc="outside lower center", ncol=2, frameon=False)
    files.append(_save(fig, out / "bode_full_vs_reduced.png"))

    # Full, reduced and closed-loop (input disturbance at the actuator → sensor), in discrete time.
    red_b = red["balanced"]
    comp = design_compensator(red_b.A, red_b.B, red_b.C, settings)
    Phi, Gam = zoh(m.A, m.B[:, :1], T)
    Cs = m.C[:1]
    Acl = np.block([[Phi, -Gam @ comp.K], [comp.L @ Cs, comp.Phi - comp.Gamma @ comp.K - comp.L @ comp.C]])
    Bcl = np.vstack([Gam, comp.Gamma])
    Ccl = np.hstack([Cs, np.zeros((1, comp.Phi.shape[0]))])
    z = np.exp(s * T)
    Gcl = freqresp(Acl, Bcl, Ccl, z)
    fig, ax = plt.subplots(figsize=(8, 4.8), layout="constrained")
    ax.semilogx(f, db(G), color=_BLACK, lw=2.2, label="full model")
    ax.semilogx(f, db(Gb), lw=1.4, label="balanced reduced model", **_BODE_STYLE["balanced"])
    ax.semilogx(f, db(Gcl), color=_GREEN, lw=1.4, label="closed loop (full plant + compensator)")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("|V_s / V_a| [dB]")
    ax.set_title(f"Patch on element {c2.element}: open and closed loop (input at the actuator)", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    fig.legend(loc="outside lower center", ncol=3, frameon=False)
    files.append(_save(fig, out / "bode_full_reduced_closed.png"))

    # The open loop over the long run its settling time comes from.
    fig = plt.figure(figsize=(10, 2.6 * len(cases) + 0.8), layout="constrained")
    rows = [(f"patch on element {c.element}, uncontrolled ({OPEN_LOOP_LONG_RUN[0]:g} s run)",
             c.open_loop_long if c.open_loop_long is not None else c.open_loop, c.open_settling,
             dict(color=_OPEN)) for c in cases]
    _time_rows(fig, rows, w0_mm, cases[0].stop_time, "Free response from 1 cm tip displacement")
    files.append(_save(fig, out / "free_response.png"))

    for c in cases:
        rows = [("uncontrolled", c.open_loop, float("inf") if c.open_settling > c.stop_time else c.open_settling,
                 dict(color=_OPEN), f" (at {_fmt_t(c.open_settling)} s: free_response.png)")]
        rows += [(f"controlled, {meth} design (modes {list(c.retained[meth][0])})", c.closed_loop[meth],
                  c.closed_settling[meth], dict(color=_METHOD_STYLE[meth]["color"])) for meth in METHODS]
        fig = plt.figure(figsize=(10, 2.3 * len(rows) + 0.8), layout="constrained")
        _time_rows(fig, rows, w0_mm, c.stop_time, f"Controlled vs uncontrolled tip response, patch on element {c.element}")
        files.append(_save(fig, out / f"controlled_vs_uncontrolled_element{c.element}.png"))

    # Element 4: the full model against both reduced models, where the dropped first mode shows
    c4 = next((c for c in cases if c.element == 4), None)
    if c4 is not None:
        cfg4 = reference_config(4)
        m4 = state_space_matrices(cfg4)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DroppedModeWarning)
            red4 = {meth: reduce_model(cfg4, settings.reduction_order, meth) for meth in METHODS}
        fig, ax = plt.subplots(figsize=(8, 4.8), layout="constrained")
        ax.semilogx(f, db(freqresp(m4.A, m4.B[:, :1], m4.C[:1], s)), "-", lw=2.2, color=_BLACK,
                    label=f"full model ({m4.n_states} states)")
        for meth in METHODS:
            r = red4[meth]
            ax.semilogx(f, db(freqresp(r.A, r.B, r.C, s)), lw=1.6, label=f"{meth} reduced (modes {list(r.retained_modes)})",
                        **_BODE_STYLE[meth])
        f1 = c4.frequencies_hz[0]
        ax.axvline(f1, color=_BLACK, lw=0.6, ls="-.")
        ax.annotate(f"mode 1, {f1:.2f} Hz", (f1, 0), xycoords=("data", "axes fraction"), xytext=(4, 6),
                    textcoords="offset points", fontsize=8)
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("|V_s / V_a| [dB]")
        drop = red4["balanced"].dropped_low_modes
        ax.set_title("Actuator → sensor, patch on element 4: "
                     + (f"balanced truncation drops mode(s) {list(drop)}" if drop else "full and reduced models"),
                     fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        fig.legend(loc="outside lower center", ncol=3, frameon=False)
        files.append(_save(fig, out / "bode_element4.png"))

    # One panel per patch and design: no trace hides another.
    from matplotlib.lines import Line2D

    vmax = settings.voltage_limit
    fig, axes = plt.subplots(len(cases), len(METHODS), figsize=(10, 2.6 * len(cases) + 0.8), sharex=True,
                             sharey=True, squeeze=False, layout="constrained")
    for row, c in zip(axes, cases):
        for ax, meth in zip(row, METHODS):
            r = c.closed_loop[meth]
            col = _METHOD_STYLE[meth]["color"]
            for y in (vmax, -vmax):
                ax.axhline(y, color=_BLACK, ls="--", lw=0.7)
            ax.plot(r["time"], r["actuator_voltage"], lw=0.7, color=col)
            _mark_settling(ax, c.closed_settling[meth], col)
            ax.set_xlim(r["time"][0], r["time"][-1])
            ax.set_ylim(-1.12 * vmax, 1.12 * vmax)
            ax.set_title(f"element {c.element}, {meth} design: peak |u| {c.peak_voltage[meth]:.1f} V, tip "
                         + _t_text(c.closed_settling[meth], c.stop_time), loc="left")
        row[0].set_ylabel("actuator voltage [V]")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"Actuator voltage of the study's controller (limit ±{vmax:g} V)")
    fig.legend(handles=[Line2D([], [], color=_BLACK, ls="--", lw=0.7, label=f"saturation ±{vmax:g} V"),
                        Line2D([], [], color=_BLACK, ls=":", marker="v", ms=6, lw=1.1,
                               label="tip displacement's 2 % settling instant")],
               loc="outside lower center", ncol=2, frameon=False)
    files.append(_save(fig, out / "actuator_voltage.png"))
    return files


_LAWS = ("pole_placement", "lqg", "ppf", "direct")
_LAW_TITLES = {"pole_placement": "pole placement + observer", "lqg": "LQG", "ppf": "PPF",
               "direct": "direct feedback"}


def _law_plot(cases: list[CaseResult], out: Path) -> Path:
    """laws.png: the tip displacement under every law that ran: one column per law family, per patch position
    a full-scale row and a row zoomed to the 2 % band; balanced and modal design models in distinct styles."""
    with matplotlib.rc_context(_RC):
        return _law_plot_styled(cases, out)


def _law_plot_styled(cases: list[CaseResult], out: Path) -> Path:
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    w0_mm = 1e3 * reference_config(cases[0].element).experiment.initial_tip_displacement
    zoom = _ZOOM * SETTLING_BAND * w0_mm
    fig, axes = plt.subplots(2 * len(cases), len(_LAWS), figsize=(13, 3.1 * len(cases) + 1.3), sharex=True,
                             squeeze=False, layout="constrained",
                             gridspec_kw={"height_ratios": [1, 0.75] * len(cases)})
    for i, c in enumerate(cases):
        for j, law in enumerate(_LAWS):
            ax_full, ax_zoom = axes[2 * i, j], axes[2 * i + 1, j]
            notes = []
            _band(ax_full, w0_mm)
            _band(ax_zoom, w0_mm)
            ax_full.plot(c.open_loop["time"], 1e3 * c.open_loop["tip_displacement"], color=_OPEN, lw=0.5, alpha=0.6,
                         zorder=1)  # not in the zoom, where it would be a grey wall
            for r in (r for r in c.laws if r.law == law):
                style = _METHOD_STYLE[r.method] if r.method else dict(color=_PURPLE, ls="-")
                who = r.method or "no design model"
                if r.gain_fraction is not None:
                    who += f", γ {r.gain_fraction:g}"
                if r.result is None:
                    notes.append(f"{who}: refused (unstable)")
                    continue
                notes.append(f"{who}: " + (f"{r.settling:.3f} s" if np.isfinite(r.settling) else "not settled"))
                for ax in (ax_full, ax_zoom):
                    ax.plot(r.result["time"], 1e3 * r.result["tip_displacement"], lw=0.8, zorder=2, **style)
                    _mark_settling(ax, r.settling, style["color"], ls=style["ls"] if r.method == "modal" else ":")
            ax_full.set_ylim(-1.08 * w0_mm, 1.08 * w0_mm)
            ax_zoom.set_ylim(-zoom, zoom)
            ax_full.set_xlim(c.open_loop["time"][0], c.open_loop["time"][-1])
            ax_full.set_title(f"element {c.element} · {_LAW_TITLES[law]}\n" + "\n".join(notes), loc="left",
                              fontsize=8)
            if j == 0:
                ax_full.set_ylabel("tip [mm]")
                ax_zoom.set_ylabel("zoom [mm]")
            else:
                ax_full.tick_params(labelleft=False)
                ax_zoom.tick_params(labelleft=False)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    handles = [Line2D([], [], color=_OPEN, lw=0.8, label="open loop (full-scale rows only)"),
               Line2D([], [], lw=1.2, label="balanced design model", **_METHOD_STYLE["balanced"]),
               Line2D([], [], lw=1.2, label="modal design model", **_METHOD_STYLE["modal"]),
               Line2D([], [], color=_PURPLE, lw=1.2, label="direct (no model)"),
               *_band_handles()]
    fig.suptitle("Tip displacement under every control law (2 % settling time per design model in each title)")
    fig.legend(handles=handles, loc="outside lower center", ncol=3, frameon=False)
    return _save(fig, out / "laws.png")


def _save(fig, path: Path) -> Path:
    """Write the figure atomically (a temporary file, then os.replace) and close it."""
    import matplotlib.pyplot as plt

    if fig.get_layout_engine() is None:
        fig.tight_layout()
    try:
        with atomic_write(path, "wb") as f:
            fig.savefig(f, format="png", dpi=110)
    finally:
        plt.close(fig)
    return path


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


def _summary_keys() -> dict:
    """Path -> (meaning, unit or None, precision) of every key summary.json has."""
    E = "element<N>"
    k = {"design_settings": ("the controller design settings of every build the report ran (inputs)", None, _EXACT)}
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
        f"{L}.law": ("control law: pole_placement | lqg | ppf | direct", None, _EXACT),
        f"{L}.reduction_method": ("design model: balanced | modal; null for direct (no model)", None, _EXACT),
        f"{L}.max_closed_loop_pole": (_POLE, "1", _DEC6),
        f"{L}.refused": ("true: the controller FMU refused the design as unstable with the full plant (no run; "
                         "settling_s, ise, peak_actuator_voltage_V and csv are null)", None, _EXACT),
        f"{L}.settling_s": (_SETTLING, "s", _DEC3),
        f"{L}.ise": ("∫ w² dt of the tip displacement over stop_time_s", "m^2 s", _SIG4),
        f"{L}.ppf_gain_fraction": ("PPF: the gain its rule settled on, fraction of the static bound 1/P0; null "
                                   "for the other laws", "1", "6 significant digits"),
        f"{L}.peak_actuator_voltage_V": ("largest |actuator voltage| of the run", "V", _SIG4),
        f"{L}.csv": ("CSV file of the run; the pole_placement rows are the study's closed-loop runs and share "
                     "their files", None, _EXACT),
        "keys": ("this description: every key of summary.json (a path, element<N> for element2 and element4, [] "
                 "for every row of a list) with its meaning, unit and the precision its values are rounded to",
                 None, _EXACT),
    })
    return k


def _summary(cases: list[CaseResult], settings: ControllerSettings) -> dict:
    """The numbers of summary.json, unrounded (:func:`summary_for_json` rounds them and adds ``keys``)."""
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
                      "ppf_gain_fraction": r.gain_fraction,
                      "peak_actuator_voltage_V": r.peak_voltage, "csv": r.csv} for r in c.laws],
        }
    return summary


def key_path(path: tuple) -> str:
    """The ``keys`` entry of a location in summary.json: ``("element4", "laws", 3, "ise")`` ->
    ``"element<N>.laws[].ise"``."""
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
    (JSON has no NaN or Infinity: a settling time that is not one is null)."""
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
    """``summary`` with every number rounded to the precision its key states, and the ``keys`` description."""
    keys = _summary_keys()

    def walk(v, path):
        if isinstance(v, dict):
            return {k: walk(x, (*path, k)) for k, x in v.items()}
        if isinstance(v, list):
            return [walk(x, (*path, i)) for i, x in enumerate(v)]
        return round_to(v, keys[key_path(path)][2])

    out = walk(summary, ())
    out["keys"] = {k: {"meaning": m, "unit": u, "precision": p} for k, (m, u, p) in keys.items()}
    return out


def run_report(out_dir: str | Path = "results", fmu_dir: str | Path = "build/fmus", stop_time: float = 10.0,
               settings: ControllerSettings | None = None, progress: bool = True, laws: bool = True) -> dict:
    """Produce the reference-case report into ``out_dir``; return its text, figures, summary and cases.

    ``summary`` holds the numbers unrounded; ``summary.json`` rounds them to the precision its ``keys``
    description states (:func:`summary_for_json`). Every file is written atomically.

    ``laws``: also compare every control law (:func:`_laws`); without it, the study's figures only.

    FMUs: those in ``fmu_dir`` where their build records fit the case, else pairs built to fit
    below it (:func:`ensure_fmus`).
    """
    settings = settings or ControllerSettings()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fmu_dir = Path(fmu_dir)
    cases = []
    files = _CsvFiles(out)
    for element in ELEMENTS:
        if progress:
            print(f"patch on element {element}: co-simulating open and closed loop ...", flush=True)
        cases.append(_case(element, fmu_dir, settings, stop_time, out, progress, laws, files))
    tables = _tables(cases, settings)
    conclusion = _conclusion(cases)
    figures = _plots(cases, settings, out)
    text = tables + "\n\n" + conclusion + "\n"
    if laws:
        figures.append(_law_plot(cases, out))
        text += "\n" + _law_table(cases) + "\n\n" + _law_conclusion(cases) + "\n"
    with atomic_write(out / "report.txt", "w", encoding="utf-8") as f:
        f.write(text)
    summary = _summary(cases, settings)
    with atomic_write(out / "summary.json", "w", encoding="utf-8") as f:
        f.write(json.dumps(summary_for_json(summary), indent=2, allow_nan=False, ensure_ascii=False) + "\n")
    return {"text": text, "figures": figures, "summary": summary, "cases": cases, "out": out}
