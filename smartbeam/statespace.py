"""Sensor, actuator and the state-space model of the smart beam (MODEL.md §3–§4).

The matrices are built with numpy/scipy only (:func:`state_space_matrices`,
used inside the FMUs); :func:`state_space` wraps them in a named
``control.StateSpace`` for analysis. :func:`zoh` is the one exact
zero-order-hold discretisation shared by the beam FMU, the controller design
and the monolithic reference simulation, so that they agree to round-off.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .config import SmartBeamConfig
from .fem import FEModel, assemble, initial_displacement

__all__ = [
    "INPUTS",
    "OUTPUTS",
    "StateSpaceMatrices",
    "sensor_actuator_vectors",
    "state_space_matrices",
    "state_space",
    "initial_state",
    "zoh",
]

#: Input names, in column order of ``B``.
INPUTS = ("actuator_voltage", "tip_force")
#: Output names, in row order of ``C``.
OUTPUTS = ("sensor_voltage", "tip_displacement", "tip_velocity")


def sensor_actuator_vectors(model: FEModel):
    """Sensor vector ``p`` (``V_s = pᵀ q̇``) and actuator vector ``h`` (``f = h V_a``).

    Both are zero for a bare beam. A patch end at the clamp contributes nothing
    (that DOF is fixed).
    """
    cfg = model.config
    p = np.zeros(model.n_dof)
    h = np.zeros(model.n_dof)
    nodes = cfg.patch_nodes
    if nodes is None:
        return p, h
    i, j = nodes
    patch, beam = cfg.patch, cfg.beam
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


@dataclass(frozen=True)
class StateSpaceMatrices:
    """``ẋ = A x + B u``, ``y = C x + D u`` with ``x = [q; q̇]``.

    Inputs :data:`INPUTS` (``actuator_voltage`` [V], ``tip_force`` [N]);
    outputs :data:`OUTPUTS` (``sensor_voltage`` [V], ``tip_displacement`` [m],
    ``tip_velocity`` [m/s]).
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
    """The continuous-time state-space matrices of MODEL.md §4 (solves, no explicit inverse)."""
    model = config_or_model if isinstance(config_or_model, FEModel) else assemble(config_or_model)
    n = model.n_dof
    p, h = sensor_actuator_vectors(model)
    e_tip = np.zeros(n)
    e_tip[model.tip_dof] = 1.0
    lu = scipy.linalg.cho_factor(model.M)
    rhs = np.column_stack([model.K, model.C, h, e_tip])
    sol = scipy.linalg.cho_solve(lu, rhs)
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


def initial_state(config_or_model) -> np.ndarray:
    """Reference initial state ``[q0; 0]`` (static tip-load shape, ``w_tip = w0``)."""
    model = config_or_model if isinstance(config_or_model, FEModel) else assemble(config_or_model)
    return np.concatenate([initial_displacement(model), np.zeros(model.n_dof)])


def zoh(A: np.ndarray, B: np.ndarray, dt: float):
    """Exact zero-order-hold discretisation ``Φ = e^{A dt}``, ``Γ = ∫₀^dt e^{As} ds B``.

    Computed as one matrix exponential of the augmented matrix
    ``[[A, B], [0, 0]] dt`` (Van Loan), with scipy's Padé/scaling-squaring ``expm``.
    """
    n, m = B.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = A
    aug[:n, n:] = B
    E = scipy.linalg.expm(aug * dt)
    return E[:n, :n].copy(), E[:n, n:].copy()


