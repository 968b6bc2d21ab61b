"""The beam stepped exactly over held inputs, for any step size (numpy only).

The state is kept in modal coordinates ``[η; η̇]`` (:class:`~.model.ModalModel`):
each mode's exact zero-order hold is a 2×2 block in closed form
(:func:`~.zoh.modal_zoh`), so a step costs O(n) and is exact for inputs held
over it, whatever the step size.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from .model import ModalModel
from .zoh import modal_zoh

__all__ = ["DiscretePlant", "load_error", "direct_feedback_radius"]

_DBL_MAX = float(np.finfo(float).max)


def load_error(b: np.ndarray, actuator_voltage: float, tip_force: float, base_acceleration: float = 0.0) -> str | None:
    """Why held inputs cannot be stepped (a modal load ``b_act·V + b_tip·F + b_base·a`` is not finite), or None.

    The rule of both kinds of FMU (the standalone beam.c checks the same loads, in the same
    arithmetic, with the same message): a step is refused when it would form a non-finite
    number from its inputs, whatever the step size.

    Parameters
    ----------
    b : ndarray, shape (n_modes, 3)
        The modal input matrix (columns: actuator voltage, tip force, base acceleration).
    actuator_voltage, tip_force, base_acceleration : float
        The held inputs.

    Returns
    -------
    str or None
        The message of the refusal, naming the input and the mode.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        pa, pt, pb = b[:, 0] * actuator_voltage, b[:, 1] * tip_force, b[:, 2] * base_acceleration
        f = pa + pt + pb
    bad = np.flatnonzero(~np.isfinite(f))
    if bad.size == 0:
        return None
    i = int(bad[0])
    if not math.isfinite(pa[i]):
        what = f"input actuator_voltage = {actuator_voltage!r}"
    elif not math.isfinite(pt[i]):
        what = f"input tip_force = {tip_force!r}"
    elif not math.isfinite(pb[i]):
        what = f"input base_acceleration = {base_acceleration!r}"
    else:
        what = (f"inputs actuator_voltage = {actuator_voltage!r}, tip_force = {tip_force!r} and "
                f"base_acceleration = {base_acceleration!r}")
    return f"{what} refused for this step: the modal load of mode {i + 1} would not be a finite number"


