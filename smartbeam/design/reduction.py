"""Model reduction of the actuator→sensor channel.

Balanced truncation (the square-root method on the modal realisation, equal
to python-control's ``balanced_reduction``/SLICOT ``ab09ad`` up to state signs
and O(n²) where they are O(n³); the reference study used MATLAB ``balreal`` +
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

import functools
import warnings
from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg

from ..runtime.config import REDUCTION_METHODS, SmartBeamConfig
from ..runtime.fem import assemble, modes
from ..runtime.model import input_names, output_names, sensor_actuator_matrices
from .statespace import full_modal_model

__all__ = [
    "DroppedModeWarning",
    "RetainedMode",
    "ReducedModel",
    "full_modes",
    "reduce_model",
    "balanced_truncation",
    "modal_truncation",
    "hankel_singular_values",
    "check_order",
]


class DroppedModeWarning(UserWarning):
    """A reduced model dropped a mode below the highest one it retained."""


@dataclass(frozen=True)
class RetainedMode:
    """A full-model mode as retained by a reduced model.

    Parameters
    ----------
    mode : int
        1-based index of the full-model mode.
    full_frequency_hz : float
        Its natural frequency in the full model [Hz].
    reduced_frequency_hz : float
        The natural frequency of the reduced model's pole pair matched to it [Hz].
    damping_ratio : float
        Of the reduced model's pole pair.
    relative_frequency_error : float
        ``reduced / full − 1``.
    """

    mode: int  # 1-based index of the full-model mode
    full_frequency_hz: float
    reduced_frequency_hz: float
    damping_ratio: float  # of the reduced model's pole pair
    relative_frequency_error: float


@dataclass(frozen=True)
class ReducedModel:
    """A reduced model of the actuator → sensor channel: ``actuator_voltage → sensor_voltage`` for one pair,
    all actuators → all sensors (``p`` inputs and outputs) for ``p`` pairs.

    Attributes
    ----------
    A, B, C, D : ndarray
        Continuous-time reduced matrices (``B`` one column and ``C`` one row per pair).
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
        """The reduced model as a ``control.StateSpace`` (inputs ``actuator_voltage``, outputs
        ``sensor_voltage``; per pair ``actuator_voltage[k]``, ``sensor_voltage[k]`` for several).

        Returns
        -------
        control.StateSpace
        """
        p = self.B.shape[1]
        return control.ss(self.A, self.B, self.C, self.D, inputs=list(input_names(p)[:p]),
                          outputs=list(output_names(p)[:p]))

    def to_dict(self) -> dict:
        """JSON-ready description (the controller FMU's resource).

        Returns
        -------
        dict
        """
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
    """Full-model modes: natural frequencies [rad/s] and Rayleigh damping ratios.

    Parameters
    ----------
    config : SmartBeamConfig
        The plant's configuration.

    Returns
    -------
    omega, zeta : ndarray
        Ascending frequency.
    """
    omega = np.sqrt(np.clip(full_modal_model(config).w2, 0.0, None))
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


def _warn_dropped(reduced: ReducedModel, stacklevel: int = 3) -> None:
    if reduced.dropped_low_modes:
        warnings.warn(
            f"{reduced.method} truncation to order {reduced.order} kept modes {list(reduced.retained_modes)} "
            f"and dropped lower mode(s) {list(reduced.dropped_low_modes)}: a controller designed on it "
            "does not act on them; consider reduction_method='modal'",
            DroppedModeWarning,
            stacklevel=stacklevel,
        )


def _energy_realisation(config: SmartBeamConfig):
    """The actuator → sensor channel in modal energy coordinates, modes interleaved.

    Mode ``i`` has the state ``(ω_i η_i, η̇_i)``: ``A_i = [[0, ω_i], [−ω_i, −c_i]]``, ``B_i = [0; b_i]``,
    ``C_i = [0, p_i]`` (mass-normalised modes, Rayleigh damping ``c_i = α + β ω_i²``; with several pairs
    ``b_i`` and ``p_i`` are rows, one entry per pair). ``A`` is block-diagonal; the transfer function is
    the physical model's (a similarity transform of it). Returns ``(blocks (N, 2, 2), b (N, m), p (N, m))``.
    """
    mm = full_modal_model(config)
    n = mm.w2.shape[0]
    m = mm.n_channels
    w = np.sqrt(mm.w2)
    blocks = np.zeros((n, 2, 2))
    blocks[:, 0, 1], blocks[:, 1, 0], blocks[:, 1, 1] = w, -w, -mm.c
    return blocks, np.array(mm.b[:, :m]), np.array(mm.C[:m, n:].T)