def modal_blocks(matrices: StateSpaceMatrices, rtol: float = 1e-10):
    """The plant in mass-normalised modal coordinates, or None if its damping is not classical.

    With ``K φ = ω² M φ``, ``Φᵀ M Φ = I`` and Rayleigh damping ``C = αM + βK``,
    the modal coordinates ``η`` (``q = Φ η``) decouple exactly:
    ``η̈_i + c_i η̇_i + ω_i² η_i = φ_iᵀ f``, ``c_i = φ_iᵀ C φ_i``.

    Returns ``(Phi, omega2, c, b, C_modal)``: mode shapes (columns), ``ω²``,
    ``c``, modal input matrix ``b = Φᵀ [h, e_tip]`` (n×2) and the output
    matrix for the modal state ``[η; η̇]`` (3×2n). None when ``ΦᵀCΦ`` has
    off-diagonal terms above ``rtol`` of its diagonal (non-classical damping).
    """
    model = matrices.model
    w2, Phi = scipy.linalg.eigh(model.K, model.M)
    cm = Phi.T @ model.C @ Phi
    c = np.diag(cm).copy()
    if np.abs(cm - np.diag(c)).max() > rtol * np.abs(c).max():
        return None
    n = model.n_dof
    p, h = sensor_actuator_vectors(model)
    e_tip = np.zeros(n)
    e_tip[model.tip_dof] = 1.0
    b = Phi.T @ np.column_stack([h, e_tip])
    Cm = np.zeros((3, 2 * n))
    Cm[0, n:] = p @ Phi
    Cm[1, :n] = Phi[model.tip_dof]
    Cm[2, n:] = Phi[model.tip_dof]
    return Phi, w2, c, b, Cm


