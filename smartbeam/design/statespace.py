"""The physical state space of the plant, as matrices and as a python-control
object, and the ZOH the design uses (scipy).

``ẋ = A x + B u``, ``y = C x + D u`` with ``x = [q; q̇]``::

    A = [[0, I], [−M⁻¹K, −M⁻¹C]],   B = [[0, 0, 0], [M⁻¹h, M⁻¹e_tip, −M⁻¹m_f]],
    C = [[0, pᵀ], [e_tipᵀ, 0], [0, e_tipᵀ], [−m_fᵀ A₂], [−n_fᵀ A₂]],

with inputs :data:`INPUTS` (the base acceleration loads the beam with
``−m_f a_b``, :class:`~smartbeam.runtime.model.ClampInertia`) and outputs
:data:`OUTPUTS` then the loads on the support: ``clamp_force = −(m a_b + m_fᵀ q̈
− F_tip)`` and ``clamp_moment = −(S a_b + n_fᵀ q̈ − L F_tip − μ V_a)``, with ``q̈ =
A₂ x + B₂ u`` (the lower halves), which puts the feedthrough into ``D``. These
are formed from the physical matrices, apart from the modal form's
:attr:`~smartbeam.runtime.model.ModalModel.C_clamp` that the FMUs use.
With ``p`` sensor/actuator pairs ``h`` and ``p`` become ``H = [h_1 … h_p]``
and ``P``: one actuator column and one sensor row per pair, first
(:func:`~smartbeam.runtime.model.input_names`), and ``μ`` a row of the pairs'
actuator moments.

:func:`zoh` (Van Loan's augmented matrix exponential, scipy ``expm``)
discretises the reduced design models and, in the analysis, the full
physical state space; the FMUs step the plant with the closed-form modal ZOH
of :mod:`smartbeam.runtime.zoh` instead.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg

from ..runtime.fem import FEModel, assemble
from ..runtime.model import (CLAMP_OUTPUTS, INPUTS, ModalModel, clamp_inertia, input_names, modal_model,
                             output_names, sensor_actuator_matrices, tip_vector)
from ..runtime.model import OUTPUTS as STATE_OUTPUTS
from ..runtime.zoh import modal_zoh

#: The state space's outputs, in row order of ``C``: the state's outputs, then the loads on the support.
OUTPUTS = STATE_OUTPUTS + CLAMP_OUTPUTS

__all__ = ["StateSpaceMatrices", "state_space_matrices", "state_space", "zoh", "INPUTS", "OUTPUTS",
           "SampledPlant", "sampled_plant", "full_modal_model"]


@dataclass(frozen=True)
class StateSpaceMatrices:
    """``ẋ = A x + B u``, ``y = C x + D u`` with ``x = [q; q̇]``.

    Inputs :data:`INPUTS`, outputs :data:`OUTPUTS` (for ``p`` pairs: per pair an actuator column and a
    sensor row, :attr:`input_names`, :attr:`output_names`).

    Parameters
    ----------
    A, B, C, D : ndarray
        The matrices.
    model : FEModel
        The finite-element model they come from.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    model: FEModel

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_channels(self) -> int:
        """The actuator columns (and sensor rows) ``m``: one per pair, one for a bare beam."""
        return self.B.shape[1] - 2

    @property
    def input_names(self) -> tuple[str, ...]:
        return input_names(self.model.config.n_pairs)

    @property
    def output_names(self) -> tuple[str, ...]:
        return output_names(self.model.config.n_pairs) + CLAMP_OUTPUTS


def state_space_matrices(config_or_model) -> StateSpaceMatrices:
    """The continuous-time state space (Cholesky solves with ``M``, no explicit inverse).

    Parameters
    ----------
    config_or_model : SmartBeamConfig or FEModel

    Returns
    -------
    StateSpaceMatrices
    """
    model = config_or_model if isinstance(config_or_model, FEModel) else assemble(config_or_model)
    n = model.n_dof
    P, H = sensor_actuator_matrices(model)
    m = P.shape[1]
    L = np.linalg.cholesky(model.M)
    inertia = clamp_inertia(model)
    rhs = np.column_stack([model.K, model.C, H, tip_vector(model), -inertia.m_f])
    sol = np.linalg.solve(L.T, np.linalg.solve(L, rhs))
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -sol[:, :n]
    A[n:, n:] = -sol[:, n : 2 * n]
    B = np.zeros((2 * n, m + 2))
    B[n:, :] = sol[:, 2 * n :]
    C = np.zeros((m + 4, 2 * n))
    C[:m, n:] = P.T
    C[m, model.tip_dof] = 1.0
    C[m + 1, n + model.tip_dof] = 1.0
    D = np.zeros((m + 4, m + 2))
    length = float(model.x_nodes[-1])
    C[m + 2] = -inertia.m_f @ A[n:]
    D[m + 2] = -inertia.m_f @ B[n:] - np.concatenate([np.zeros(m), [-1.0, inertia.mass]])
    C[m + 3] = -inertia.n_f @ A[n:]
    D[m + 3] = -inertia.n_f @ B[n:] - np.concatenate([-inertia.actuator_moments, [-length, inertia.first_moment]])
    return StateSpaceMatrices(A, B, C, D, model)




def state_space(config_or_model):
    """The full model as a ``control.StateSpace`` with named inputs, outputs and states.

    Parameters
    ----------
    config_or_model : SmartBeamConfig, FEModel or StateSpaceMatrices

    Returns
    -------
    control.StateSpace
    """
    m = config_or_model if isinstance(config_or_model, StateSpaceMatrices) else state_space_matrices(config_or_model)
    n = m.model.n_dof
    states = [f"q{k}" for k in range(n)] + [f"qdot{k}" for k in range(n)]
    return control.ss(m.A, m.B, m.C, m.D, inputs=list(m.input_names), outputs=list(m.output_names), states=states,
                      name="smartbeam")


