"""The physical state space of the plant, as matrices and as a python-control
object, and the ZOH the design uses (scipy).

``ẋ = A x + B u``, ``y = C x + D u`` with ``x = [q; q̇]``::

    A = [[0, I], [−M⁻¹K, −M⁻¹C]],   B = [[0, 0], [M⁻¹h, M⁻¹e_tip]],
    C = [[0, pᵀ], [e_tipᵀ, 0], [0, e_tipᵀ]],   D = 0.

:func:`zoh` (Van Loan's augmented matrix exponential, scipy ``expm``)
discretises the reduced design models and, in the analysis, the full
physical state space; the FMUs step the plant with the closed-form modal ZOH
of :mod:`smartbeam.runtime.zoh` instead.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..runtime.fem import FEModel, assemble
from ..runtime.model import INPUTS, OUTPUTS, sensor_actuator_vectors, tip_vector

__all__ = ["StateSpaceMatrices", "state_space_matrices", "state_space", "zoh", "INPUTS", "OUTPUTS"]


@dataclass(frozen=True)
class StateSpaceMatrices:
    """``ẋ = A x + B u``, ``y = C x + D u`` with ``x = [q; q̇]``.

    Inputs :data:`INPUTS`, outputs :data:`OUTPUTS`.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    model: FEModel

    @property
    def n_states(self) -> int:
        return self.A.shape[0]


def state_space_matrices(config_or_model) -> StateSpaceMatrices:
    """The continuous-time state space (Cholesky solves with ``M``, no explicit inverse)."""
    model = config_or_model if isinstance(config_or_model, FEModel) else assemble(config_or_model)
    n = model.n_dof
    p, h = sensor_actuator_vectors(model)
    L = np.linalg.cholesky(model.M)
    rhs = np.column_stack([model.K, model.C, h, tip_vector(model)])
    sol = np.linalg.solve(L.T, np.linalg.solve(L, rhs))
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -sol[:, :n]
    A[n:, n:] = -sol[:, n : 2 * n]
    B = np.zeros((2 * n, 2))
    B[n:, :] = sol[:, 2 * n :]
    C = np.zeros((3, 2 * n))
    C[0, n:] = p
    C[1, model.tip_dof] = 1.0
    C[2, n + model.tip_dof] = 1.0
    D = np.zeros((3, 2))
    return StateSpaceMatrices(A, B, C, D, model)




def state_space(config_or_model):
    """The full model as a ``control.StateSpace`` with named inputs, outputs and states."""
    import control

    m = config_or_model if isinstance(config_or_model, StateSpaceMatrices) else state_space_matrices(config_or_model)
    n = m.model.n_dof
    states = [f"q{k}" for k in range(n)] + [f"qdot{k}" for k in range(n)]
    return control.ss(m.A, m.B, m.C, m.D, inputs=list(INPUTS), outputs=list(OUTPUTS), states=states, name="smartbeam")


def zoh(A: np.ndarray, B: np.ndarray, dt: float):
    """Exact zero-order-hold discretisation ``Φ = e^{A dt}``, ``Γ = ∫₀^dt e^{As} ds B``.

    One matrix exponential of the augmented matrix ``[[A, B], [0, 0]] dt``
    (Van Loan), with scipy's Padé/scaling-squaring ``expm``.
    """
    n, m = B.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = A
    aug[:n, n:] = B
    E = scipy.linalg.expm(aug * dt)
    return E[:n, :n].copy(), E[:n, n:].copy()