class DiscretePlant:
    """The plant stepped exactly over held inputs, for any step size.

    ``Φ(h), Γ(h)`` are computed once per distinct step size and cached.
    ``step`` advances the state and returns the new output vector ``C x``.

    With classical (Rayleigh) damping the state is kept in modal coordinates
    ``[η; η̇]`` (:func:`modal_blocks`), where ``Φ(h)`` is block-diagonal with
    one exact 2×2 block per mode (scipy ``expm`` of each mode's augmented
    4×4 matrix, in one batched call). A step then costs O(n): elementwise
    products above :attr:`DENSE_MAX` states, one fused mat-vec below it
    (cheaper for small n). Without classical damping it falls back to the
    dense ``zoh`` of the physical state. :attr:`x` is always the physical
    state ``[q; q̇]``; :attr:`state` the internal one (what an FMU saves).
    """

    #: Largest state count stepped with one fused dense mat-vec; above it, elementwise per mode.
    DENSE_MAX = 64

    def __init__(self, matrices: StateSpaceMatrices, x0: np.ndarray | None = None, cache_size: int = 8,
                 coordinates: str = "auto"):
        if coordinates not in ("auto", "modal", "physical"):
            raise ValueError(f"coordinates = {coordinates!r} is invalid: allowed are auto, modal, physical")
        self.matrices = matrices
        n = matrices.n_states
        self.n_states = n
        self._modal = None if coordinates == "physical" else modal_blocks(matrices)
        if coordinates == "modal" and self._modal is None:
            raise ValueError("coordinates = 'modal' is invalid for this plant: its damping is not classical")
        self.coordinates = "modal" if self._modal is not None else "physical"
        self.C = self._modal[4] if self._modal is not None else matrices.C
        self._dense = self._modal is None or n <= self.DENSE_MAX
        self._cache: dict[float, tuple] = {}
        self._cache_size = cache_size
        self._h = None
        self._step_data = None
        self._z = np.zeros(n + 2)  # [state; actuator_voltage; tip_force]
        self._w = np.zeros(n + 3)  # [state⁺; y⁺]
        self._t1 = np.zeros(n)
        self._t2 = np.zeros(n)
        self.x = np.zeros(n) if x0 is None else x0

    # --- state -------------------------------------------------------------

    @property
    def state(self) -> np.ndarray:
        """The internal state (modal ``[η; η̇]`` or physical ``[q; q̇]``; a view)."""
        return self._z[: self.n_states]

    @state.setter
    def state(self, value) -> None:
        self._z[: self.n_states] = np.asarray(value, dtype=float)

    @property
    def x(self) -> np.ndarray:
        """The physical state ``[q; q̇]`` (a copy)."""
        if self._modal is None:
            return self.state.copy()
        Phi = self._modal[0]
        n = Phi.shape[0]
        s = self.state
        return np.concatenate([Phi @ s[:n], Phi @ s[n:]])

    @x.setter
    def x(self, value) -> None:
        value = np.asarray(value, dtype=float)
        if value.shape != (self.n_states,):
            raise ValueError(f"state of shape {value.shape} is invalid: must be ({self.n_states},)")
        if self._modal is None:
            self.state = value
            return
        Phi = self._modal[0]
        n = Phi.shape[0]
        PtM = Phi.T @ self.matrices.model.M  # Φ⁻¹ = Φᵀ M
        self.state = np.concatenate([PtM @ value[:n], PtM @ value[n:]])

    # --- discretisation ------------------------------------------------------

    def _modal_step_data(self, h: float):
        """The per-mode exact ZOH for step ``h``, as the elementwise step uses it.

        Returns ``(Eq, Ev, Γ)``: the columns of the 2×2 blocks that act on ``η``
        and on ``η̇``, each (2, n) with rows for ``η⁺`` and ``η̇⁺``, and ``Γ``
        (2n, 2) for the two inputs. One batched scipy ``expm`` of each mode's
        augmented 4×4 matrix.
        """
        _, w2, c, b, _ = self._modal
        aug = np.zeros((len(w2), 4, 4))
        aug[:, 0, 1] = 1.0
        aug[:, 1, 0] = -w2
        aug[:, 1, 1] = -c
        aug[:, 1, 2:] = b
        E = scipy.linalg.expm(aug * h)
        return (np.stack([E[:, 0, 0], E[:, 1, 0]]), np.stack([E[:, 0, 1], E[:, 1, 1]]),
                np.vstack([E[:, 0, 2:], E[:, 1, 2:]]))

    def discretisation(self, h: float):
        """``(Φ, Γ)`` for step ``h`` [s] in the internal coordinates, as dense matrices (not cached)."""
        if self._modal is None:
            return zoh(self.matrices.A, self.matrices.B, h)
        Eq, Ev, Gam = self._modal_step_data(h)
        n = Eq.shape[1]
        i = np.arange(n)
        Phi = np.zeros((2 * n, 2 * n))
        Phi[i, i], Phi[n + i, i], Phi[i, n + i], Phi[n + i, n + i] = Eq[0], Eq[1], Ev[0], Ev[1]
        return Phi, Gam

    def _prepare(self, h: float):
        """Make ``h`` the current step size: its step data, from the cache or computed and cached."""
        data = self._cache.get(h)
        if data is None:
            if len(self._cache) >= self._cache_size:
                self._cache.pop(next(iter(self._cache)))
            if self._dense:
                Phi, Gam = self.discretisation(h)
                top = np.hstack([Phi, Gam])
                data = np.vstack([top, self.C @ top])  # [x⁺; y⁺] = [[Φ, Γ], [CΦ, CΓ]] [x; u]
            else:
                data = self._modal_step_data(h)
            self._cache[h] = data
        self._h, self._step_data = h, data
        return data

    # --- stepping --------------------------------------------------------------

    def output(self) -> np.ndarray:
        """``[sensor_voltage, tip_displacement, tip_velocity]`` at the current state."""
        return self.C @ self.state

    def step(self, h: float, actuator_voltage: float, tip_force: float) -> np.ndarray:
        """Advance by ``h`` with the inputs held; return the new outputs (a view, valid until the next step)."""
        data = self._step_data if h == self._h else self._prepare(h)
        n, z, w = self.n_states, self._z, self._w
        z[n] = actuator_voltage
        z[n + 1] = tip_force
        if self._dense:
            np.dot(data, z, out=w)
            z[:n] = w[:n]
            return w[n:]
        Eq, Ev, Gam = data  # columns of the 2×2 blocks acting on η and on η̇
        m = n // 2
        s = z[:n]
        t1, t2 = self._t1, self._t2
        np.multiply(Eq, s[:m], out=t1.reshape(2, m))
        np.multiply(Ev, s[m:], out=t2.reshape(2, m))
        t1 += t2
        np.dot(Gam, z[n:], out=t2)
        np.add(t1, t2, out=s)
        np.dot(self.C, s, out=w[n:])
        return w[n:]
