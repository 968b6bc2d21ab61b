"""Sensor, actuator, state space and modal model of the smart beam (numpy only).

Inputs ``actuator_voltage`` [V] and ``tip_force`` [N]; outputs
``sensor_voltage`` [V], ``tip_displacement`` [m] and ``tip_velocity`` [m/s].
:func:`modal_model` gives the plant in mass-normalised modal coordinates, in
which Rayleigh damping decouples it exactly into one damped oscillator per
mode (what the FMU steps); the physical state space ``x = [q; q̇]`` for the
design and the analysis is :func:`smartbeam.design.statespace.state_space_matrices`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .fem import FEModel, assemble, generalized_eigh, initial_displacement

__all__ = [
    "INPUTS",
    "OUTPUTS",
    "ModalModel",
    "sensor_actuator_vectors",
    "modal_model",
    "initial_state",
]

#: Input names, in column order of ``B``.
INPUTS = ("actuator_voltage", "tip_force")
#: Output names, in row order of ``C``.
OUTPUTS = ("sensor_voltage", "tip_displacement", "tip_velocity")


def _model(config_or_model) -> FEModel:
    return config_or_model if isinstance(config_or_model, FEModel) else assemble(config_or_model)


def sensor_actuator_vectors(model: FEModel):
    """Sensor vector ``p`` (``V_s = pᵀ q̇``) and actuator vector ``h`` (``f = h V_a``).

    ``V_s = G_c e31 z b (θ̇_j − θ̇_i)`` with ``z = t_b/2 + t_p``; the actuator
    loads ``∓E_p d31 b z̄`` (``z̄ = (t_b + t_p)/2``) on ``w_i, w_j``
    (``force_pair``) or on ``θ_i, θ_j`` (``moment_pair``). Both vectors are
    zero for a bare beam; a patch end at the clamp contributes nothing.

    Parameters
    ----------
    model : FEModel

    Returns
    -------
    p, h : ndarray, shape (n_dof,)
    """
    cfg = model.config
    p = np.zeros(model.n_dof)
    h = np.zeros(model.n_dof)
    nodes = cfg.patch_nodes
    if nodes is None:
        return p, h
    i, j = nodes
    patch, beam = cfg.patch, cfg.beam
    assert patch is not None  # patch_nodes is None without a patch
    z_s = beam.thickness / 2 + patch.thickness
    z_a = (beam.thickness + patch.thickness) / 2
    sensor_gain = patch.signal_gain * patch.e31 * z_s * beam.width
    actuator_gain = patch.youngs_modulus * patch.d31 * beam.width * z_a
    dof = model.w_dof if cfg.actuator_model == "force_pair" else model.theta_dof
    for node, sign in ((i, -1.0), (j, 1.0)):
        t = model.theta_dof(node)
        if t is not None:
            p[t] += sign * sensor_gain
        d = dof(node)
        if d is not None:
            h[d] += sign * actuator_gain
    return p, h


def tip_vector(model: FEModel) -> np.ndarray:
    """The unit vector ``e_tip`` of the tip displacement DOF (the tip force's load vector).

    Parameters
    ----------
    model : FEModel

    Returns
    -------
    ndarray, shape (n_dof,)
    """
    e = np.zeros(model.n_dof)
    e[model.tip_dof] = 1.0
    return e


@dataclass(frozen=True)
class ModalModel:
    """The plant in mass-normalised modal coordinates ``q = Φ η``.

    With ``K φ = ω² M φ``, ``Φᵀ M Φ = I`` and ``C = αM + βK`` each mode is

        ``η̈_i + c_i η̇_i + ω_i² η_i = b_iᵀ [V_a, F_tip]``,   ``c_i = α + β ω_i²``,

    exactly (Rayleigh damping is classical). The modal state is ``[η; η̇]``.

    Attributes
    ----------
    Phi : ndarray (n_dof, n_dof)
        Mode shapes (columns), ascending frequency.
    w2, c : ndarray (n_dof,)
        ``ω²`` [1/s²] and modal damping ``c`` [1/s].
    b : ndarray (n_dof, 2)
        ``Φᵀ [h, e_tip]``.
    C : ndarray (3, 2 n_dof)
        Output matrix for the modal state (rows :data:`OUTPUTS`).
    model : FEModel
    """

    Phi: np.ndarray
    w2: np.ndarray
    c: np.ndarray
    b: np.ndarray
    C: np.ndarray
    model: FEModel

    @property
    def n_states(self) -> int:
        return 2 * self.w2.shape[0]

    def to_modal(self, x: np.ndarray) -> np.ndarray:
        """Physical ``[q; q̇]`` → modal ``[η; η̇]`` (``Φ⁻¹ = Φᵀ M``).

        Parameters
        ----------
        x : ndarray, shape (2 n_dof,)

        Returns
        -------
        ndarray, shape (2 n_dof,)
        """
        n = self.w2.shape[0]
        PtM = self.Phi.T @ self.model.M
        return np.concatenate([PtM @ x[:n], PtM @ x[n:]])

    def to_physical(self, s: np.ndarray) -> np.ndarray:
        """Modal ``[η; η̇]`` → physical ``[q; q̇]``.

        Parameters
        ----------
        s : ndarray, shape (2 n_dof,)

        Returns
        -------
        ndarray, shape (2 n_dof,)
        """
        n = self.w2.shape[0]
        return np.concatenate([self.Phi @ s[:n], self.Phi @ s[n:]])


def modal_model(config_or_model) -> ModalModel:
    """The modal form of the plant (see :class:`ModalModel`).

    Parameters
    ----------
    config_or_model : SmartBeamConfig or FEModel

    Returns
    -------
    ModalModel
    """
    model = _model(config_or_model)
    w2, Phi = generalized_eigh(model.K, model.M)
    d = model.config.damping
    c = d.alpha + d.beta * w2
    n = model.n_dof
    p, h = sensor_actuator_vectors(model)
    b = Phi.T @ np.column_stack([h, tip_vector(model)])
    Cm = np.zeros((3, 2 * n))
    Cm[0, n:] = p @ Phi
    Cm[1, :n] = Phi[model.tip_dof]
    Cm[2, n:] = Phi[model.tip_dof]
    return ModalModel(Phi, w2, c, b, Cm, model)


def initial_state(config_or_model) -> np.ndarray:
    """Reference initial state ``[q0; 0]`` (static tip-load shape, ``w_tip = w0``).

    Parameters
    ----------
    config_or_model : SmartBeamConfig, FEModel or ModalModel

    Returns
    -------
    ndarray, shape (2 n_dof,)
        The physical state ``[q; q̇]``.
    """
    model = getattr(config_or_model, "model", None)
    model = model if isinstance(model, FEModel) else _model(config_or_model)
    return np.concatenate([initial_displacement(model), np.zeros(model.n_dof)])
