"""The reference case's figures (``smartbeam info``): natural frequencies, the modes each reduction
retains, and the controller's poles.

:func:`reference_info` computes them for the patch positions asked for, :func:`format_info` writes them
as the command's tables.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from smartbeam.runtime.config import REDUCTION_METHODS, ControllerSettings, SmartBeamConfig, reference_config
from smartbeam.runtime.fem import natural_frequencies
from smartbeam.design.compensator import closed_loop_poles, design_compensator
from smartbeam.design.reduction import ReducedModel, full_modes, reduce_model
from smartbeam.studies.text import table

__all__ = ["MethodInfo", "CaseInfo", "ReferenceInfo", "case_info", "reference_info", "format_info"]


@dataclass(frozen=True)
class MethodInfo:
    """One reduction method's model and controller for a case.

    Parameters
    ----------
    method : str
        ``"balanced"`` or ``"modal"``.
    reduced : ReducedModel
        The reduced model (its order, retained and dropped modes).
    regulator_poles : numpy.ndarray
        The compensator's regulator poles (z-plane).
    max_closed_loop_pole : float
        The largest pole modulus of the full plant with the compensator (stable below 1).
    """

    method: str
    reduced: ReducedModel
    regulator_poles: np.ndarray
    max_closed_loop_pole: float


@dataclass(frozen=True)
class CaseInfo:
    """The figures of one patch position of the reference case.

    Parameters
    ----------
    element : int
        The element the patch is on.
    config : SmartBeamConfig
        The case's configuration.
    frequencies_hz : numpy.ndarray
        The full model's natural frequencies [Hz].
    damping_ratios : numpy.ndarray
        The full model's modal damping ratios.
    methods : tuple of MethodInfo
        Each reduction method's model and controller.
    """

    element: int
    config: SmartBeamConfig
    frequencies_hz: np.ndarray
    damping_ratios: np.ndarray
    methods: tuple[MethodInfo, ...]


@dataclass(frozen=True)
class ReferenceInfo:
    """The figures of the patch positions asked for, and their text.

    Parameters
    ----------
    settings : ControllerSettings
        The controller design settings used.
    cases : tuple of CaseInfo
        One per patch position, in the order asked for.
    text : str
        The tables (:func:`format_info`).
    """

    settings: ControllerSettings
    cases: tuple[CaseInfo, ...]
    text: str


def case_info(element: int, settings: ControllerSettings | None = None) -> CaseInfo:
    """The figures of the reference case with the patch on ``element``.

    Parameters
    ----------
    element : int
        The element the patch is on (1 to 4).
    settings : ControllerSettings, optional
        The controller design settings (default: the reference ones).

    Returns
    -------
    CaseInfo

    Raises
    ------
    ValueError
        If ``element`` is no element of the reference beam, or the settings cannot be designed for.
    """
    settings = settings or ControllerSettings()
    cfg = reference_config(element)
    _, zeta = full_modes(cfg)
    methods = []
    for method in REDUCTION_METHODS:
        with warnings.catch_warnings():  # a dropped mode is reported in the table
            warnings.simplefilter("ignore")
            red = reduce_model(cfg, settings.reduction_order, method)
        comp = design_compensator(red.A, red.B, red.C, settings)
        cl = closed_loop_poles(cfg, comp)
        methods.append(MethodInfo(method, red, np.asarray(comp.regulator_poles), float(np.abs(cl).max())))
    return CaseInfo(element, cfg, np.asarray(natural_frequencies(cfg)), np.asarray(zeta), tuple(methods))


def format_info(cases, settings: ControllerSettings | None = None) -> str:
    """The figures of ``cases`` as text tables (what ``smartbeam info`` prints).

    Parameters
    ----------
    cases : iterable of CaseInfo
        The cases, as :func:`case_info` gives them.
    settings : ControllerSettings, optional
        The design settings the cases were made with (default: the reference ones), stated with the poles.

    Returns
    -------
    str
        The text, starting with an empty line before each case.
    """
    settings = settings or ControllerSettings()
    parts = []
    for case in cases:
        cfg, f, zeta = case.config, case.frequencies_hz, case.damping_ratios
        parts.append(f"\nReference case, patch on element {case.element} of {cfg.mesh.n_elements} "
                     f"({cfg.patches[0].start:g}..{cfg.patches[0].start + cfg.patches[0].length:g} m), actuator model "
                     f"{cfg.actuator_model}")
        parts.append(table(["mode", "f [Hz]", "zeta [-]"],
                           [(i + 1, f"{f[i]:.4f}", f"{zeta[i]:.3e}") for i in range(len(f))]))
        for m in case.methods:
            red = m.reduced
            parts.append(f"\n{m.method} truncation to order {red.order}: retained modes {list(red.retained_modes)}"
                         + (f"  -- DROPPED lower mode(s) {list(red.dropped_low_modes)}"
                            if red.dropped_low_modes else ""))
            parts.append(table(["mode", "f_full [Hz]", "f_reduced [Hz]", "zeta_reduced", "rel. f error"],
                               [(r.mode, f"{r.full_frequency_hz:.4f}", f"{r.reduced_frequency_hz:.4f}",
                                 f"{r.damping_ratio:.3e}", f"{r.relative_frequency_error:.2e}")
                                for r in red.retained]))
            parts.append(f"controller (T_s = {settings.sample_period:g} s, zeta_d = {settings.target_damping_ratio:g}, "
                         f"observer speed {settings.observer_speed:g}): regulator poles (z-plane)")
            parts.append(table(["pole", "|z|"], [(f"{z.real:+.6f}{z.imag:+.6f}j", f"{abs(z):.6f}")
                                                 for z in m.regulator_poles]))
            parts.append(f"largest closed-loop |z| (full plant + compensator): {m.max_closed_loop_pole:.6f}"
                         + ("  (stable)" if m.max_closed_loop_pole < 1 else "  (UNSTABLE: spillover)"))
    return "\n".join(parts)


def reference_info(elements=(2, 4), settings: ControllerSettings | None = None) -> ReferenceInfo:
    """The reference case's figures for the patch on each of ``elements``, and their text.

    Parameters
    ----------
    elements : iterable of int, optional
        The patch positions (element numbers of 4; default: 2 and 4).
    settings : ControllerSettings, optional
        The controller design settings (default: the reference ones).

    Returns
    -------
    ReferenceInfo

    Raises
    ------
    ValueError
        As :func:`case_info` raises.
    """
    settings = settings or ControllerSettings()
    cases = tuple(case_info(e, settings) for e in elements)
    return ReferenceInfo(settings, cases, format_info(cases, settings))
