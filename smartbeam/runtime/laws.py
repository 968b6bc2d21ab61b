"""The controller's run-time step: observer-based compensator and direct feedback (numpy only).

The design (reduction, pole placement, discretisation) is made at build time
by :mod:`smartbeam.design.compensator`; an FMU carries it as plain numbers
(:meth:`ObserverCompensator.to_design` / :meth:`~ObserverCompensator.from_design`)
and only runs it.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["saturate", "saturate_all", "ObserverCompensator", "DirectFeedback"]


def _sup_power_norm(A: np.ndarray) -> float:
    """A bound on ``sup_j ‖Aʲ‖₂`` (``inf`` where none can be certified).

    ``cond₂(V)`` for ``A = V diag(λ) V⁻¹`` with all ``|λ| < 1`` (cheap at any sample period); the powers
    themselves when ``A`` is not diagonalisable in a useful way.
    """
    lam, V = np.linalg.eig(A)
    if lam.size == 0:
        return 1.0
    if np.abs(lam).max() >= 1.0:
        return float("inf")
    kappa = float(np.linalg.cond(V))
    if np.isfinite(kappa) and kappa < 1e8:
        return kappa
    P, best = np.eye(A.shape[0]), 1.0
    for _ in range(20_000):
        P = P @ A
        n = float(np.linalg.norm(P))
        best = max(best, n)
        if n < 1e-12:
            return best
    return float("inf")  # not contracting fast enough to certify a regime


def saturate_all(v, limit: float) -> np.ndarray:
    """:func:`saturate` of every entry of ``v`` (a NaN maps to 0).

    Parameters
    ----------
    v : array_like
        The commands before saturation.
    limit : float
        The saturation limit (non-negative).

    Returns
    -------
    ndarray
    """
    v = np.asarray(v, dtype=float)
    return np.where(np.isnan(v), 0.0, np.clip(v, -limit, limit))


def saturate(v: float, limit: float) -> float:
    """``v`` clipped to ``[−limit, limit]``; a NaN maps to 0 (any input gives a finite command).

    Parameters
    ----------
    v : float
        The command before saturation.
    limit : float
        The saturation limit (non-negative).

    Returns
    -------
    float
    """
    if v > limit:
        return limit
    if v < -limit:
        return -limit
    return v if v == v else 0.0


@dataclass
class ObserverCompensator:
    """Discrete observer-based compensator running at ``sample_period``.

    ``u_k = sat(−K x̂_k, ±V_max)``;
    ``x̂_{k+1} = Φ x̂_k + Γ u_k + L (y_k − C x̂_k)`` (a prediction observer that
    sees the saturated command, so there is no wind-up).

    Attributes ``Phi``, ``Gamma``, ``C`` are the discretised reduced model,
    ``K`` (1×r) and ``L`` (r×1) the gains, ``regulator_poles`` and
    ``observer_poles`` the placed z-plane poles; ``x_hat0`` an initial observer
    state (default zero); :attr:`x_hat` is the running state. ``gain_fraction``
    is the PPF ``γ`` its design settled on (:func:`smartbeam.design.laws.design_ppf`;
    ``None`` for the other laws): a record of the design, not used to run it and
    not part of :meth:`to_design`.

    With ``p`` sensor/actuator pairs ``Γ`` and ``L`` have ``p`` columns, ``C``
    and ``K`` ``p`` rows, and ``y``, ``u`` are arrays of ``p``, saturated
    channel by channel (:meth:`run`'s closed-form jump then certifies a sign
    per channel); one pair keeps scalars.

    After construction, ``u`` is the command of the current sample (the
    attribute the FMU slaves' hot path reads) and ``W`` the fused update
    ``[[F, Γ, L], [−K F, −K Γ, −K L], 0]`` with ``F = Φ − L C`` of one sample
    (the matrix the standalone C FMU carries).

    Parameters
    ----------
    Phi, Gamma, C : ndarray
        The discretised reduced model (r×r, r×1, 1×r).
    K : ndarray, shape (1, r)
        The regulator gain.
    L : ndarray, shape (r, 1)
        The observer gain.
    sample_period : float
        [s].
    voltage_limit : float
        The saturation limit ``V_max`` [V].
    regulator_poles, observer_poles : ndarray of complex
        The placed z-plane poles (a record of the design).
    x_hat0 : ndarray, optional
        The initial observer state (default zero).
    gain_fraction : float, optional
        The PPF ``γ`` of the design (None for the other laws).
    """

    Phi: np.ndarray
    Gamma: np.ndarray
    C: np.ndarray
    K: np.ndarray
    L: np.ndarray
    sample_period: float
    voltage_limit: float
    regulator_poles: np.ndarray
    observer_poles: np.ndarray
    x_hat0: np.ndarray | None = field(default=None)
    gain_fraction: float | None = None

    def __post_init__(self) -> None:
        # Hot path, one mat-vec per sample: with z = [x̂; u; y],
        #   [x̂⁺; v⁺] = W z,  W = [[F, G, L], [−K F, −K G, −K L]],  F = Φ − L C,
        # so v⁺ = −K x̂⁺ (the next command before saturation) comes with the update.
        m = self.Gamma.shape[1]
        F = self.Phi - self.L @ self.C
        top = np.hstack([F, self.Gamma, self.L])
        r = self.Phi.shape[0]
        # m zero rows more, so that the product fills a whole buffer (no slicing on the hot path)
        self.W = np.vstack([top, -self.K @ top, np.zeros((m, r + 2 * m))])
        self._r = r
        self._m = m
        # two buffers [x̂; u; y]: a sample maps one into the other's [x̂⁺; v⁺] and swaps them
        self._bufs = (np.zeros(r + 2 * m), np.zeros(r + 2 * m))
        self._cur = 0
        self._z = self._bufs[0]
        self._Kv = -self.K[0].copy()
        self.u: Any = 0.0  # the current command: a float for one pair, an array of one per pair for several
        self.set_state(np.zeros(r) if self.x_hat0 is None else self.x_hat0)

    @property
    def n_channels(self) -> int:
        """The number of commands and measurements (one per sensor/actuator pair)."""
        return self._m

    @property
    def x_hat(self) -> np.ndarray:
        """The observer state ``x̂`` (a view of the current buffer, valid until the next sample)."""
        return self._z[: self._r]

    # --- design as plain data (the FMU's resource) ---------------------------

    def to_design(self) -> dict:
        """The design as JSON-ready numbers (complex poles as ``[re, im]`` pairs).

        Returns
        -------
        dict
            ``Phi``, ``Gamma``, ``C``, ``K``, ``L`` (nested lists), ``sample_period``, ``voltage_limit`` and
            the two pole lists.
        """
        def mat(a):
            return np.asarray(a, dtype=float).tolist()

        def poles(p):
            return [[float(z.real), float(z.imag)] for z in np.asarray(p, dtype=complex)]

        return {"Phi": mat(self.Phi), "Gamma": mat(self.Gamma), "C": mat(self.C), "K": mat(self.K),
                "L": mat(self.L), "sample_period": float(self.sample_period),
                "voltage_limit": float(self.voltage_limit),
                "regulator_poles": poles(self.regulator_poles), "observer_poles": poles(self.observer_poles)}

    @classmethod
    def from_design(cls, design: dict, voltage_limit: float | None = None) -> ObserverCompensator:
        """Rebuild from :meth:`to_design` (optionally with another saturation limit).

        Parameters
        ----------
        design : dict
            As :meth:`to_design` makes it.
        voltage_limit : float, optional
            The saturation limit instead of the design's.

        Returns
        -------
        ObserverCompensator
        """
        def arr(name):
            return np.array(design[name], dtype=float)

        def poles(name):
            return np.array([complex(re, im) for re, im in design[name]])

        return cls(arr("Phi"), arr("Gamma"), arr("C"), arr("K"), arr("L"), float(design["sample_period"]),
                   float(design["voltage_limit"] if voltage_limit is None else voltage_limit),
                   poles("regulator_poles"), poles("observer_poles"))

    # --- running -------------------------------------------------------------

    def set_state(self, x_hat, u: Any = None) -> None:
        """Set the observer state ``x̂`` and its command ``u`` (default ``sat(−K x̂)``).

        Pass the ``u`` saved with ``x̂`` to restore a run exactly: the running
        command comes from the fused update and may differ from ``sat(−K x̂)``
        in the last bit.

        Parameters
        ----------
        x_hat : array_like, shape (r,)
            The observer state.
        u : float, optional
            The command saved with ``x_hat`` [V].
        """
        self._z[: self._r] = np.asarray(x_hat, dtype=float)
        if self._m == 1:
            self.u = saturate(float(self._Kv @ self.x_hat), self.voltage_limit) if u is None else float(u)
        else:
            self.u = saturate_all(-(self.K @ self.x_hat), self.voltage_limit) if u is None else \
                np.array(u, dtype=float).reshape(self._m)

    def reset(self) -> None:
        """Set the observer state to zero (and the command to ``sat(0) = 0``)."""
        self.set_state(np.zeros(self._r))

    def output(self):
        """The saturated command ``u_k`` for the current state [V] (one per channel for several).

        Returns
        -------
        float or ndarray
        """
        return self.u

    def step(self, y: Any) -> Any:
        """Advance one sample with measurement ``y_k`` [V]; return the applied ``u_k`` [V] (arrays of one per
        pair for several pairs).

        Parameters
        ----------
        y : float
            The measurement ``y_k`` [V].

        Returns
        -------
        float
            The command ``u_k`` applied over this sample [V].

        Raises
        ------
        FloatingPointError
            If the update would make the observer state non-finite (the state is then unchanged).
        """
        if self._m != 1:
            return self._step_channels(y)
        u, r, cur = self.u, self._r, self._cur
        z = self._z
        z[r] = u  # (numpy scalar access: see DiscretePlant.step on memoryviews)
        z[r + 1] = y
        w = self._bufs[1 - cur]
        np.dot(self.W, z, out=w)
        v = w.item(r)
        if v - v != 0.0:  # inf or nan: refuse before the state is touched
            raise FloatingPointError(f"the observer state would become non-finite (command {v!r})")
        self._cur = 1 - cur
        self._z = w
        lim = self.voltage_limit
        self.u = lim if v > lim else (-lim if v < -lim else v)
        return u

    def _step_channels(self, y) -> Any:
        """:meth:`step` with ``m > 1`` channels: ``y`` and the returned ``u`` of shape ``(m,)``."""
        u, r, m, cur = self.u, self._r, self._m, self._cur
        z = self._z
        z[r:r + m] = u
        z[r + m:] = y
        w = self._bufs[1 - cur]
        np.dot(self.W, z, out=w)
        v = w[r:r + m]
        if not np.isfinite(v).all():
            raise FloatingPointError(f"the observer state would become non-finite (commands {v.tolist()!r})")
        self._cur = 1 - cur
        self._z = w
        self.u = np.clip(v, -self.voltage_limit, self.voltage_limit)
        return u

    # --- many samples with the measurement held ------------------------------------

    #: Up to this many samples a held-input run is stepped sample by sample (bit-identical to
    #: single steps); beyond, once the run provably stays in one regime, it jumps in closed form.
    SEQUENTIAL_MAX = 1000
    #: Most samples stepped one by one before a regime is certain (then the run is refused).
    TRANSIENT_MAX = 1_000_000

    def regimes(self):
        """Per regime (unsaturated, saturated at ±V_max): ``A`` of ``x⁺ = A x + c`` and ``sup_j ‖Aʲ‖``.

        Returns
        -------
        dict
            ``{"u": (A_u, sup_u), "s": (F, sup_s)}``: the unsaturated and the saturated regime (``sup`` is
            ``inf`` where the bound cannot be certified). Computed once per compensator.
        """
        cache = getattr(self, "_regime_cache", None)
        if cache is not None:
            return cache
        F = self.Phi - self.L @ self.C
        A_u = F - np.outer(self.Gamma[:, 0], self.K[0])
        self._regime_cache = {"u": (A_u, _sup_power_norm(A_u)), "s": (F, _sup_power_norm(F))}
        return self._regime_cache

    def run(self, y: Any, m: int) -> Any:
        """Advance ``m`` samples with the measurement ``y`` held; return the command of the last one.

        Up to :attr:`SEQUENTIAL_MAX` samples (and while no regime is certain)
        one :meth:`step` per sample. Beyond, the held-input map is affine in
        each regime -- unsaturated ``x⁺ = (F − ΓK) x + L y``, saturated
        ``x⁺ = F x ± Γ V_max + L y`` (``F = Φ − LC``) -- and once
        ``|v*| + ‖K‖ sup_j‖Aʲ‖ ‖x − x*‖`` proves that the run stays in its
        regime for good (``x*`` the regime's fixed point, ``v* = −K x*``), the
        rest is one closed-form jump ``x = Aʲ (x − x*) + x*`` (matrix powers by
        squaring). A step of any length costs its transient, not its number of
        samples; the jump agrees with sample-by-sample stepping to round-off.

        Parameters
        ----------
        y : float
            The held measurement [V].
        m : int
            The number of samples (at least 1).

        Returns
        -------
        float
            The command of the last sample [V].

        Raises
        ------
        FloatingPointError
            If the state would become non-finite, or no regime is certain within
            :attr:`TRANSIENT_MAX` samples (the state is then unchanged).
        """
        saved = (self._z[: self._r].copy(), np.copy(self.u) if self._m > 1 else self.u)
        try:
            if m > self.SEQUENTIAL_MAX:
                return self._run_long(float(y), m) if self._m == 1 else self._run_long_channels(y, m)
            u = self.u
            for _ in range(m):
                u = self.step(y)
            return u
        except Exception:
            self.set_state(*saved)  # all or nothing
            raise

    def _run_long(self, y: float, m: int) -> float:
        regimes = self.regimes()
        r, lim = self._r, self.voltage_limit
        Kr = self.K[0]
        kn = float(np.linalg.norm(Kr))
        G, L = self.Gamma[:, 0], self.L[:, 0]
        eye = np.eye(r)
        pieces = []  # (saturation sign or None, A, sup_j ||A^j||, fixed point x*, v* = -K x*)
        for sign, key, c in ((None, "u", L * y), (1.0, "s", G * lim + L * y), (-1.0, "s", -G * lim + L * y)):
            A, sup = regimes[key]
            xs = np.linalg.solve(eye - A, c)
            pieces.append((sign, A, sup, xs, float(-(Kr @ xs))))
        done, u_last = 0, self.u
        while done < m:
            if done % 64:  # the certificate costs a few norms: tried every 64 samples
                u_last = self.step(y)
                done += 1
                continue
            x = self.x_hat.copy()
            for sign, A, sup, xs, v_star in pieces:
                spread = kn * sup * float(np.linalg.norm(x - xs))
                if sign is None:
                    certain = abs(v_star) + spread < lim * (1 - 1e-9)
                else:
                    certain = sign * v_star - spread > lim * (1 + 1e-9)
                if certain:
                    rest = m - done
                    x_prev = np.linalg.matrix_power(A, rest - 1) @ (x - xs) + xs  # the last sample's state
                    x_end = A @ (x_prev - xs) + xs
                    if not (np.isfinite(x_end).all() and np.isfinite(x_prev).all()):
                        raise FloatingPointError("the observer state would become non-finite")
                    if rest > 1:
                        u_last = saturate(float(-(Kr @ x_prev)), lim)
                    else:
                        u_last = self.u
                    self.set_state(x_end)
                    return u_last
            if done >= self.TRANSIENT_MAX:
                raise FloatingPointError(f"no regime of the saturated loop is certain after {done} samples of the "
                                         "step (split the step)")
            u_last = self.step(y)
            done += 1
        return u_last


    def regime(self, free) -> tuple[np.ndarray, float]:
        """With several channels, the regime whose unsaturated channels are ``free``: ``A = F − Γ_U K_U`` of
        ``x⁺ = A x + c`` (``F = Φ − LC``) and ``sup_j ‖Aʲ‖`` (``inf`` where it cannot be certified). Computed once
        per set of channels.

        Parameters
        ----------
        free : array_like of bool, shape (p,)
            Which channels are unsaturated.

        Returns
        -------
        A : ndarray, shape (r, r)
        sup : float
        """
        free = np.asarray(free, dtype=bool)
        cache = self.__dict__.setdefault("_regime_cache_channels", {})
        key = tuple(free.tolist())
        if key not in cache:
            A = self.Phi - self.L @ self.C - self.Gamma[:, free] @ self.K[free]
            cache[key] = (A, _sup_power_norm(A))
        return cache[key]

    def _run_long_channels(self, y, m: int) -> Any:
        """:meth:`_run_long` for ``p > 1`` channels: a regime is a sign per channel (saturated at ``+V_max``,
        at ``−V_max``, or not), ``3^p`` of them, each affine ``x⁺ = A x + c`` with ``A = F − Γ_U K_U`` (``U``
        the unsaturated channels); the certificate holds channel by channel."""
        r, p, lim = self._r, self._m, self.voltage_limit
        y = np.asarray(y, dtype=float)
        Kn = np.linalg.norm(self.K, axis=1)
        eye = np.eye(r)
        pieces = []  # (signs, A, sup, x*, v*)
        for signs in itertools.product((0.0, 1.0, -1.0), repeat=p):
            sg = np.array(signs)
            free = sg == 0.0
            A, sup = self.regime(free)
            if not np.isfinite(sup):
                continue  # no certificate in this regime (nor a unique fixed point to solve for)
            c = self.Gamma[:, ~free] @ (sg[~free] * lim) + self.L @ y
            xs = np.linalg.solve(eye - A, c)
            pieces.append((sg, A, sup, xs, -(self.K @ xs)))
        done = 0
        u_last: Any = np.copy(self.u)
        while done < m:
            if done % 64:
                u_last = self.step(y)
                done += 1
                continue
            x = self.x_hat.copy()
            for sg, A, sup, xs, v_star in pieces:
                spread = Kn * sup * float(np.linalg.norm(x - xs))
                free = sg == 0.0
                certain = np.where(free, np.abs(v_star) + spread < lim * (1 - 1e-9),
                                   sg * v_star - spread > lim * (1 + 1e-9))
                if certain.all():
                    rest = m - done
                    x_prev = np.linalg.matrix_power(A, rest - 1) @ (x - xs) + xs
                    x_end = A @ (x_prev - xs) + xs
                    if not (np.isfinite(x_end).all() and np.isfinite(x_prev).all()):
                        raise FloatingPointError("the observer state would become non-finite")
                    u_last = saturate_all(-(self.K @ x_prev), lim) if rest > 1 else np.copy(self.u)
                    self.set_state(x_end)
                    return u_last
            if done >= self.TRANSIENT_MAX:
                raise FloatingPointError(f"no regime of the saturated loop is certain after {done} samples of the "
                                         "step (split the step)")
            u_last = self.step(y)
            done += 1
        return u_last


class DirectFeedback:
    """Direct output feedback ``u_{k+1} = sat(−g y_k)``: one sample of computation delay.

    The delay keeps the loop free of algebraic coupling, as for the observer
    compensator. ``gain`` ``g`` [V/V]; with several sensor/actuator pairs an
    array, one gain per pair (decentralised: pair ``k``'s actuator is fed
    from pair ``k``'s sensor alone), and ``y``, ``u`` arrays too.

    Parameters
    ----------
    gain : float or array_like
        ``g`` [V/V] (one per pair for several).
    sample_period : float
        [s].
    voltage_limit : float
        The saturation limit [V].
    u_next : float or array_like, optional
        The command of the current sample [V] (default 0).
    """

    def __init__(self, gain, sample_period: float, voltage_limit: float, u_next=0.0):
        self._m = 1 if np.ndim(gain) == 0 else int(np.size(gain))
        self.gain = float(gain) if self._m == 1 and np.ndim(gain) == 0 else np.array(gain, dtype=float)
        self.sample_period, self.voltage_limit = sample_period, voltage_limit
        self._command = self._command_one if np.ndim(self.gain) == 0 else self._command_each
        self.u_next = u_next  # the command of the current sample (``u``, the name the slaves' hot path reads)

    @property
    def n_channels(self) -> int:
        """The number of commands and measurements (one per sensor/actuator pair)."""
        return self._m

    @property
    def u_next(self):
        return self.u

    @u_next.setter
    def u_next(self, value) -> None:
        if np.ndim(self.gain) == 0:
            self.u = float(value)
        else:
            self.u = np.broadcast_to(np.asarray(value, dtype=float), (self._m,)).copy()

    def _command_one(self, y):
        return saturate(-self.gain * y, self.voltage_limit)

    def _command_each(self, y):
        return saturate_all(-self.gain * np.asarray(y, dtype=float), self.voltage_limit)

    def reset(self) -> None:
        """Set the command of the current sample to 0."""
        self.u_next = 0.0

    def output(self):
        """The command of the current sample [V].

        Returns
        -------
        float or ndarray
        """
        return self.u

    def step(self, y):
        """Advance one sample with measurement ``y_k`` [V]; return the command of this sample [V].

        Parameters
        ----------
        y : float or array_like
            The measurement ``y_k`` [V].

        Returns
        -------
        float or ndarray
            The command ``u_k``, computed from ``y_{k-1}``.
        """
        u = self.u
        self.u = self._command(y)
        return u

    def run(self, y, m: int):
        """``m`` samples with ``y`` held, in O(1): every command after the first is ``sat(−g y)``.

        Parameters
        ----------
        y : float or array_like
            The held measurement [V].
        m : int
            The number of samples (at least 1).

        Returns
        -------
        float or ndarray
            The command of the last sample [V].
        """
        u = self.u if m == 1 else self._command(y)
        self.u = self._command(y)
        return u
