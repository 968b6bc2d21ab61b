"""Robustness of the control laws: each designed for the nominal beam, run on a beam that is not the model.

    python benchmarks/robustness.py [--reduction modal] [--out results/robustness.md] [--stop-time 20] [--docs]

For every law (pole placement, LQG, PPF, direct feedback), both reference patch positions and each beam
variant -- nominal, Young's modulus ±10 %, thickness ±5 %, Rayleigh damping ×0.5 and ×2, a 16-element
mesh -- the compensator designed for the *nominal* 4-element beam runs with the *variant's* full plant:

* stability: the largest closed-loop pole modulus (unsaturated loop, all plant modes);
* the reference release (1 cm at the tip): 2 % settling time and ∫w² dt over ``--stop-time`` (the
  saturated loop, monolithic simulation -- equal to the FMU co-simulation to round-off);
* for a stable loop, gain and phase margins and the modulus margin ``s_m = min|1 + L|`` at the actuator, of the discrete
  loop ``L(z) = −C(z) P(z)`` broken at the actuator voltage (:func:`margins`: python-control builds the
  loop, ``smartbeam.design.analysis.loop_margins`` evaluates its response exactly on a grid refined at
  every resonance).

Writes the whole table as Markdown (``--out``) and prints the summary per law and patch: the worst
case over the variants; ``--docs`` also writes that summary to ``docs/_generated/robustness.md``,
stamped (the documentation includes it: never typed by hand).
"""
from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

VARIANTS = {  # name -> beam parameter changes (relative to the reference beam)
    "nominal": {},
    "E +10 %": {"beam_youngs_modulus": 1.10},
    "E -10 %": {"beam_youngs_modulus": 0.90},
    "t +5 %": {"beam_thickness": 1.05},
    "t -5 %": {"beam_thickness": 0.95},
    "damping x0.5": {"rayleigh_alpha": 0.5, "rayleigh_beta": 0.5},
    "damping x2": {"rayleigh_alpha": 2.0, "rayleigh_beta": 2.0},
    "16 elements": {"n_elements": 4},  # the factor: 4 x 4 elements
}
LAWS = ("pole_placement", "lqg", "ppf", "direct")
#: Gain of the direct law [V/V], the controller FMU's default ``direct_gain``.
DIRECT_GAIN = 1.0e7


def variant(element: int, changes: dict):
    from smartbeam.runtime.config import SmartBeamConfig, reference_config

    base = reference_config(element).to_parameters()
    return SmartBeamConfig.from_parameters({k: base[k] * f for k, f in changes.items()}, reference_config(element))


def designs(element: int, reduction: str, settings):
    from smartbeam.design.compensator import DirectFeedback, design_compensator
    from smartbeam.design.laws import design_lqg, design_ppf
    from smartbeam.design.reduction import DroppedModeWarning, reduce_model
    from smartbeam.runtime.config import reference_config

    cfg = reference_config(element)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DroppedModeWarning)
        red = reduce_model(cfg, settings.reduction_order, reduction)
    return {"pole_placement": design_compensator(red.A, red.B, red.C, settings),
            "lqg": design_lqg(red.A, red.B, red.C, cfg, settings),
            "ppf": design_ppf([2 * np.pi * m.reduced_frequency_hz for m in red.retained], cfg, settings),
            "direct": DirectFeedback(DIRECT_GAIN, settings.sample_period, settings.voltage_limit)}