def zoh(A: np.ndarray, B: np.ndarray, dt: float):
    """Exact zero-order-hold discretisation ``Φ = e^{A dt}``, ``Γ = ∫₀^dt e^{As} ds B``.

    One matrix exponential of the augmented matrix ``[[A, B], [0, 0]] dt``
    (Van Loan), with scipy's Padé/scaling-squaring ``expm``.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    dt : float
        The sample period [s].

    Returns
    -------
    Phi : ndarray, shape (n, n)
    Gamma : ndarray, shape (n, m)
    """
    n, m = B.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = A
    aug[:n, n:] = B
    E = scipy.linalg.expm(aug * dt)
    return E[:n, :n].copy(), E[:n, n:].copy()


# --- the full plant, once per build ------------------------------------------------------------------------

def _frozen(*arrays):
    for a in arrays:
        a.setflags(write=False)


@functools.lru_cache(maxsize=8)
def full_modal_model(config) -> ModalModel:
    """The modal form of ``config``'s plant (:func:`smartbeam.runtime.model.modal_model`), computed once per
    configuration and shared by every design step (its arrays are read-only)."""
    mm = modal_model(config)
    _frozen(mm.Phi, mm.w2, mm.c, mm.b, mm.C)
    return mm


@dataclass(frozen=True)
class SampledPlant:
    """The full plant's actuator → sensor channel sampled with zero-order hold at ``sample_period``.

    In the modal coordinates ``[η; η̇]`` of :class:`~smartbeam.runtime.model.ModalModel`, with each
    mode's exact 2×2 ZOH in closed form (:func:`smartbeam.runtime.zoh.modal_zoh`, the FMU's own): ``Phi``
    is block-diagonal up to the ordering of the states, so the frequency response costs O(n) per point.
    Every stability check, gain interval and margin of a build uses this one object
    (:func:`sampled_plant`).

    Parameters
    ----------
    sample_period : float
        [s].
    Phi : ndarray, shape (2N, 2N)
    Gamma : ndarray, shape (2N, m)
        Of the actuator voltage(s), one column per pair.
    C : ndarray, shape (m, 2N)
        Of the sensor voltage(s), one row per pair.
    Eq, Ev : ndarray, shape (2, N)
        Each mode's columns of ``Phi`` acting on ``η`` and on ``η̇``.
    Gamma_base : ndarray, shape (2N, 1)
        Of the base acceleration (the mounted beam).
    """

    sample_period: float
    Phi: np.ndarray  # (2N, 2N)
    Gamma: np.ndarray  # (2N, m): actuator voltage(s)
    C: np.ndarray  # (m, 2N): sensor voltage(s)
    Eq: np.ndarray  # (2, N): each mode's Φ column acting on η
    Ev: np.ndarray  # (2, N): ... on η̇
    Gamma_base: np.ndarray  # (2N, 1): base acceleration

    def frequency_response(self, theta) -> np.ndarray:
        """``C (e^{jθ} I − Φ)⁻¹ Γ`` at the normalised frequencies ``theta = ω T`` [rad] (mode by mode).

        Parameters
        ----------
        theta : array_like
            ``ω T`` [rad].

        Returns
        -------
        ndarray of complex
            Of the shape of ``theta``.

        Raises
        ------
        ValueError
            For a plant of several pairs (the channel is then a matrix).
        """
        if self.Gamma.shape[1] != 1:
            raise ValueError(f"frequency_response is of one pair's channel: the plant has {self.Gamma.shape[1]}")
        theta = np.asarray(theta, dtype=float)
        n = self.Eq.shape[1]
        a, c, b, d = self.Eq[0], self.Eq[1], self.Ev[0], self.Ev[1]  # Φ_i = [[a, b], [c, d]]
        g0, g1 = self.Gamma[:n, 0], self.Gamma[n:, 0]
        cs = self.C[0, n:]  # the sensor sees η̇ only
        out = np.empty(theta.shape, dtype=complex)
        flat = theta.reshape(-1)
        res = out.reshape(-1)
        chunk = max(1, 2_000_000 // max(n, 1))
        for k in range(0, flat.size, chunk):
            z = np.exp(1j * flat[k:k + chunk])[:, None]
            det = (z - a) * (z - d) - b * c
            # second row of (zI − Φ_i)⁻¹ = [c, z − a] / det, applied to Γ_i, seen through cs_i
            res[k:k + chunk] = ((c * g0 + (z - a) * g1) * cs / det).sum(axis=1)
        return out


@functools.lru_cache(maxsize=8)
def sampled_plant(config, sample_period: float) -> SampledPlant:
    """The :class:`SampledPlant` of ``config`` at ``sample_period`` [s], computed once and cached."""
    mm = full_modal_model(config)
    m = mm.n_channels
    cols = np.column_stack([mm.b[:, :m], mm.b[:, -1]])  # actuators, base acceleration
    Eq, Ev, Gam2 = modal_zoh(mm.w2, mm.c, cols, float(sample_period))
    Gam, Gam_base = Gam2[:, :m].copy(), Gam2[:, m:].copy()
    n = Eq.shape[1]
    i = np.arange(n)
    Phi = np.zeros((2 * n, 2 * n))
    Phi[i, i], Phi[n + i, i], Phi[i, n + i], Phi[n + i, n + i] = Eq[0], Eq[1], Ev[0], Ev[1]
    C = np.array(mm.C[:m, :])
    _frozen(Phi, Gam, C, Eq, Ev, Gam_base)
    return SampledPlant(float(sample_period), Phi, Gam, C, Eq, Ev, Gam_base)
