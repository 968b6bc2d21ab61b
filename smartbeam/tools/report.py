"""The reference-case report (``smartbeam report``): the study's figures, reproduced from the FMUs.

Every time response in the report comes from the FMUs co-simulated by FMPy
(:mod:`smartbeam.tools.cosim`); frequency responses come from the library's models.
"""
from __future__ import annotations

import json
import warnings
from dataclasses import dataclass
from pathlib import Path

# matplotlib (an extension-heavy import) before any FMU is loaded: see smartbeam.tools.cosim.
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot  # noqa: E402,F401
import numpy as np  # noqa: E402

from ..design.analysis import integrated_squared, settling_time
from ..design.compensator import closed_loop_poles, design_compensator
from ..runtime.config import ControllerSettings, reference_config
from .cosim import CoSimulation, write_csv
from ..runtime.fem import natural_frequencies
from ..design.reduction import DroppedModeWarning, reduce_model
from ..design.statespace import state_space_matrices, zoh

__all__ = ["CaseResult", "LawResult", "run_report", "ensure_fmus"]

ELEMENTS = (2, 4)
METHODS = ("balanced", "modal")
# Open loop barely decays in 10 s (first-mode damping ratio ~1e-3): its settling
# time comes from a longer run of the beam FMU alone (exact for any step size).
OPEN_LOOP_LONG_RUN = (400.0, 2e-3)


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
    (built once) in ``fmu_dir/matched/<key>`` (:func:`~smartbeam.tools.matched.matched_fmus`).
    """
    from .matched import matched_fmus

    return matched_fmus(reference_config(element), settings, fmu_dir, verbose=verbose)


def _case(element: int, fmu_dir: Path, settings: ControllerSettings, stop_time: float, out: Path,
          progress: bool, laws: bool = True) -> CaseResult:
    cfg = reference_config(element)
    fmus = ensure_fmus(fmu_dir, element, settings, verbose=progress)
    w0 = cfg.experiment.initial_tip_displacement
    retained, poles, maxpole, closed, t_closed, peak, ise_closed = {}, {}, {}, {}, {}, {}, {}
    from ..design.reduction import full_modes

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
            write_csv(str(out / f"closed_loop_element{element}_{method}.csv"), r)
            t_closed[method] = settling_time(r["time"], r["tip_displacement"], w0)
            peak[method] = float(np.abs(r["actuator_voltage"]).max())
            ise_closed[method] = integrated_squared(r["time"], r["tip_displacement"])
    laws = _laws(cfg, fmus, beam_params, settings, stop_time, out, progress) if laws else []
    with CoSimulation(fmus["SmartBeam"], controller_fmu=False) as cs:
        opened = cs.run(stop_time, settings.sample_period, beam_params, progress=progress)
        write_csv(str(out / f"open_loop_element{element}.csv"), opened)
        long_stop, long_step = OPEN_LOOP_LONG_RUN
        long = cs.run(long_stop, long_step, beam_params, progress=progress)
        write_csv(str(out / f"open_loop_element{element}_long.csv"), long)
    return CaseResult(element, natural_frequencies(cfg, 3), retained, poles, maxpole, opened, closed,
                      settling_time(long["time"], long["tip_displacement"], w0), t_closed, peak,
                      integrated_squared(opened["time"], opened["tip_displacement"]), ise_closed,
                      float(zeta[0] * omega[0]), decay, stop_time, laws)


def _laws(cfg, fmus, beam_params, settings, stop_time, out, progress) -> list[LawResult]:
    """Every control law the controller FMU carries, with both design models, through the FMUs; a design the
    build found unstable with the full plant is asked for too, and its refusal by the FMU is recorded."""
    from ..runtime.laws import DirectFeedback
    from .cosim import CosimError
    from .fmufiles import read_build_info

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
                write_csv(str(out / f"{name}_element{cfg_element(cfg)}.csv"), r)
                rows.append(LawResult(law, method, radius, r, settling_time(r["time"], r["tip_displacement"], w0),
                                      integrated_squared(r["time"], r["tip_displacement"]),
                                      float(np.abs(r["actuator_voltage"]).max()), gamma))
    return rows


def cfg_element(cfg) -> int:
    """The reference patch element of ``cfg`` (1-based)."""
    return int(round(cfg.patch.start / cfg.element_length)) + 1


def _fmt_t(t: float) -> str:
    return "not settled" if not np.isfinite(t) else f"{t:.3f}"


def _settles(t: float, stop: float) -> str:
    return f"settles in {t:.3f} s" if np.isfinite(t) else f"does not settle within {stop:g} s"


def _tables(cases: list[CaseResult], settings: ControllerSettings) -> str:
    from .text import table as _table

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
    lines.append(f"\nFirst mode's decay rate [1/s] (−ln|z|/T_s of the full closed loop's pole at mode 1)")
    lines.append(_table(["patch on", "open loop", *(f"closed ({m})" for m in METHODS)],
                        [(f"element {c.element}", f"{c.open_first_decay:.4f}",
                          *(f"{c.first_decay[m]:.4f}" for m in METHODS)) for c in cases]))
    return "\n".join(lines)


def _law_table(cases: list[CaseResult]) -> str:
    from .text import table

    lines = ["Control laws compared (each co-simulated through the FMUs: AvcController.fmu's control_law and "
             "reduction_method; the largest closed-loop pole modulus is with the full plant, unsaturated):"]
    for c in cases:
        rows = []
        for r in c.laws:
            if r.result is None:
                rows.append((r.label, f"{r.max_closed_loop_pole:.6f}", "refused by the FMU: unstable", "-", "-", "-"))
            else:
                rows.append((r.label, f"{r.max_closed_loop_pole:.6f}", "yes" if r.max_closed_loop_pole < 1 else "NO",
                             _fmt_t(r.settling), f"{r.ise:.3g}", f"{r.peak_voltage:.1f}"))
        lines.append(f"\npatch on element {c.element} (open loop: 2 % settling {_fmt_t(c.open_settling)} s, "
                     f"integral w^2 {c.ise_open:.3g} m^2 s over {c.stop_time:g} s):")
        lines.append(table(["law (design model)", "max |z|", "stable", "2 % settling [s]", "integral w^2 [m^2 s]",
                            "peak |u| [V]"], rows))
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


def _plots(cases: list[CaseResult], settings: ControllerSettings, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    T = settings.sample_period
    c2 = cases[0]
    cfg = reference_config(c2.element)
    m = state_space_matrices(cfg)
    red = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DroppedModeWarning)
        red = {meth: reduce_model(cfg, settings.reduction_order, meth) for meth in METHODS}
    f = np.logspace(0, np.log10(0.5 / T), 800)
    s = 2j * np.pi * f

    def freqresp(A, B, C, s):
        n = A.shape[0]
        return np.array([(C @ np.linalg.solve(si * np.eye(n) - A, B)).item() for si in s])

    G = freqresp(m.A, m.B[:, :1], m.C[:1], s)
    Gb = freqresp(red["balanced"].A, red["balanced"].B, red["balanced"].C, s)

    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for H, lab, st, lw in ((G, f"full model ({m.n_states} states)", "-", 2.4),
                           (Gb, f"balanced reduced ({red['balanced'].order} states)", "--", 1.4)):
        ax[0].semilogx(f, 20 * np.log10(np.abs(H)), st, lw=lw, label=lab)
        ax[1].semilogx(f, np.degrees(np.unwrap(np.angle(H))), st, lw=lw, label=lab)
    ax[0].set_ylabel("|V_s / V_a| [dB]")
    ax[1].set_ylabel("phase [deg]")
    ax[1].set_xlabel("frequency [Hz]")
    ax[0].set_title(f"Actuator → sensor, patch on element {c2.element}: full vs balanced-reduced model")
    ax[0].legend()
    ax[0].grid(True, which="both", alpha=0.3)
    ax[1].grid(True, which="both", alpha=0.3)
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
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.semilogx(f, 20 * np.log10(np.abs(G)), lw=2.4, label="full model")
    ax.semilogx(f, 20 * np.log10(np.abs(Gb)), "--", lw=1.4, label="balanced reduced model")
    ax.semilogx(f, 20 * np.log10(np.abs(Gcl)), label="closed loop (full plant + compensator)")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("|V_s / V_a| [dB]")
    ax.set_title(f"Patch on element {c2.element}: open and closed loop (input at the actuator)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    files.append(_save(fig, out / "bode_full_reduced_closed.png"))

    fig, axes = plt.subplots(len(cases), 1, figsize=(8, 3 * len(cases)), sharex=True, squeeze=False)
    for ax, c in zip(axes[:, 0], cases):
        ax.plot(c.open_loop["time"], 1e3 * c.open_loop["tip_displacement"], lw=0.8)
        ax.set_ylabel("tip displacement [mm]")
        ax.set_title(f"Free response from 1 cm tip displacement, patch on element {c.element}")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    files.append(_save(fig, out / "free_response.png"))

    for c in cases:
        # one panel per curve, on shared axes: no curve hides under another
        runs = [("uncontrolled", c.open_loop, "0.4")] + [
            (f"controlled, {meth} design (modes {list(c.retained[meth][0])})", c.closed_loop[meth], col)
            for meth, col in zip(METHODS, ("C0", "C3"))]
        fig, axes = plt.subplots(len(runs), 1, figsize=(8, 2.4 * len(runs)), sharex=True, sharey=True)
        for ax, (label, r, col) in zip(axes, runs):
            ax.plot(r["time"], 1e3 * r["tip_displacement"], lw=0.8, color=col, label=label)
            ax.set_ylabel("tip [mm]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, loc="upper right")
        axes[0].set_title(f"Controlled vs uncontrolled tip response, patch on element {c.element}")
        axes[-1].set_xlabel("time [s]")
        files.append(_save(fig, out / f"controlled_vs_uncontrolled_element{c.element}.png"))

    # Element 4: the full model against both reduced models, where the dropped first mode shows
    c4 = next((c for c in cases if c.element == 4), None)
    if c4 is not None:
        cfg4 = reference_config(4)
        m4 = state_space_matrices(cfg4)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DroppedModeWarning)
            red4 = {meth: reduce_model(cfg4, settings.reduction_order, meth) for meth in METHODS}
        fig, ax = plt.subplots(figsize=(8, 4.5))
        ax.semilogx(f, 20 * np.log10(np.abs(freqresp(m4.A, m4.B[:, :1], m4.C[:1], s))), "-", lw=2.2, color="0.3",
                    label=f"full model ({m4.n_states} states)")
        for meth, st, col in (("balanced", "--", "C0"), ("modal", ":", "C3")):
            r = red4[meth]
            ax.semilogx(f, 20 * np.log10(np.abs(freqresp(r.A, r.B, r.C, s))), st, lw=1.6, color=col,
                        label=f"{meth} reduced (modes {list(r.retained_modes)})")
        f1 = c4.frequencies_hz[0]
        ax.axvline(f1, color="k", lw=0.6, ls="-.")
        ax.annotate(f"mode 1, {f1:.2f} Hz", (f1, ax.get_ylim()[0]), xytext=(4, 8), textcoords="offset points",
                    fontsize=8)
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("|V_s / V_a| [dB]")
        drop = red4["balanced"].dropped_low_modes
        ax.set_title("Actuator → sensor, patch on element 4: "
                     + (f"balanced truncation drops mode(s) {list(drop)}" if drop else "full and reduced models"))
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        files.append(_save(fig, out / "bode_element4.png"))

    fig, axes = plt.subplots(len(cases), 1, figsize=(8, 3 * len(cases)), sharex=True, squeeze=False)
    for ax, c in zip(axes[:, 0], cases):
        for meth, col in zip(METHODS, ("C0", "C3")):
            r = c.closed_loop[meth]
            ax.plot(r["time"], r["actuator_voltage"], lw=0.8, color=col, label=f"{meth} design")
        ax.axhline(settings.voltage_limit, color="k", ls=":", lw=0.8)
        ax.axhline(-settings.voltage_limit, color="k", ls=":", lw=0.8)
        ax.set_ylabel("actuator voltage [V]")
        ax.set_title(f"Actuator voltage, patch on element {c.element} (limit ±{settings.voltage_limit:g} V)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    files.append(_save(fig, out / "actuator_voltage.png"))
    return files


def _law_plot(cases: list[CaseResult], out: Path) -> Path:
    """laws.png: the tip displacement under every law that ran, one panel per patch position."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(cases), 1, figsize=(9, 3.2 * len(cases)), sharex=True)
    for ax, c in zip(np.atleast_1d(axes), cases):
        ax.plot(c.open_loop["time"], 1e3 * c.open_loop["tip_displacement"], color="0.7", lw=0.8, label="open loop")
        for r in c.laws:
            if r.result is not None:
                ax.plot(r.result["time"], 1e3 * r.result["tip_displacement"], lw=0.8, label=r.label)
        refused = [r.label for r in c.laws if r.result is None]
        ax.set_title(f"patch on element {c.element}" + (f" (refused as unstable: {', '.join(refused)})"
                                                        if refused else ""), fontsize=9)
        ax.set_ylabel("tip displacement [mm]")
        ax.legend(fontsize=7, ncol=4, loc="upper right")
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    return _save(fig, out / "laws.png")


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def run_report(out_dir: str | Path = "results", fmu_dir: str | Path = "build/fmus", stop_time: float = 10.0,
               settings: ControllerSettings | None = None, progress: bool = True, laws: bool = True) -> dict:
    """Produce the reference-case report into ``out_dir``; return its figures.

    ``laws``: also compare every control law (:func:`_laws`); without it, the study's figures only.

    FMUs: those in ``fmu_dir`` where their build records fit the case, else pairs built to fit
    below it (:func:`ensure_fmus`).
    """
    settings = settings or ControllerSettings()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fmu_dir = Path(fmu_dir)
    cases = []
    for element in ELEMENTS:
        d = fmu_dir
        if progress:
            print(f"patch on element {element}: co-simulating open and closed loop ...", flush=True)
        cases.append(_case(element, d, settings, stop_time, out, progress, laws))
    tables = _tables(cases, settings)
    conclusion = _conclusion(cases)
    figures = _plots(cases, settings, out)
    text = tables + "\n\n" + conclusion + "\n"
    if laws:
        figures.append(_law_plot(cases, out))
        text += "\n" + _law_table(cases) + "\n\n" + _law_conclusion(cases) + "\n"
    (out / "report.txt").write_text(text)
    summary = {"design_settings": dict(settings.__dict__)}
    summary.update({
        f"element{c.element}": {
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
            "laws": [{"law": r.law, "reduction_method": r.method, "max_closed_loop_pole": r.max_closed_loop_pole,
                      "refused": r.result is None, "settling_s": r.settling, "ise": r.ise,
                      "ppf_gain_fraction": r.gain_fraction,
                      "peak_actuator_voltage_V": r.peak_voltage} for r in c.laws],
        }
        for c in cases
    })

    def strict(v):  # JSON has no Infinity/NaN: a time that is not one (not settled) is null
        if isinstance(v, dict):
            return {k: strict(x) for k, x in v.items()}
        if isinstance(v, list):
            return [strict(x) for x in v]
        return None if isinstance(v, float) and not np.isfinite(v) else v

    (out / "summary.json").write_text(json.dumps(strict(summary), indent=2, allow_nan=False))
    return {"text": text, "figures": figures, "summary": summary, "cases": cases, "out": out}
