"""Euler–Bernoulli finite elements of the smart beam.

Two-node Hermite cubic elements with DOFs ``(w, θ)`` per node, consistent
mass, assembled in one vectorised scatter, clamped at node 0, with Rayleigh
damping; undamped modes from the generalised symmetric eigenproblem
``K φ = ω² M φ`` (Cholesky of ``M``, then ``eigh``). numpy only: this module
runs inside the FMUs.

References
----------
.. [1] J. S. Przemieniecki, *Theory of Matrix Structural Analysis*,
   McGraw-Hill, 1968 (beam stiffness and consistent-mass matrices; the
   reference study prints ``ρA/420`` without the element length and
   misprints entries of the stiffness matrix).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import SmartBeamConfig

__all__ = [
    "FEModel",
    "element_matrices",
    "assemble",
    "natural_frequencies",
    "modes",
    "static_deflection",
    "generalized_eigh",
    "initial_displacement",
]


def element_matrices(length: float, bending_stiffness: np.ndarray, mass_per_length: np.ndarray):
    """Stiffness and consistent-mass matrices of Hermite beam elements.

    Parameters
    ----------
    length : float
        Element length ``l`` [m] (all elements equal).
    bending_stiffness, mass_per_length : array_like, shape (n,)
        ``EI`` [N m²] and ``ρA`` [kg/m] of each element.

    Returns
    -------
    K_e, M_e : ndarray, shape (n, 4, 4)
    """
    l = float(length)
    EI = np.asarray(bending_stiffness, dtype=float)
    rhoA = np.asarray(mass_per_length, dtype=float)
    k = np.array(
        [
            [12, 6 * l, -12, 6 * l],
            [6 * l, 4 * l**2, -6 * l, 2 * l**2],
            [-12, -6 * l, 12, -6 * l],
            [6 * l, 2 * l**2, -6 * l, 4 * l**2],
        ]
    ) / l**3
    m = np.array(
        [
            [156, 22 * l, 54, -13 * l],
            [22 * l, 4 * l**2, 13 * l, -3 * l**2],
            [54, 13 * l, 156, -22 * l],
            [-13 * l, -3 * l**2, -22 * l, 4 * l**2],
        ]
    ) * (l / 420.0)
    return EI[:, None, None] * k, rhoA[:, None, None] * m


@dataclass(frozen=True)
class FEModel:
    """Assembled, clamped finite-element model.

    Parameters
    ----------
    config : SmartBeamConfig
        The configuration the model was assembled from.
    M, K, C, M_free, x_nodes, is_piezo : ndarray
        As the attributes.

    Attributes
    ----------
    M, K, C : ndarray, shape (n_dof, n_dof)
        Mass [kg], stiffness [N/m] and Rayleigh damping matrices on the free DOFs
        ``[w_1, θ_1, …, w_n, θ_n]`` (node 0 is clamped).
    M_free : ndarray
        Mass matrix of the unclamped model (all ``2 (n_e + 1)`` DOFs).
    x_nodes : ndarray
        Node coordinates [m], node 0 at the clamp.
    is_piezo : ndarray of bool
        Which elements are sandwich (piezo) elements.
    """

    config: SmartBeamConfig
    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    M_free: np.ndarray
    x_nodes: np.ndarray
    is_piezo: np.ndarray

    @property
    def n_dof(self) -> int:
        return self.M.shape[0]

    @property
    def tip_dof(self) -> int:
        """Index of the tip's transverse displacement among the free DOFs."""
        return self.n_dof - 2

    @staticmethod
    def w_dof(node: int) -> int | None:
        """Free-DOF index of node ``node``'s displacement (None at the clamp).

        Parameters
        ----------
        node : int
            Node index, 0 at the clamp.

        Returns
        -------
        int or None
        """
        return None if node == 0 else 2 * node - 2

    @staticmethod
    def theta_dof(node: int) -> int | None:
        """Free-DOF index of node ``node``'s rotation (None at the clamp).

        Parameters
        ----------
        node : int
            Node index, 0 at the clamp.

        Returns
        -------
        int or None
        """
        return None if node == 0 else 2 * node - 1


def _element_properties(config: SmartBeamConfig):
    n = config.mesh.n_elements
    beam = config.beam
    EI = np.full(n, beam.bending_stiffness)
    rhoA = np.full(n, beam.mass_per_length)
    is_piezo = np.zeros(n, dtype=bool)
    tb, b = beam.thickness, beam.width
    for p, (i, j) in zip(config.patches, config.pair_nodes):
        tp = p.thickness
        I_p = b * tp**3 / 12.0 + b * tp * ((tp + tb) / 2.0) ** 2
        is_piezo[i:j] = True
        EI[i:j] = beam.bending_stiffness + 2.0 * p.youngs_modulus * I_p
        rhoA[i:j] = b * (beam.density * tb + 2.0 * p.density * tp)
    return EI, rhoA, is_piezo


