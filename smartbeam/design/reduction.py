"""Model reduction of the actuator→sensor channel.

Balanced truncation (python-control's ``balred``, which calls SLICOT's
``ab09ad`` through slycot; the reference study used MATLAB ``balreal`` +
``modred``) and modal truncation (the ``r/2`` lowest modes). Every reduced
model reports which full-model modes it retained; a dropped low mode raises a
:class:`DroppedModeWarning`.

References
----------
.. [1] B. C. Moore, "Principal component analysis in linear systems:
   controllability, observability, and model reduction", IEEE Trans.
   Automatic Control 26(1), 1981.
.. [2] K. Glover, "All optimal Hankel-norm approximations of linear
   multivariable systems and their L∞-error bounds", Int. J. Control 39(6),
   1984 (the bound ``‖G − G_r‖∞ ≤ 2 Σ discarded σ_i``).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..runtime.config import REDUCTION_METHODS, SmartBeamConfig
from ..runtime.fem import assemble, modes
from ..runtime.model import sensor_actuator_vectors
from .statespace import state_space_matrices

__all__ = [
    "DroppedModeWarning",
    "RetainedMode",
    "ReducedModel",
    "full_modes",
    "reduce_model",
    "balanced_truncation",
    "modal_truncation",
]


class DroppedModeWarning(UserWarning):
    """A reduced model dropped a mode below the highest one it retained."""


@dataclass(frozen=True)
class RetainedMode:
    """A full-model mode as retained by a reduced model."""

    mode: int  # 1-based index of the full-model mode
    full_frequency_hz: float
    reduced_frequency_hz: float
    damping_ratio: float  # of the reduced model's pole pair
    relative_frequency_error: float


@dataclass(frozen=True)
class ReducedModel:
    """A reduced SISO model ``actuator_voltage → sensor_voltage``.

    Attributes
    ----------
    A, B, C, D : ndarray
        Continuous-time reduced matrices (``B`` one column, ``C`` one row).
    method : str
        ``balanced`` or ``modal``.
    retained : tuple of RetainedMode
        The full-model modes matched to the reduced poles, ascending.
    dropped_low_modes : tuple of int
        1-based indices of full-model modes below the highest retained one that
        were dropped (empty when the lowest ``r/2`` modes were kept).
    hankel_singular_values : ndarray
        Of the full actuator→sensor channel (descending).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    method: str
    retained: tuple
    dropped_low_modes: tuple
    hankel_singular_values: np.ndarray

    @property
    def order(self) -> int:
        return self.A.shape[0]

    @property
    def retained_modes(self) -> tuple:
        return tuple(m.mode for m in self.retained)

    def as_statespace(self):
        import control

        return control.ss(self.A, self.B, self.C, self.D, inputs=["actuator_voltage"], outputs=["sensor_voltage"])

    def to_dict(self) -> dict:
        """JSON-ready description (the controller FMU's resource)."""
        return {
            "method": self.method,
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "C": self.C.tolist(),
            "D": self.D.tolist(),
            "retained_modes": list(self.retained_modes),
            "retained_frequencies_hz": [m.reduced_frequency_hz for m in self.retained],
            "dropped_low_modes": list(self.dropped_low_modes),
        }


def full_modes(config: SmartBeamConfig):
    """Full-model modes: natural frequencies [rad/s] and Rayleigh damping ratios."""
    omega, _ = modes(assemble(config))
    d = config.damping
    zeta = d.alpha / (2 * omega) + d.beta * omega / 2
    return omega, zeta


def _full_poles(omega, zeta):
    # Upper-half-plane pole of each mode (over-damped modes: the slower real pole).
    return np.array(
        [-z * w + 1j * w * np.sqrt(1 - z * z) if z < 1 else -w * (z - np.sqrt(z * z - 1)) for w, z in zip(omega, zeta)]
    )


def _match_modes(A_r, omega, zeta) -> tuple[tuple, tuple]:
    """Match the reduced poles (one per pair) to full-model modes."""
    full = _full_poles(omega, zeta)
    lam = np.linalg.eigvals(A_r)
    lam = lam[lam.imag >= 0]  # one of each conjugate pair, plus real poles
    used: set[int] = set()
    retained = []
    for l in sorted(lam, key=abs):
        cost = np.abs(full - l)
        cost[list(used)] = np.inf
        k = int(np.argmin(cost))
        used.add(k)
        wr = abs(l)
        retained.append(
            RetainedMode(
                mode=k + 1,
                full_frequency_hz=float(omega[k] / (2 * np.pi)),
                reduced_frequency_hz=float(wr / (2 * np.pi)),
                damping_ratio=float(-l.real / wr) if wr > 0 else 1.0,
                relative_frequency_error=float(abs(wr - omega[k]) / omega[k]),
            )
        )
    retained.sort(key=lambda m: m.mode)
    top = max(m.mode for m in retained)
    kept = {m.mode for m in retained}
    dropped = tuple(k for k in range(1, top) if k not in kept)
    return tuple(retained), dropped


