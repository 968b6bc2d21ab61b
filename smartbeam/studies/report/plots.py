"""The report's figures (PNG, each written atomically): the study's (:func:`study_plots`) and the control laws'
(:func:`law_plot`). Frequency responses come from the library's models: the full model's matrices, and the
reduced models and compensator the controller FMU's build record holds (:attr:`.runs.CaseResult.designs`).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.rcsetup import cycler  # noqa: E402 - matplotlib.cycler, which its stubs do not export

from smartbeam.runtime.config import ControllerSettings, reference_config  # noqa: E402
from smartbeam.runtime.laws import ObserverCompensator  # noqa: E402
from smartbeam.design.mounted import resonance_peaks, transmissibility  # noqa: E402
from smartbeam.design.statespace import state_space_matrices, zoh  # noqa: E402
from smartbeam.cosim.master import atomic_write  # noqa: E402
from smartbeam.studies.report.runs import LAWS, METHODS, OPEN_LOOP_LONG_RUN, SETTLING_BAND, CaseResult  # noqa: E402
from smartbeam.studies.report.tables import fmt_t  # noqa: E402

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType

__all__ = ["study_plots", "law_plot", "save_figure", "transmissibility_study", "TRANSMISSIBILITY_BAND"]

#: The transmissibility's frequency band [Hz]: past the third mode of both patch positions.
TRANSMISSIBILITY_BAND = (0.5, 150.0)


@dataclass(frozen=True)
class _Reduced:
    """A reduced design model as the controller FMU's build record holds it (``designs[method]``)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    retained_modes: tuple
    dropped_low_modes: tuple

    @property
    def order(self) -> int:
        return self.A.shape[0]

    @classmethod
    def of(cls, case: CaseResult, method: str) -> _Reduced:
        d = case.designs[method]["reduced_model"]
        A, B, C = (np.array(d[k], dtype=float) for k in "ABC")
        return cls(A, B, C, tuple(d["retained_modes"]), tuple(d["dropped_low_modes"]))


# Okabe & Ito's colour-blind-safe palette (Color Universal Design, 2008); one colour per role in every figure.
_BLACK, _ORANGE, _SKY, _GREEN, _YELLOW, _BLUE, _VERMILLION, _PURPLE = (
    "#000000", "#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00", "#CC79A7")
_OPEN = "#8c8c8c"  # the uncontrolled beam: neutral grey
_METHOD_STYLE: dict[str, dict[str, Any]] = {"balanced": dict(color=_BLUE, ls="-"),
                                             "modal": dict(color=_VERMILLION, ls=(0, (4, 1.5)))}
_BODE_STYLE: dict[str, dict[str, Any]] = {"balanced": dict(color=_BLUE, ls="--"),
                                           "modal": dict(color=_VERMILLION, ls=(0, (1, 1.5)))}
