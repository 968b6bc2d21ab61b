"""Sensor, actuator, state space and modal model of the smart beam (numpy only).

Inputs ``actuator_voltage`` [V], ``tip_force`` [N] and ``base_acceleration``
[m/s²] (the clamp's transverse acceleration); outputs ``sensor_voltage`` [V],
``tip_displacement`` [m] and ``tip_velocity`` [m/s] (relative to the clamp),
and the loads on the support ``clamp_force`` [N] and ``clamp_moment`` [N·m]
(:func:`clamp_inertia`, :class:`ModalModel`).
:func:`modal_model` gives the plant in mass-normalised modal coordinates, in
which Rayleigh damping decouples it exactly into one damped oscillator per
mode (what the FMU steps); the physical state space ``x = [q; q̇]`` for the
design and the analysis is :func:`smartbeam.design.statespace.state_space_matrices`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .fem import FEModel, assemble, generalized_eigh, initial_displacement
from .interface import per_pair_names

__all__ = [
    "INPUTS",
    "OUTPUTS",
    "input_names",
    "output_names",
    "n_channels",
    "sensor_actuator_matrices",
    "ModalModel",
    "CLAMP_OUTPUTS",
    "sensor_actuator_vectors",
    "ClampInertia",
    "clamp_inertia",
    "modal_model",
    "initial_state",
]

#: Input names, in column order of ``B``.
INPUTS = ("actuator_voltage", "tip_force", "base_acceleration")
#: Output names, in row order of ``C`` (the outputs of the state alone).
OUTPUTS = ("sensor_voltage", "tip_displacement", "tip_velocity")
#: The clamp's loads on the support, in row order of ``C_clamp`` and ``D_clamp`` (they depend on the inputs too).
CLAMP_OUTPUTS = ("clamp_force", "clamp_moment")


def _model(config_or_model) -> FEModel:
    return config_or_model if isinstance(config_or_model, FEModel) else assemble(config_or_model)


def _patch_gains(model: FEModel, patch=None):
    cfg = model.config
    beam = cfg.beam
    patch = cfg.patches[0] if patch is None else patch
    z_s = beam.thickness / 2 + patch.thickness
    z_a = (beam.thickness + patch.thickness) / 2
    return patch.signal_gain * patch.e31 * z_s * beam.width, patch.youngs_modulus * patch.d31 * beam.width * z_a


def n_channels(config) -> int:
    """The number of actuator columns and sensor rows of the models: one per pair, one (zero) for a bare beam.

    Parameters
    ----------
    config : SmartBeamConfig

    Returns
    -------
    int
    """
    return max(config.n_pairs, 1)


def input_names(n_pairs: int = 1) -> tuple[str, ...]:
    """The inputs, in column order of ``B``: per pair ``actuator_voltage[k]`` (``actuator_voltage`` for one
    pair or none), then ``tip_force`` and ``base_acceleration`` (:data:`INPUTS` for one pair).

    Parameters
    ----------
    n_pairs : int
        The number of sensor/actuator pairs.

    Returns
    -------
    tuple of str
    """
    return per_pair_names("actuator_voltage", n_pairs) + INPUTS[1:]


def output_names(n_pairs: int = 1) -> tuple[str, ...]:
    """The state's outputs, in row order of ``C``: per pair ``sensor_voltage[k]``, then the tip's
    displacement and velocity (:data:`OUTPUTS` for one pair).

    Parameters
    ----------
    n_pairs : int
        The number of sensor/actuator pairs.

    Returns
    -------
    tuple of str
    """
    return per_pair_names("sensor_voltage", n_pairs) + OUTPUTS[1:]


def sensor_actuator_matrices(model: FEModel):
    """Per pair ``k``, the sensor vector ``p_k`` (``V_s,k = p_kᵀ q̇``) and the actuator vector ``h_k``
    (``f = Σ h_k V_a,k``), as the columns of ``P`` and ``H``.

    Each pair is :func:`sensor_actuator_vectors`'s on its own patch (nodes ``i_k, j_k``, its own piezo
    data). A bare beam has one zero column each.

    Parameters
    ----------
    model : FEModel

    Returns
    -------
    P, H : ndarray, shape (n_dof, max(n_pairs, 1))
    """
    cfg = model.config
    m = n_channels(cfg)
    P = np.zeros((model.n_dof, m))
    H = np.zeros((model.n_dof, m))
    dof = model.w_dof if cfg.actuator_model == "force_pair" else model.theta_dof
    for k, (patch, (i, j)) in enumerate(zip(cfg.patches, cfg.pair_nodes)):
        sensor_gain, actuator_gain = _patch_gains(model, patch)
        for node, sign in ((i, -1.0), (j, 1.0)):
            t = model.theta_dof(node)
            if t is not None:
                P[t, k] += sign * sensor_gain
            d = dof(node)
            if d is not None:
                H[d, k] += sign * actuator_gain
    return P, H


def sensor_actuator_vectors(model: FEModel):
    """Sensor vector ``p`` (``V_s = pᵀ q̇``) and actuator vector ``h`` (``f = h V_a``) of the one pair.

    ``V_s = G_c e31 z b (θ̇_j − θ̇_i)`` with ``z = t_b/2 + t_p``; the actuator
    loads ``∓E_p d31 b z̄`` (``z̄ = (t_b + t_p)/2``) on ``w_i, w_j``
    (``force_pair``) or on ``θ_i, θ_j`` (``moment_pair``). Both vectors are
    zero for a bare beam; a patch end at the clamp contributes nothing.
    Several pairs: :func:`sensor_actuator_matrices`.

    Parameters
    ----------
    model : FEModel

    Returns
    -------
    p, h : ndarray, shape (n_dof,)

    Raises
    ------
    ValueError
        If the beam has more than one pair.
    """
    if model.config.n_pairs > 1:
        raise ValueError(f"the beam has {model.config.n_pairs} sensor/actuator pairs: use "
                         "sensor_actuator_matrices")
    P, H = sensor_actuator_matrices(model)
    return P[:, 0], H[:, 0]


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
class ClampInertia:
    """The beam's inertia as the moving clamp sees it (consistent mass, all DOFs).

    With ``r`` the rigid translation (``w = 1``, ``θ = 0`` at every node) and
    ``s`` the rigid rotation about the clamp (``w = x``, ``θ = 1``), both exact
    in the Hermite interpolation, and ``M_all`` the unclamped mass matrix:

    Attributes
    ----------
    mass : float
        ``rᵀ M_all r = ∫ ρA dx`` [kg], the beam's total mass.
    first_moment : float
        ``rᵀ M_all s = ∫ ρA x dx`` [kg m], its first moment about the clamp.
    m_f, n_f : ndarray, shape (n_dof,)
        ``(M_all r)`` and ``(M_all s)`` on the free DOFs: the transverse momentum is
        ``P = mass v_b + m_fᵀ q̇`` and the angular momentum about the clamp
        ``H = first_moment v_b + n_fᵀ q̇``; a base acceleration ``a_b`` loads the
        free DOFs with ``−m_f a_b`` (the consistent load of ``−ρA a_b``).
    actuator_moments : ndarray, shape (p,)
        Per pair (``p`` of them, one for a beam without a pair), the net moment of the actuator's loads
        per volt [N m/V] about any point:
        ``E_p d31 b z̄ (x_j − x_i)`` for ``force_pair`` (its two equal and opposite
        transverse forces are not self-equilibrated in moment, so the clamp must
        react it), 0 for ``moment_pair``. Their net force is zero in both models.
    """

    mass: float
    first_moment: float
    m_f: np.ndarray
    n_f: np.ndarray
    actuator_moments: np.ndarray

    @property
    def actuator_moment(self) -> float:
        """The one pair's net actuator moment per volt [N m/V] (0 for a bare beam)."""
        if self.actuator_moments.shape[0] > 1:
            raise ValueError("the beam has several sensor/actuator pairs: use actuator_moments")
        return float(self.actuator_moments[0])