class DiscretePlant:
    """Exact sampled-data plant over held inputs.

    ``step(h, actuator_voltage, tip_force, base_acceleration)`` advances the modal
    state and returns the outputs ``[sensor_voltage, tip_displacement, tip_velocity]``;
    :meth:`clamp_loads` gives the loads on the support at the current state and inputs.
    The step data of the last :attr:`CACHE_SIZE` step sizes are cached.
    Up to :attr:`DENSE_MAX` states a step is one fused mat-vec
    ``[s⁺; y⁺] = [[Φ, Γ], [CΦ, CΓ]] [s; u]`` into preallocated buffers
    (cheapest for small n); above it six elementwise O(n) operations.

    :attr:`x` is the physical state ``[q; q̇]``, :attr:`state` the modal one
    (what an FMU saves).

    Parameters
    ----------
    modal : ModalModel
    x0 : ndarray, optional
        The initial physical state ``[q; q̇]`` (default zero).
    """

    DENSE_MAX = 64
    CACHE_SIZE = 8

    def __init__(self, modal: ModalModel, x0: np.ndarray | None = None):
        self.modal = modal
        n = modal.n_states
        self.n_states = n
        self.C = modal.C
        self._dense = n <= self.DENSE_MAX
        self._m = m = modal.n_channels  # actuator inputs (and sensor outputs): one per pair
        self._cache: dict[float, object] = {}
        self._h: float | None = None
        self._step_data: Any = None  # dense: one matrix; modal: modal_zoh's tuple
        # Two buffers [state; actuator_voltage; tip_force; base_acceleration]: a dense step maps one into the other's
        # [state⁺; y⁺] and swaps them (no copy, and a refused step leaves the state where it was).
        self._bufs = (np.zeros(n + m + 2), np.zeros(n + m + 2))
        self._cur = 0
        self._z = self._bufs[0]
        self._w = np.zeros(n + m + 2)
        self._t1 = np.zeros(n)
        self._t2 = np.zeros(n)
        # Inputs up to _u_safe in magnitude cannot make a modal load b_act·V + b_tip·F + b_base·a overflow
        # (each product at most DBL_MAX/4); beyond it the loads are computed and checked.
        bmax = float(np.abs(modal.b).max()) if modal.b.size else 0.0
        self._u_safe = _DBL_MAX / (4.0 * bmax) if bmax > 0.0 else math.inf
        if x0 is not None:
            self.x = x0

    # --- state -------------------------------------------------------------

    @property
    def state(self) -> np.ndarray:
        """The modal state ``[η; η̇]`` (a view of the current buffer: valid until the next step)."""
        return self._z[: self.n_states]

    @state.setter
    def state(self, value) -> None:
        self._z[: self.n_states] = np.asarray(value, dtype=float)

    @property
    def x(self) -> np.ndarray:
        """The physical state ``[q; q̇]`` (a copy)."""
        return self.modal.to_physical(self.state)

    @x.setter
    def x(self, value) -> None:
        value = np.asarray(value, dtype=float)
        if value.shape != (self.n_states,):
            raise ValueError(f"state of shape {value.shape} is invalid: must be ({self.n_states},)")
        self.state = self.modal.to_modal(value)

    # --- discretisation ----------------------------------------------------

    def discretisation(self, h: float):
        """``(Φ, Γ)`` of the modal state for step ``h`` [s], as dense matrices (not cached).

        Parameters
        ----------
        h : float
            The step [s].

        Returns
        -------
        Phi : ndarray, shape (n_states, n_states)
        Gamma : ndarray, shape (n_states, 3)
            For the inputs ``[actuator_voltage, tip_force, base_acceleration]``.
        """
        m = self.modal
        Eq, Ev, Gam = modal_zoh(m.w2, m.c, m.b, h)
        n = Eq.shape[1]
        i = np.arange(n)
        Phi = np.zeros((2 * n, 2 * n))
        Phi[i, i], Phi[n + i, i], Phi[i, n + i], Phi[n + i, n + i] = Eq[0], Eq[1], Ev[0], Ev[1]
        return Phi, Gam

    def _prepare(self, h: float):
        data = self._cache.get(h)
        if data is None:
            if len(self._cache) >= self.CACHE_SIZE:
                self._cache.pop(next(iter(self._cache)))
            if self._dense:  # [s⁺; y⁺] = [[Φ, Γ], [CΦ, CΓ]] [s; u]
                Phi, Gam = self.discretisation(h)
                top = np.hstack([Phi, Gam])
                data = np.vstack([top, self.C @ top])
            else:
                m = self.modal
                data = modal_zoh(m.w2, m.c, m.b, h)
            self._cache[h] = data
        self._h, self._step_data = h, data
        return data

    # --- stepping ----------------------------------------------------------

    def output(self) -> np.ndarray:
        """``[sensor_voltage, tip_displacement, tip_velocity]`` at the current state.

        Returns
        -------
        ndarray, shape (3,)
        """
        return self.C @ self.state

    def clamp_loads(self, actuator_voltage: float, tip_force: float, base_acceleration: float) -> list:
        """``[clamp_force, clamp_moment]`` [N, N m] on the support at the current state and these inputs.

        Parameters
        ----------
        actuator_voltage, tip_force, base_acceleration : float
            The inputs now (the loads depend on them directly).

        Returns
        -------
        list of float
        """
        m = self.modal
        u = np.concatenate([np.ravel(actuator_voltage), [tip_force, base_acceleration]])
        with np.errstate(over="ignore", invalid="ignore"):
            return (m.C_clamp @ self.state + m.D_clamp @ u).tolist()

    def step(self, h: float, actuator_voltage: float, tip_force: float, base_acceleration: float = 0.0) -> list:
        """Advance by ``h`` with the inputs held; return the new outputs as a list of floats.

        Parameters
        ----------
        h : float
            The step [s].
        actuator_voltage : float
            [V], held over the step.
        tip_force : float
            [N], held over the step.
        base_acceleration : float, optional
            [m/s²], the clamp's acceleration, held over the step (default 0).

        Returns
        -------
        list of float
            ``[sensor_voltage, tip_displacement, tip_velocity]`` at the end of the step.

        Raises
        ------
        FloatingPointError
            If a modal load of the inputs (:func:`load_error`), the new state or the new
            outputs would not be finite; the state is then unchanged. (Above :attr:`DENSE_MAX`
            the outputs are formed from the new state, and every mode of a cantilever moves
            its tip, so a non-finite state shows in them.)
        """
        if self._m != 1:
            return self._step_channels(h, actuator_voltage, tip_force, base_acceleration)
        if abs(actuator_voltage) > self._u_safe or abs(tip_force) > self._u_safe or \
                abs(base_acceleration) > self._u_safe:
            msg = load_error(self.modal.b, actuator_voltage, tip_force, base_acceleration)
            if msg is not None:
                raise FloatingPointError(msg)
        data = self._step_data if h == self._h else self._prepare(h)
        # (numpy scalar access, not memoryviews: memoryviews of these buffers made the interpreter's
        # finalisation free memory twice in a C host, "free(): corrupted unsorted chunks")
        n, z, cur = self.n_states, self._z, self._cur
        z[n] = actuator_voltage
        z[n + 1] = tip_force
        z[n + 2] = base_acceleration
        if self._dense:
            nxt = self._bufs[1 - cur]
            np.dot(data, z, out=nxt)
            vals = nxt.tolist()  # [s⁺; y⁺]: y⁺ is formed apart from s⁺, so both are checked
            y = vals[n:]
            s = sum(vals)
            if s - s != 0.0 and not all(v - v == 0.0 for v in vals):  # (a sum of large finite values may overflow)
                raise FloatingPointError(f"the step of {h!r} s would make the beam's state or outputs non-finite {y}")
            self._cur = 1 - cur
            self._z = nxt
            return y
        Eq, Ev, Gam = data
        m = n // 2
        s = z[:n]
        t1, t2 = self._t1, self._t2
        np.multiply(Eq, s[:m], out=t1.reshape(2, m))
        np.multiply(Ev, s[m:], out=t2.reshape(2, m))
        t1 += t2
        np.dot(Gam, z[n : n + 3], out=t2)
        t1 += t2
        w = self._w
        np.dot(self.C, t1, out=w[n:])
        y = w[n:].tolist()
        c = y[0] + y[1] + y[2]
        if c - c != 0.0:
            raise FloatingPointError(f"the step of {h!r} s would make the beam's outputs non-finite {y}")
        s[:] = t1
        return y

    def _step_channels(self, h: float, actuator_voltage, tip_force: float, base_acceleration: float) -> list:
        """:meth:`step` of a beam with ``m > 1`` pairs: ``actuator_voltage`` of shape ``(m,)``, the outputs
        ``[sensor_voltage[1..m], tip_displacement, tip_velocity]``."""
        n, m = self.n_states, self._m
        u = np.concatenate([np.asarray(actuator_voltage, dtype=float).reshape(m), [tip_force, base_acceleration]])
        with np.errstate(over="ignore", invalid="ignore"):
            loads = self.modal.b @ u
        if not np.isfinite(loads).all():
            i = int(np.flatnonzero(~np.isfinite(loads))[0])
            raise FloatingPointError(f"inputs {u.tolist()!r} refused for this step: the modal load of mode {i + 1} "
                                     "would not be a finite number")
        data = self._step_data if h == self._h else self._prepare(h)
        z = self._z
        z[n:] = u
        if self._dense:
            nxt = self._bufs[1 - self._cur]
            np.dot(data, z, out=nxt)
        else:
            Eq, Ev, Gam = data
            k = n // 2
            s = z[:n]
            nxt = self._bufs[1 - self._cur]
            t = nxt[:n].reshape(2, k)
            np.multiply(Eq, s[:k], out=t)
            t += Ev * s[k:]
            nxt[:n] += Gam @ u
            nxt[n:] = self.C @ nxt[:n]
        if not np.isfinite(nxt).all():
            raise FloatingPointError(f"the step of {h!r} s would make the beam's state or outputs non-finite")
        self._cur = 1 - self._cur
        self._z = nxt
        return nxt[n:].tolist()