_BAND_COLOUR = _YELLOW
_RC: dict[RcKeyType, Any] = {
    "axes.prop_cycle": cycler(color=[_BLUE, _VERMILLION, _GREEN, _ORANGE, _PURPLE, _SKY, _BLACK]),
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


def study_plots(cases: list[CaseResult], settings: ControllerSettings, out: Path) -> list[Path]:
    """The study's figures (PNG in ``out``): Bode plots of the full and reduced models and of the closed loop,
    the free response, controlled against uncontrolled, and the actuator voltage.

    Parameters
    ----------
    cases : list of CaseResult
        The report's cases (the first one's for the Bode plots; element 4's, if present, for its own).
    settings : ControllerSettings
        The design settings (sample period, voltage limit).
    out : Path
        The folder the figures are written to.

    Returns
    -------
    list of Path
        The figures written.
    """
    with matplotlib.rc_context(_RC):
        return _plots_styled(cases, settings, out)


def _plots_styled(cases: list[CaseResult], settings: ControllerSettings, out: Path) -> list[Path]:
    files = []
    T = settings.sample_period
    c2 = cases[0]
    cfg = reference_config(c2.element)
    w0_mm = 1e3 * cfg.experiment.initial_tip_displacement
    m = state_space_matrices(cfg)
    red = {meth: _Reduced.of(c2, meth) for meth in METHODS}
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
    files.append(save_figure(fig, out / "bode_full_vs_reduced.png"))

    # Full, reduced and closed-loop (input disturbance at the actuator → sensor), in discrete time.
    comp = ObserverCompensator.from_design(c2.designs["balanced"]["laws"]["pole_placement"]["compensator"])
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
    files.append(save_figure(fig, out / "bode_full_reduced_closed.png"))

    # The open loop over the long run its settling time comes from.
    fig = plt.figure(figsize=(10, 2.6 * len(cases) + 0.8), layout="constrained")
    rows: list[tuple[Any, ...]] = [
        (f"patch on element {c.element}, uncontrolled ({OPEN_LOOP_LONG_RUN[0]:g} s run)",
         c.open_loop_long if c.open_loop_long is not None else c.open_loop, c.open_settling, dict(color=_OPEN))
        for c in cases]
    _time_rows(fig, rows, w0_mm, cases[0].stop_time, "Free response from 1 cm tip displacement")
    files.append(save_figure(fig, out / "free_response.png"))

    for c in cases:
        rows = [("uncontrolled", c.open_loop, float("inf") if c.open_settling > c.stop_time else c.open_settling,
                 dict(color=_OPEN), f" (at {fmt_t(c.open_settling)} s: free_response.png)")]
        rows += [(f"controlled, {meth} design (modes {list(c.retained[meth][0])})", c.closed_loop[meth],
                  c.closed_settling[meth], dict(color=_METHOD_STYLE[meth]["color"])) for meth in METHODS]
        fig = plt.figure(figsize=(10, 2.3 * len(rows) + 0.8), layout="constrained")
        _time_rows(fig, rows, w0_mm, c.stop_time,
                   f"Controlled vs uncontrolled tip response, patch on element {c.element}")
        files.append(save_figure(fig, out / f"controlled_vs_uncontrolled_element{c.element}.png"))

    # Element 4: the full model against both reduced models, where the dropped first mode shows
    c4 = next((c for c in cases if c.element == 4), None)
    if c4 is not None:
        cfg4 = reference_config(4)
        m4 = state_space_matrices(cfg4)
        red4 = {meth: _Reduced.of(c4, meth) for meth in METHODS}
        fig, ax = plt.subplots(figsize=(8, 4.8), layout="constrained")
        ax.semilogx(f, db(freqresp(m4.A, m4.B[:, :1], m4.C[:1], s)), "-", lw=2.2, color=_BLACK,
                    label=f"full model ({m4.n_states} states)")
        for meth in METHODS:
            r = red4[meth]
            ax.semilogx(f, db(freqresp(r.A, r.B, r.C, s)), lw=1.6,
                        label=f"{meth} reduced (modes {list(r.retained_modes)})", **_BODE_STYLE[meth])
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
        files.append(save_figure(fig, out / "bode_element4.png"))

    # One panel per patch and design: no trace hides another.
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
    files.append(save_figure(fig, out / "actuator_voltage.png"))
    return files


_LAW_TITLES = {"pole_placement": "pole placement + observer", "lqg": "LQG", "ppf": "PPF", "pid": "PID",
               "direct": "direct feedback"}


def law_plot(cases: list[CaseResult], out: Path) -> Path:
    """laws.png: the tip displacement under every law that ran: one column per law family, per patch position
    a full-scale row and a row zoomed to the 2 % band; balanced and modal design models in distinct styles.

    Parameters
    ----------
    cases : list of CaseResult
        The report's cases, with their law rows.
    out : Path
        The folder laws.png is written to.

    Returns
    -------
    Path
        laws.png.
    """
    with matplotlib.rc_context(_RC):
        return _law_plot_styled(cases, out)


def _law_plot_styled(cases: list[CaseResult], out: Path) -> Path:
    w0_mm = 1e3 * reference_config(cases[0].element).experiment.initial_tip_displacement
    zoom = _ZOOM * SETTLING_BAND * w0_mm
    fig, axes = plt.subplots(2 * len(cases), len(LAWS), figsize=(13, 3.1 * len(cases) + 1.3), sharex=True,
                             squeeze=False, layout="constrained",
                             gridspec_kw={"height_ratios": [1, 0.75] * len(cases)})
    for i, c in enumerate(cases):
        for j, law in enumerate(LAWS):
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
                    who += f", {'gains ×' if r.law == 'pid' else 'γ'} {r.gain_fraction:g}"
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
    return save_figure(fig, out / "laws.png")


def save_figure(fig, path: Path) -> Path:
    """Write the figure atomically (a temporary file, then os.replace) and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (laid out tightly unless it has a layout engine), written as PNG at 110 dpi.
    path : Path
        The file written.

    Returns
    -------
    Path
        ``path``.
    """
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    try:
        with atomic_write(path, "wb") as f:
            fig.savefig(f, format="png", dpi=110)
    finally:
        plt.close(fig)
    return path


def transmissibility_study(cases: list[CaseResult], settings: ControllerSettings, out: Path):
    """The base excitation's transmissibility (base acceleration → tip displacement, relative to the clamp), open
    loop and closed by the study's law (pole placement) on each design model (from the build record), for each
    patch position: ``transmissibility.png`` and the peaks of the first three resonances.

    Sampled as the co-simulation runs it (:func:`smartbeam.design.mounted.transmissibility`: the acceleration
    held over each sample period; unsaturated).

    Parameters
    ----------
    cases : list of CaseResult
        The report's cases (their designs from the controller FMUs' build records).
    settings : ControllerSettings
        The design settings (the sample period).
    out : Path
        The folder written to.

    Returns
    -------
    figure : Path
        ``transmissibility.png``.
    peaks : dict
        ``{element: {"open": [(f [Hz], |H| [s²]), ...], method: [...]}}`` for the first three resonances.
    curves : dict
        ``{element: {"frequency": f [Hz], "open": |H|, method: |H|}}``.
    """
    T = settings.sample_period
    f = np.geomspace(*TRANSMISSIBILITY_BAND, 1500)
    # every open-loop and closed-loop peak on the grid too, so that the curves reach their marks
    f = np.unique(np.concatenate([f, *(np.array([p[0] for p in resonance_peaks(reference_config(c.element), T)])
                                       for c in cases)]))
    peaks: dict[int, dict[str, list[tuple[float, float]]]] = {}
    curves: dict[int, dict[str, np.ndarray]] = {}
    with plt.rc_context(_RC):
        fig, axes = plt.subplots(1, len(cases), figsize=(5.2 * len(cases), 4.2), sharey=True, squeeze=False)
        for ax, c in zip(axes[0], cases):
            cfg = reference_config(c.element)
            curves[c.element] = {"frequency": f, "open": np.abs(transmissibility(cfg, f, T))}
            peaks[c.element] = {"open": resonance_peaks(cfg, T)}
            ax.semilogx(f, 20 * np.log10(curves[c.element]["open"]), color=_OPEN, lw=1.8, label="open loop")
            for m in METHODS:
                comp = ObserverCompensator.from_design(c.designs[m]["laws"]["pole_placement"]["compensator"])
                curves[c.element][m] = np.abs(transmissibility(cfg, f, T, comp))
                peaks[c.element][m] = resonance_peaks(cfg, T, comp)
                ax.semilogx(f, 20 * np.log10(curves[c.element][m]), lw=1.4,
                            label=f"closed loop, pole placement on the {m} model", **_METHOD_STYLE[m])
            for fo, ho in peaks[c.element]["open"]:
                ax.plot([fo], [20 * np.log10(ho)], "v", color=_OPEN, ms=5)
            ax.set_title(f"patch on element {c.element}")
            ax.set_xlabel("frequency [Hz]")
        axes[0][0].set_ylabel("|tip displacement / base acceleration| [dB re 1 s²]")
        handles, labels = axes[0][0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=3, frameon=False)
        fig.suptitle("Base excitation: tip displacement (relative to the clamp) per base acceleration\n"
                     f"sampled at {T * 1e3:g} ms; marks: the open loop's resonances (their reduction: report.txt)")
        fig.tight_layout(rect=(0, 0.08, 1, 0.95))
    return save_figure(fig, out / "transmissibility.png"), peaks, curves
