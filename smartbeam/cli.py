"""The ``smartbeam`` command line.

Errors are one clear line on stderr and exit code 2; no tracebacks for user
errors (bad names, bad values, missing files).
"""
from __future__ import annotations

import argparse
import sys
import warnings

from . import __version__

__all__ = ["main", "UserError"]


class UserError(Exception):
    """An error the user can fix: printed as one line, exit code 2."""


def _table(headers, rows) -> str:
    cells = [[str(h) for h in headers]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    line = "  ".join("-" * w for w in widths)
    out = ["  ".join(c.rjust(w) for c, w in zip(cells[0], widths)), line]
    out += ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in cells[1:]]
    return "\n".join(out)


def _cmd_info(args) -> int:
    import numpy as np

    from .compensator import closed_loop_poles, design_compensator
    from .config import ControllerSettings, reference_config
    from .fem import natural_frequencies
    from .reduction import full_modes, reduce_model

    settings = ControllerSettings()
    for element in args.element:
        cfg = reference_config(element)
        omega, zeta = full_modes(cfg)
        f = natural_frequencies(cfg)
        print(f"\nReference case, patch on element {element} of {cfg.mesh.n_elements} "
              f"({cfg.patch.start:g}..{cfg.patch.start + cfg.patch.length:g} m), actuator model {cfg.actuator_model}")
        print(_table(["mode", "f [Hz]", "zeta [-]"], [(i + 1, f"{f[i]:.4f}", f"{zeta[i]:.3e}") for i in range(len(f))]))
        for method in ("balanced", "modal"):
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                red = reduce_model(cfg, settings.reduction_order, method)
            print(f"\n{method} truncation to order {red.order}: retained modes {list(red.retained_modes)}"
                  + (f"  -- DROPPED lower mode(s) {list(red.dropped_low_modes)}" if red.dropped_low_modes else ""))
            print(_table(["mode", "f_full [Hz]", "f_reduced [Hz]", "zeta_reduced", "rel. f error"],
                         [(m.mode, f"{m.full_frequency_hz:.4f}", f"{m.reduced_frequency_hz:.4f}",
                           f"{m.damping_ratio:.3e}", f"{m.relative_frequency_error:.2e}") for m in red.retained]))
            comp = design_compensator(red.A, red.B, red.C, settings)
            cl = closed_loop_poles(cfg, comp)
            rows = [(f"{z.real:+.6f}{z.imag:+.6f}j", f"{abs(z):.6f}") for z in comp.regulator_poles]
            print(f"controller (T_s = {settings.sample_period:g} s, zeta_d = {settings.target_damping_ratio:g}, "
                  f"observer speed {settings.observer_speed:g}): regulator poles (z-plane)")
            print(_table(["pole", "|z|"], rows))
            print(f"largest closed-loop |z| (full plant + compensator): {np.abs(cl).max():.6f}"
                  + ("  (stable)" if np.abs(cl).max() < 1 else "  (UNSTABLE: spillover)"))
    return 0


def _load_design(args):
    from .config import ControllerSettings, SmartBeamConfig, load_config_file

    if getattr(args, "config", None):
        return load_config_file(args.config)
    return SmartBeamConfig(), ControllerSettings()


def _cmd_build(args) -> int:
    from .fmubuild import build_fmus

    config, settings = _load_design(args)
    try:
        build_fmus(args.out, config, settings, check=not args.no_validate)
    except RuntimeError as exc:
        raise UserError(str(exc).replace("\n", "; ")) from None
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="smartbeam",
        description="Smart piezoelectric cantilever beam and its vibration controller as FMI 2.0 Co-Simulation FMUs.",
    )
    parser.add_argument("--version", action="version", version=f"smartbeam {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    p = sub.add_parser("info", help="print natural frequencies, retained modes and controller poles",
                       description="Print the reference case's natural frequencies [Hz], the modes each reduction "
                                   "retains and the controller's poles, as tables.")
    p.add_argument("--element", type=int, nargs="+", default=[2, 4], choices=[1, 2, 3, 4],
                   help="patch position(s): element number of 4 (default: 2 4)")
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("build", help="build SmartBeam.fmu and AvcController.fmu",
                       description="Build both FMUs, complete their model descriptions and validate them with FMPy.")
    p.add_argument("--out", default="build/fmus", help="output folder (default: build/fmus)")
    p.add_argument("--config", help="TOML or JSON file describing another beam ([beam]) and design ([controller])")
    p.add_argument("--no-validate", action="store_true", help="skip FMPy validation")
    p.set_defaults(func=_cmd_build)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    try:
        return args.func(args)
    except (UserError, ValueError, FileNotFoundError) as exc:
        print(f"smartbeam {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