def _siso(config: SmartBeamConfig):
    m = state_space_matrices(config)
    return m.A, m.B[:, :1], m.C[:1, :], m.D[:1, :1]


def _warn_dropped(reduced: ReducedModel, stacklevel: int = 3) -> None:
    if reduced.dropped_low_modes:
        warnings.warn(
            f"{reduced.method} truncation to order {reduced.order} kept modes {list(reduced.retained_modes)} "
            f"and dropped lower mode(s) {list(reduced.dropped_low_modes)}: a controller designed on it "
            "does not act on them; consider reduction_method='modal'",
            DroppedModeWarning,
            stacklevel=stacklevel,
        )


def balanced_truncation(config: SmartBeamConfig, order: int = 6) -> ReducedModel:
    """Balanced truncation of the actuator→sensor channel to ``order`` states.

    Raises
    ------
    ValueError
        If ``order`` is not an even integer in ``[2, n_states]``, or the model has no patch.
    """
    import control

    A, B, C, D = _siso(config)
    _check_order(order, A.shape[0])
    if not np.any(B) or not np.any(C):
        raise ValueError("balanced truncation needs a piezo patch: the configuration has none (patch=None)")
    sys = control.ss(A, B, C, D)
    hsv = np.asarray(control.hankel_singular_values(sys))
    red = control.balanced_reduction(sys, order, method="truncate")
    omega, zeta = full_modes(config)
    retained, dropped = _match_modes(red.A, omega, zeta)
    out = ReducedModel(np.asarray(red.A), np.asarray(red.B), np.asarray(red.C), np.asarray(red.D),
                       "balanced", retained, dropped, hsv)
    _warn_dropped(out)
    return out


def modal_truncation(config: SmartBeamConfig, order: int = 6) -> ReducedModel:
    """Modal truncation: the ``order/2`` lowest modes, exact in modal coordinates.

    With Rayleigh damping the modes decouple: ``η̈ + 2ζω η̇ + ω² η = Φᵀ h V_a``
    and ``V_s = pᵀ Φ η̇``; the state is ``[η; η̇]`` of the kept modes.
    """
    import control

    A, B, C, D = _siso(config)
    _check_order(order, A.shape[0])
    model = assemble(config)
    omega, Phi = modes(model)
    d = config.damping
    k = order // 2
    w = omega[:k]
    Phi_k = Phi[:, :k]

    p, h = sensor_actuator_vectors(model)
    Ar = np.zeros((order, order))
    Ar[:k, k:] = np.eye(k)
    Ar[k:, :k] = -np.diag(w**2)
    Ar[k:, k:] = -np.diag(d.alpha + d.beta * w**2)
    Br = np.concatenate([np.zeros(k), Phi_k.T @ h])[:, None]
    Cr = np.concatenate([np.zeros(k), Phi_k.T @ p])[None, :]
    Dr = np.zeros((1, 1))
    hsv = np.asarray(control.hankel_singular_values(control.ss(A, B, C, D))) if np.any(B) and np.any(C) else np.zeros(0)
    omega_all, zeta = full_modes(config)
    retained, dropped = _match_modes(Ar, omega_all, zeta)
    return ReducedModel(Ar, Br, Cr, Dr, "modal", retained, dropped, hsv)


def reduce_model(config: SmartBeamConfig, order: int = 6, method: str = "balanced") -> ReducedModel:
    """Reduce with ``method`` in :data:`~smartbeam.runtime.config.REDUCTION_METHODS`."""
    if method == "balanced":
        return balanced_truncation(config, order)
    if method == "modal":
        return modal_truncation(config, order)
    raise ValueError(f"method = {method!r} is invalid: must be one of {', '.join(REDUCTION_METHODS)}")


def _check_order(order, n_states: int) -> None:
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 2 or order % 2 or order > n_states:
        raise ValueError(f"order = {order!r} is invalid: must be an even integer in [2, {n_states}]")