def direct_feedback_radius(plant: DiscretePlant, sample_period: float, gains) -> float:
    """The largest closed-loop pole modulus of direct feedback ``u[k+1] = −G V_s[k]`` with the full plant.

    ``G = diag(gains)``, one gain per sensor/actuator pair (decentralised); the held commands are the loop's
    ``p`` extra states. The plant is the exact zero-order hold of ``plant``'s modal model at the sample period
    (:meth:`DiscretePlant.discretisation`), so these are the poles of
    :func:`smartbeam.design.compensator.closed_loop_poles` in modal coordinates (numpy only: the controller
    FMU checks a gain vector of several pairs at run time with it).

    Parameters
    ----------
    plant : DiscretePlant
        The full plant.
    sample_period : float
        [s].
    gains : array_like
        One gain per pair [V/V].

    Returns
    -------
    float
        Below 1: the loop is stable.
    """
    Phi, Gam = plant.discretisation(sample_period)
    m = plant.modal.n_channels
    g = np.asarray(gains, dtype=float).reshape(m)
    top = np.hstack([Phi, Gam[:, :m]])
    bottom = np.hstack([-g[:, None] * plant.C[:m], np.zeros((m, m))])
    return float(np.abs(np.linalg.eigvals(np.vstack([top, bottom]))).max())