def _block_lyapunov(blocks, u) -> np.ndarray:
    """``W`` with ``A W + W Aᵀ + (e u)(e u)ᵀ = 0`` for block-diagonal ``A`` (2×2 ``blocks``) and inputs
    acting on each block's second state with weights ``u_i`` (a row: one per input): block ``(i, j)`` solves
    the 2×2 Sylvester equation ``A_i X + X A_jᵀ = −(u_i · u_j) e₂e₂ᵀ`` (a 4×4 linear system; O(N²) in
    all)."""
    u = u.reshape(u.shape[0], -1)
    n = blocks.shape[0]
    eye = np.eye(2)
    W = np.empty((2 * n, 2 * n))
    rows = max(1, 250_000 // max(n, 1))
    for i0 in range(0, n, rows):
        i1 = min(n, i0 + rows)
        Ai = blocks[i0:i1]
        # column-major vec: vec(A_i X + X A_jᵀ) = (I ⊗ A_i + A_j ⊗ I) vec(X)
        M = np.kron(eye, Ai)[:, None] + np.kron(blocks, eye)[None, :]  # (ni, n, 4, 4)
        rhs = np.zeros(M.shape[:2] + (4, 1))
        rhs[..., 3, 0] = -(u[i0:i1] @ u.T)
        X = np.linalg.solve(M, rhs)[..., 0]  # vec = [x00, x10, x01, x11]
        blk = X.reshape(i1 - i0, n, 2, 2).transpose(0, 1, 3, 2)  # (i, j, row, col)
        W[2 * i0:2 * i1] = blk.transpose(0, 2, 1, 3).reshape(2 * (i1 - i0), 2 * n)
    return 0.5 * (W + W.T)


def _square_root(W) -> np.ndarray:
    """``L`` with ``L Lᵀ = W``: Cholesky (relatively accurate here, the modal Gramians being nearly diagonal
    after scaling), the eigendecomposition where ``W`` is singular (a mode the patch cannot reach)."""
    try:
        return scipy.linalg.cholesky(W, lower=True)
    except np.linalg.LinAlgError:
        s, U = np.linalg.eigh(W)
        return U * np.sqrt(np.clip(s, 0.0, None))


@functools.lru_cache(maxsize=8)
def _balanced(config: SmartBeamConfig):
    """Square-root balancing of the actuator → sensor channel (once per configuration): the Hankel
    singular values and the factors ``(Lc, Lo, Z, Σ, Y)`` with ``Lo_ᵀ Lc = Z Σ Yᵀ``."""
    blocks, b, p = _energy_realisation(config)
    Lc = _square_root(_block_lyapunov(blocks, b))
    # observability Gramian: Aᵀ W + W A + Cᵀ C = 0, i.e. the same equation for the blocks' transposes
    Lo = _square_root(_block_lyapunov(blocks.transpose(0, 2, 1), p))
    Z, sv, Yt = np.linalg.svd(Lo.T @ Lc)
    for a in (Lc, Lo, Z, sv, Yt):
        a.setflags(write=False)
    return blocks, b, p, Lc, Lo, Z, sv, Yt


def hankel_singular_values(config: SmartBeamConfig) -> np.ndarray:
    """The Hankel singular values of the actuator → sensor channel, descending (see
    :func:`balanced_truncation`).

    Parameters
    ----------
    config : SmartBeamConfig
        The plant's configuration.

    Returns
    -------
    ndarray
    """
    return np.array(_balanced(config)[6])


def balanced_truncation(config: SmartBeamConfig, order: int = 6) -> ReducedModel:
    """Balanced truncation of the actuator→sensor channel to ``order`` states.

    The square-root method (Laub et al. 1987; Tombs & Sorensen 1987) on the modal realisation: in modal
    energy coordinates ``A`` is block-diagonal, so both Gramians come block by block from 2×2 Sylvester
    equations in O(n²) instead of the O(n³) Schur-based Lyapunov solvers (SLICOT ``ab09ad``, behind
    python-control's ``balanced_reduction``, took 16 s for 64 elements and would take hours at 256); then
    Cholesky factors ``Lc``, ``Lo``, the SVD ``Loᵀ Lc = Z Σ Yᵀ`` and the projection
    ``T_r = Lc Y_r Σ_r^{-1/2}``, ``T_l = Σ_r^{-1/2} Z_rᵀ Loᵀ``. The reduced model is the balanced
    realisation ab09ad returns, up to the sign of each state (tested against python-control).

    Parameters
    ----------
    config : SmartBeamConfig
        The plant's configuration.
    order : int, optional
        The number of states.

    Returns
    -------
    ReducedModel

    Raises
    ------
    ValueError
        If ``order`` is not an even integer in ``[2, n_states]``, or the model has no patch.
    """
    n_states = 2 * full_modal_model(config).w2.shape[0]
    check_order(order, n_states)
    blocks, b, p, Lc, Lo, Z, sv, Yt = _balanced(config)
    if not np.any(b) or not np.any(p):
        raise ValueError("balanced truncation needs a piezo patch: the configuration has none (patch=None)")
    if sv[order - 1] <= 0.0:
        raise ValueError(f"order = {order} is invalid: the channel has only "
                         f"{int(np.count_nonzero(sv > 0))} non-zero Hankel singular values")
    s = 1.0 / np.sqrt(sv[:order])
    Tr = Lc @ Yt[:order].T * s
    Tl = (Z[:, :order] * s).T @ Lo.T
    n = blocks.shape[0]
    ATr = np.einsum("iab,ibk->iak", blocks, Tr.reshape(n, 2, order)).reshape(2 * n, order)  # A T_r, blockwise
    Ar = Tl @ ATr
    Br = Tl[:, 1::2] @ b
    Cr = p.T @ Tr[1::2]
    omega, zeta = full_modes(config)
    retained, dropped = _match_modes(Ar, omega, zeta)
    out = ReducedModel(Ar, Br, Cr, np.zeros((b.shape[1], b.shape[1])), "balanced", retained, dropped, np.array(sv))
    _warn_dropped(out)
    return out


def modal_truncation(config: SmartBeamConfig, order: int = 6) -> ReducedModel:
    """Modal truncation: the ``order/2`` lowest modes, exact in modal coordinates.

    With Rayleigh damping the modes decouple: ``η̈ + 2ζω η̇ + ω² η = Φᵀ h V_a``
    and ``V_s = pᵀ Φ η̇``; the state is ``[η; η̇]`` of the kept modes.

    Parameters
    ----------
    config : SmartBeamConfig
        The plant's configuration.
    order : int, optional
        The number of states: even, in ``[2, n_states]``.

    Returns
    -------
    ReducedModel

    Raises
    ------
    ValueError
        If ``order`` is invalid.
    """
    model = assemble(config)
    check_order(order, 2 * model.n_dof)
    omega, Phi = modes(model)
    d = config.damping
    k = order // 2
    w = omega[:k]
    Phi_k = Phi[:, :k]

    P, H = sensor_actuator_matrices(model)
    m = P.shape[1]
    Ar = np.zeros((order, order))
    Ar[:k, k:] = np.eye(k)
    Ar[k:, :k] = -np.diag(w**2)
    Ar[k:, k:] = -np.diag(d.alpha + d.beta * w**2)
    Br = np.vstack([np.zeros((k, m)), Phi_k.T @ H])
    Cr = np.hstack([np.zeros((m, k)), (Phi_k.T @ P).T])
    Dr = np.zeros((m, m))
    hsv = hankel_singular_values(config) if np.any(H) and np.any(P) else np.zeros(0)
    omega_all, zeta = full_modes(config)
    retained, dropped = _match_modes(Ar, omega_all, zeta)
    return ReducedModel(Ar, Br, Cr, Dr, "modal", retained, dropped, hsv)


def reduce_model(config: SmartBeamConfig, order: int = 6, method: str = "balanced") -> ReducedModel:
    """Reduce with ``method`` in :data:`~smartbeam.runtime.config.REDUCTION_METHODS`.

    Parameters
    ----------
    config : SmartBeamConfig
        The plant's configuration.
    order : int, optional
        The number of states: even, in ``[2, n_states]``.
    method : str, optional
        ``balanced`` (default) or ``modal``.

    Returns
    -------
    ReducedModel

    Raises
    ------
    ValueError
        If ``method`` is unknown, or as the method raises.
    """
    if method == "balanced":
        return balanced_truncation(config, order)
    if method == "modal":
        return modal_truncation(config, order)
    raise ValueError(f"method = {method!r} is invalid: must be one of {', '.join(REDUCTION_METHODS)}")


def check_order(order, n_states: int) -> None:
    """Check a reduction order against the number of states of the full model.

    Parameters
    ----------
    order : int
        The reduced model's number of states.
    n_states : int
        The full model's number of states (twice its degrees of freedom).

    Raises
    ------
    ValueError
        If ``order`` is not an even integer in ``[2, n_states]`` (a bool is no integer here).
    """
    if (isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 2 or order % 2
            or order > n_states):
        raise ValueError(f"order = {order!r} is invalid: must be an even integer in [2, {n_states}]")