def assemble(config: SmartBeamConfig) -> FEModel:
    """Assemble ``M``, ``K``, ``C`` of the clamped beam (vectorised, no per-element loop).

    Parameters
    ----------
    config : SmartBeamConfig

    Returns
    -------
    FEModel
    """
    n = config.mesh.n_elements
    EI, rhoA, is_piezo = _element_properties(config)
    Ke, Me = element_matrices(config.element_length, EI, rhoA)
    n_all = 2 * (n + 1)
    dofs = 2 * np.arange(n)[:, None] + np.arange(4)[None, :]  # (n, 4) global DOFs of each element
    rows = np.broadcast_to(dofs[:, :, None], (n, 4, 4)).ravel()
    cols = np.broadcast_to(dofs[:, None, :], (n, 4, 4)).ravel()
    K_all = np.zeros((n_all, n_all))
    M_all = np.zeros((n_all, n_all))
    np.add.at(K_all, (rows, cols), Ke.ravel())
    np.add.at(M_all, (rows, cols), Me.ravel())
    K = K_all[2:, 2:].copy()
    M = M_all[2:, 2:].copy()
    C = config.damping.alpha * M + config.damping.beta * K
    x_nodes = np.linspace(0.0, config.beam.length, n + 1)
    return FEModel(config, M, K, C, M_all, x_nodes, is_piezo)


def generalized_eigh(K: np.ndarray, M: np.ndarray, eigvals_only: bool = False):
    """Eigenpairs of ``K φ = λ M φ`` for symmetric ``K`` and positive definite ``M``, ascending.

    ``M = L Lᵀ`` (Cholesky); the standard problem ``L⁻¹ K L⁻ᵀ v = λ v`` is
    solved by ``numpy.linalg.eigh`` and ``φ = L⁻ᵀ v``, so that ``Φᵀ M Φ = I``
    to round-off (the reduction LAPACK's ``sygvd`` makes, which scipy calls).
    Its eigenvalues carry an absolute error of order ``ε λ_max``: relative
    errors of the lowest ones grow with the mesh (against a 40-digit solve:
    3e-13 for the first at 4 elements, 1e-10 at 16, 1e-8 at 64), below the
    discretisation error of the mesh itself.

    Parameters
    ----------
    K : ndarray, shape (n, n)
        Symmetric matrix.
    M : ndarray, shape (n, n)
        Symmetric positive definite matrix.
    eigvals_only : bool, optional
        Return the eigenvalues only.

    Returns
    -------
    lam : ndarray, shape (n,)
        Eigenvalues, ascending.
    Phi : ndarray, shape (n, n)
        The M-normalised eigenvectors as columns (not returned with ``eigvals_only``).
    """
    L = np.linalg.cholesky(M)
    Y = np.linalg.solve(L, K)            # L⁻¹ K
    S = np.linalg.solve(L, Y.T)          # L⁻¹ K L⁻ᵀ (K symmetric)
    S = 0.5 * (S + S.T)
    if eigvals_only:
        return np.linalg.eigvalsh(S)
    lam, V = np.linalg.eigh(S)
    return lam, np.linalg.solve(L.T, V)


def modes(model: FEModel):
    """Undamped modes: angular frequencies [rad/s] ascending and mass-normalised shapes.

    Parameters
    ----------
    model : FEModel

    Returns
    -------
    omega : ndarray, shape (n_dof,)
    Phi : ndarray, shape (n_dof, n_dof)
        Columns are mode shapes with ``Φᵀ M Φ = I``.
    """
    lam, Phi = generalized_eigh(model.K, model.M)
    return np.sqrt(np.clip(lam, 0.0, None)), Phi


def natural_frequencies(config_or_model, count: int | None = None) -> np.ndarray:
    """Natural frequencies [Hz], ascending (the first ``count`` if given).

    Parameters
    ----------
    config_or_model : SmartBeamConfig or FEModel
        A configuration is assembled first (:func:`assemble`).
    count : int, optional
        How many of the lowest to return (default all).

    Returns
    -------
    ndarray
        Frequencies [Hz], ascending.
    """
    model = config_or_model if isinstance(config_or_model, FEModel) else assemble(config_or_model)
    lam = generalized_eigh(model.K, model.M, eigvals_only=True)
    f = np.sqrt(np.clip(lam, 0.0, None)) / (2 * np.pi)
    return f if count is None else f[:count]


def static_deflection(model: FEModel, tip_force: float = 1.0) -> np.ndarray:
    """Static DOF vector ``q = K⁻¹ e_tip P`` under a tip force ``P`` [N].

    Parameters
    ----------
    model : FEModel
    tip_force : float, optional
        The tip force ``P`` [N] (default 1).

    Returns
    -------
    ndarray, shape (n_dof,)
        The static DOF vector ``q``.
    """
    f = np.zeros(model.n_dof)
    f[model.tip_dof] = tip_force
    L = np.linalg.cholesky(model.K)
    return np.linalg.solve(L.T, np.linalg.solve(L, f))


def initial_displacement(model: FEModel) -> np.ndarray:
    """Reference initial DOFs: the static tip-load shape scaled to ``w_tip(0) = w0``.

    Parameters
    ----------
    model : FEModel
        Its configuration's experiment gives ``w0``.

    Returns
    -------
    ndarray, shape (n_dof,)
    """
    q = static_deflection(model, 1.0)
    return q * (model.config.experiment.initial_tip_displacement / q[model.tip_dof])