def loop(cfg, comp):
    """``(largest closed-loop |z|, gain margin, phase margin [deg])`` of ``comp`` on ``cfg``'s full plant."""
    import control

    from smartbeam.design.analysis import loop_margins
    from smartbeam.design.compensator import DirectFeedback
    from smartbeam.design.statespace import state_space_matrices, zoh

    m = state_space_matrices(cfg)
    T = comp.sample_period
    Phi, Gam = zoh(m.A, m.B[:, :1], T)
    Cp = m.C[:1, :]
    if isinstance(comp, DirectFeedback):  # u[k+1] = -g y[k]
        Ac, Bc, Cc = np.zeros((1, 1)), np.ones((1, 1)), np.array([[-comp.gain]])
    else:  # x⁺ = (Φ − ΓK − LC) x + L y, u = −K x
        Ac, Bc, Cc = comp.Phi - comp.Gamma @ comp.K - comp.L @ comp.C, comp.L, -comp.K
    A_cl = np.block([[Phi, Gam @ Cc], [Bc @ Cp, Ac]])
    radius = float(np.abs(np.linalg.eigvals(A_cl)).max())
    L = -control.ss(Ac, Bc, Cc, 0, T) * control.ss(Phi, Gam, Cp, 0, T)
    return (radius, *loop_margins(L))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reduction", choices=("balanced", "modal"), default="modal",
                    help="design model of the model-based laws (default modal: balanced drops mode 1 for element 4)")
    ap.add_argument("--stop-time", type=float, default=20.0)
    ap.add_argument("--out", default="results/robustness.md")
    ap.add_argument("--docs", action="store_true", help="write the summary to docs/_generated/robustness.md")
    args = ap.parse_args(argv)

    from smartbeam.design.analysis import integrated_squared, settling_time
    from smartbeam.design.compensator import simulate
    from smartbeam.runtime.config import ControllerSettings

    settings = ControllerSettings()
    rows = []
    for element in (2, 4):
        laws = designs(element, args.reduction, settings)
        for vname, changes in VARIANTS.items():
            cfg = variant(element, changes)
            for law in LAWS:
                radius, gm, gm_down, pm, sm = loop(cfg, laws[law])
                r = simulate(cfg, laws[law], stop_time=args.stop_time)
                w = r["tip_displacement"]
                ts = settling_time(r["time"], w, w[0])
                rows.append({"element": element, "variant": vname, "law": law, "radius": radius, "settling": ts,
                             "iw2": integrated_squared(r["time"], w), "gm": gm, "gm_down": gm_down, "pm": pm,
                             "sm": sm,
                             "umax": float(np.abs(r["actuator_voltage"]).max())})
            print(f"element {element}, {vname}: done", file=sys.stderr, flush=True)

    def f_ts(ts):
        return "not settled" if not np.isfinite(ts) else f"{ts:.2f}"

    def f_gm(gm):
        return "∞" if not np.isfinite(gm) else f"{20 * np.log10(gm):.1f}"

    def f_margins(row):  # margins say something about a stable loop only
        if row["radius"] >= 1:
            return "unstable | - | - | -"
        down = f" (down to {20 * np.log10(row['gm_down']):.1f})" if row["gm_down"] > 0 else ""
        return f"{f_gm(row['gm'])}{down} | {row['pm']:.1f} | {row['sm']:.3f}"

    lines = [f"Robustness: each law designed for the nominal 4-element beam ({args.reduction} reduction for the "
             f"model-based laws; direct gain {DIRECT_GAIN:g}), run with the variant's full plant; release of 1 cm, "
             f"{args.stop_time:g} s.", "",
             "| patch | variant | law | max \\|z\\| | 2 % settling [s] | ∫w² dt [m²s] | GM [dB] | PM [°] | s_m |",
             "|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        lines.append(f"| {row['element']} | {row['variant']} | {row['law']} | {row['radius']:.6f} | "
                     f"{f_ts(row['settling'])} | {row['iw2']:.3g} | {f_margins(row)} |")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")

    summary = [f"Worst case over the {len(VARIANTS)} beam variants ({args.reduction} design model; margins over the "
               "stable ones):", "",
               "| patch | law | stable on | largest \\|z\\| (beam) | slowest 2 % settling [s] (beam) | "
               "smallest GM [dB] | smallest PM [°] | smallest s_m |",
               "|---|---|---|---|---|---|---|---|"]
    for element in (2, 4):
        for law in LAWS:
            sel = [r for r in rows if r["element"] == element and r["law"] == law]
            ok = [r for r in sel if r["radius"] < 1]
            worst = max(sel, key=lambda r: r["radius"])
            slow = max(sel, key=lambda r: r["settling"])
            margins = (f"{f_gm(min(r['gm'] for r in ok))} | {min(r['pm'] for r in ok):.1f} | "
                       f"{min(r['sm'] for r in ok):.3f}") if ok else "- | - | -"
            summary.append(f"| {element} | {law} | {len(ok)} of {len(sel)} | {worst['radius']:.6f} "
                           f"({worst['variant']}) | {f_ts(slow['settling'])} ({slow['variant']}) | {margins} |")
    print(f"\nall rows in {out}")
    print("\n".join(summary))
    if args.docs:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import _docs

        _docs.write("robustness", "\n".join(summary),
                    " ".join(["python benchmarks/robustness.py", *(argv if argv is not None else sys.argv[1:])]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