def clamp_inertia(model: FEModel) -> ClampInertia:
    """The beam's :class:`ClampInertia`.

    Parameters
    ----------
    model : FEModel

    Returns
    -------
    ClampInertia
    """
    n_all = model.M_free.shape[0]
    x = np.repeat(model.x_nodes, 2)
    r = np.zeros(n_all)
    r[0::2] = 1.0
    s = np.where(np.arange(n_all) % 2 == 0, x, 1.0)
    Mr, Ms = model.M_free @ r, model.M_free @ s
    cfg = model.config
    moments = np.zeros(n_channels(cfg))
    if cfg.actuator_model == "force_pair":
        for k, (patch, (i, j)) in enumerate(zip(cfg.patches, cfg.pair_nodes)):
            moments[k] = _patch_gains(model, patch)[1] * float(model.x_nodes[j] - model.x_nodes[i])
    return ClampInertia(float(r @ Mr), float(s @ Mr), Mr[2:].copy(), Ms[2:].copy(), moments)


@dataclass(frozen=True)
class ModalModel:
    """The plant in mass-normalised modal coordinates ``q = Φ η``.

    With ``K φ = ω² M φ``, ``Φᵀ M Φ = I`` and ``C = αM + βK`` each mode is

        ``η̈_i + c_i η̇_i + ω_i² η_i = b_iᵀ [V_a, F_tip, a_b]``,   ``c_i = α + β ω_i²``,

    exactly (Rayleigh damping is classical). The modal state is ``[η; η̇]``;
    ``q`` is the displacement relative to the clamp, which moves with the base
    acceleration ``a_b`` (its load on mode ``i`` is ``−l_i a_b``,
    ``l = Φᵀ m_f``, :class:`ClampInertia`; ``l_i²`` is the mode's effective
    mass).

    The loads on the support, ``[clamp_force, clamp_moment] = C_clamp [η; η̇] +
    D_clamp [V_a, F_tip, a_b]``, close the beam's momentum balances: the
    support's force on the beam is ``R = dP/dt − F_tip`` and its moment about
    the clamp ``M_c = dH/dt − L F_tip − μ V_a`` (``μ``: the actuator's net moment),
    and the loads on the support are ``−R`` and ``−M_c`` (force positive along
    ``w``, moment positive in the sense of ``θ``). With ``η̈`` from the modal
    equations,

        ``clamp_force = lᵀ(c∘η̇ + ω²∘η) − (m − lᵀl) a_b − lᵀb_act V_a − (lᵀb_tip − 1) F_tip``

    and the moment alike with ``k = Φᵀ n_f``, the first moment and ``L``. The
    damping forces act between the beam and its support (the model's frame
    is the clamp's), so the beam and the support together conserve momentum.
    ``m − lᵀl`` is the direct feedthrough of ``a_b``: the clamp node's mass
    condensed, ``M_00 − M_0fᵀ M⁻¹ M_0f`` (:attr:`clamp_mass`).

    Attributes
    ----------
    Phi : ndarray (n_dof, n_dof)
        Mode shapes (columns), ascending frequency.
    w2, c : ndarray (n_dof,)
        ``ω²`` [1/s²] and modal damping ``c`` [1/s].
    b : ndarray (n_dof, m + 2)
        ``Φᵀ [h_1 … h_m, e_tip, −m_f]`` (columns :func:`input_names`: :data:`INPUTS` for one pair;
        ``m`` = :attr:`n_channels`).
    C : ndarray (m + 2, 2 n_dof)
        Output matrix for the modal state (rows :func:`output_names`: :data:`OUTPUTS` for one pair).
    model : FEModel
    C_clamp : ndarray (2, 2 n_dof)
        The loads on the support from the modal state (rows :data:`CLAMP_OUTPUTS`).
    D_clamp : ndarray (2, m + 2)
        Their direct feedthrough of the inputs.
    l_force, l_moment : ndarray (n_dof,)
        ``l = Φᵀ m_f`` and ``k = Φᵀ n_f``: each mode's share of the transverse and the angular momentum.
    inertia : ClampInertia
    """

    Phi: np.ndarray
    w2: np.ndarray
    c: np.ndarray
    b: np.ndarray
    C: np.ndarray
    model: FEModel
    C_clamp: np.ndarray
    D_clamp: np.ndarray
    l_force: np.ndarray
    l_moment: np.ndarray
    inertia: ClampInertia

    @property
    def clamp_mass(self) -> float:
        """The direct feedthrough mass [kg]: ``clamp_force = (terms without a_b) − clamp_mass a_b``."""
        return float(-self.D_clamp[0, -1])

    @property
    def n_channels(self) -> int:
        """``m``: the actuator columns of :attr:`b` and the sensor rows of :attr:`C` (one per pair, one for a
        bare beam); the tip force is column ``m``, the base acceleration ``m + 1``."""
        return self.b.shape[1] - 2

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
    P, H = sensor_actuator_matrices(model)
    m = P.shape[1]
    inertia = clamp_inertia(model)
    b = Phi.T @ np.column_stack([H, tip_vector(model), -inertia.m_f])
    Cm = np.zeros((m + 2, 2 * n))
    Cm[:m, n:] = P.T @ Phi
    Cm[m, :n] = Phi[model.tip_dof]
    Cm[m + 1, n:] = Phi[model.tip_dof]
    lf, lm = Phi.T @ inertia.m_f, Phi.T @ inertia.n_f
    L = float(model.x_nodes[-1])
    C_clamp = np.vstack([np.concatenate([lf * w2, lf * c]), np.concatenate([lm * w2, lm * c])])
    D_clamp = np.vstack([
        np.concatenate([-(lf @ b[:, :m]), [-(lf @ b[:, m] - 1.0), -(inertia.mass - lf @ lf)]]),
        np.concatenate([-(lm @ b[:, :m] - inertia.actuator_moments),
                        [-(lm @ b[:, m] - L), -(inertia.first_moment - lm @ lf)]]),
    ])
    return ModalModel(Phi, w2, c, b, Cm, model, C_clamp, D_clamp, lf, lm, inertia)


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
