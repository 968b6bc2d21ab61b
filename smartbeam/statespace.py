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


class DiscretePlant:
    """The plant stepped exactly over held inputs, for any step size.

    ``Φ(h), Γ(h)`` are computed once per distinct step size and cached (the
    last one used is checked first). ``step`` advances ``x`` in place of the
    caller's bookkeeping and returns the new output vector ``C x``.
    """

    def __init__(self, matrices: StateSpaceMatrices, x0: np.ndarray | None = None, cache_size: int = 8):
        self.matrices = matrices
        self.C = matrices.C
        self.x = np.zeros(matrices.n_states) if x0 is None else np.array(x0, dtype=float)
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._cache_size = cache_size
        self._h = None
        self._Phi = self._Gam = None
        self._u = np.zeros(2)

    def discretisation(self, h: float):
        """``(Φ, Γ)`` for step ``h`` [s] (cached)."""
        if h != self._h:
            pair = self._cache.get(h)
            if pair is None:
                if len(self._cache) >= self._cache_size:
                    self._cache.pop(next(iter(self._cache)))
                pair = self._cache[h] = zoh(self.matrices.A, self.matrices.B, h)
            self._h = h
            self._Phi, self._Gam = pair
        return self._Phi, self._Gam

    def output(self) -> np.ndarray:
        """``[sensor_voltage, tip_displacement, tip_velocity]`` at the current state."""
        return self.C @ self.x

    def step(self, h: float, actuator_voltage: float, tip_force: float) -> np.ndarray:
        """Advance by ``h`` with the inputs held; return the new outputs."""
        Phi, Gam = self.discretisation(h)
        u = self._u
        u[0] = actuator_voltage
        u[1] = tip_force
        self.x = Phi @ self.x + Gam @ u
        return self.C @ self.x
