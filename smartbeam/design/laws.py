"""Control laws beyond pole placement, designed at build time: LQG and positive position feedback.

Every law is a discrete linear compensator at ``T_s`` of the form the FMUs run
(:class:`~smartbeam.runtime.laws.ObserverCompensator`)::

    x⁺ = Φ x + Γ u + L (y − C x),     u = sat(−K x, ±V_max)

so both runtimes (Python and C) run any of them unchanged, the closed-form
long-step jump included, and the saturated command is what the law's own state
sees (no wind-up).

**LQG** (``lqg``): on the reduced model, in *energy coordinates* -- per
retained mode ``(ω ξ, ξ̇)``, where ``ξ`` is the mode's displacement scaled so
that its modal input equals the full model's mass-normalised one -- so that the
retained modes' energy is ``½|z|²``. The discrete LQR (``control.dlqr``) minimises
``Σ q E/E0 + r (u/V_max)²`` (``E0`` the energy of the reference release: the
weights are dimensionless); the steady-state Kalman predictor (``control.dlqe``,
the prediction form above) assumes white noise on every energy coordinate and on
the sensor, with levels relative to the reference release.

**PPF** (``ppf``; Goh & Caughey 1985, Fanson & Caughey 1990): one second-order
filter per retained mode, ``ξ̈ᵢ + 2ζ_f ωᵢ ξ̇ᵢ + ωᵢ² ξᵢ = ωᵢ² z``, fed with the
position signal ``z`` and fed back positively, ``u = Σ gᵢ ξᵢ``. The sensor
measures strain *rate*, so ``z`` is its leaky integral ``ż = V_s − ε z`` (a
pure integral would hold the release's initial offset for ever). Tuning rule:
``ωᵢ`` the retained modes' frequencies, ``ζ_f = ppf_damping``, equal gains
summing to ``γ/P0`` with ``P0 = pᵀK⁻¹h`` the static gain from actuator voltage to
the integrated sensor and ``γ = ppf_gain_fraction < 1`` -- ``1/P0`` is PPF's static
stability bound, exact for the textbook position form with a collocated pair
(:func:`ppf_gain_bound`) -- then halved until the loop with the full plant is
stable (:func:`design_ppf`: the washout, the sampling and a non-collocated pair
move the bound). The continuous compensator is discretised by ZOH, exact for the
sampled (held) sensor signal; like every law here it acts one sample after it
measures.

**PID** (``pid``; the lineage of the study applied PID control to this beam,
Chegini et al. 2011; the tuning rule here is ours): per pair (decentralised),
on its own
strain-rate signal ``y``, ``u = −(K_p y + K_i ζ + K_d ẏ_f)`` with a leaky
integral ``ζ̇ = y − ε ζ`` (``ε`` = the lowest design mode ``ω₁``; a pure
integral of a rate signal would hold the release's offset for ever, as for
PPF) and a filtered derivative ``ẏ_f = s/(1 + s T_f) y``, ``T_f = 1/(2 ω_max)``.
The rule is *first-order modal damping assignment* on the sampled loop: a
lightly damped mode of the sampled plant, pole ``z_i`` and residue ``R_i``
of the actuator → sensor channel, under ``u = −H(z) y`` (``H`` the discrete
PID with its one-sample delay) moves by ``Δz_i ≈ −R_i H(z_i)`` (the root of
``1 + G(z) H(z) = 0`` near ``z_i`` to first order), i.e.
``Δs_i = Δz_i/(z_i T)``, which is linear in ``(K_p, K_i, K_d)``: the three
gains put ``Re Δs = −(ζ_d − ζ) ω`` on the design model's retained modes
(three for the default order 6; a least-squares fit for more, the smallest
gains for fewer; with several pairs the pairs' shifts add, and one
assignment finds the smallest gains of all pairs together),
``ζ_d = target_damping_ratio``. The
perturbation holds for small changes only, and the unmodelled modes are
not in it, so the gains are then halved (at most :data:`PPF_BACK_OFF_MAX`
times) until the loop with the full plant is stable; ``gain_fraction``
records the fraction kept. Anti-windup by back-calculation (Åström &
Hägglund, *Advanced PID Control*, ISA 2006): while the command saturates, the
integral is corrected by ``(T/T_t)(u − v)`` (``v`` the command before
saturation), so the command before saturation does not run away from the
limit. The tracking time is the leaky integral's own, ``T_t = 1/ε`` (the
deadbeat ``T_t = T`` locked the reference release into a saturated limit
cycle). The leaky integral and the derivative filter are ZOH-discretised
(exact for the held sample).
"""
from __future__ import annotations

import warnings

import control
import numpy as np

from ..runtime.config import ControllerSettings, SmartBeamConfig
from ..runtime.fem import assemble
from ..runtime.laws import ObserverCompensator
from ..runtime.model import initial_state, sensor_actuator_matrices
from .compensator import closed_loop_poles, design_compensator, simulate
from .reduction import DroppedModeWarning, reduce_model
from .statespace import full_modal_model, sampled_plant, zoh

__all__ = ["energy_coordinates", "reference_energy", "lqg_gains", "design_lqg", "design_ppf", "ppf_gain_bound",
           "ppf_gain_bounds", "pid_gains", "pid_compensator", "design_pid",
           "ppf_continuous", "design_law", "DESIGNED_LAWS", "PPF_BACK_OFF_MAX"]

#: The laws a build designs (``direct`` needs no design).
DESIGNED_LAWS = ("pole_placement", "lqg", "ppf", "pid")


def energy_coordinates(A_r, B_r, config: SmartBeamConfig) -> np.ndarray:
    """``S`` with ``z = S x``: per mode of ``A_r`` (ascending frequency) ``(ω ξ, ξ̇)``.

    Each complex pole pair of ``A_r`` spans a real 2-D invariant subspace; in it
    ``ξ = r x`` with ``r B = 0`` (so ``ξ̇`` carries no input) scaled so that ``ξ̈``
    gets the input gain of the full model's mass-normalised mode of nearest
    frequency. For a modal reduction ``ξ`` is that mode's ``η`` exactly.

    Parameters
    ----------
    A_r, B_r : array_like
        The continuous-time reduced model (``B_r`` one column per pair; with several, each mode's ``ξ`` is
        scaled by the pair whose full-model modal input is the largest, and ``r B = 0`` holds for that
        pair's column).
    config : SmartBeamConfig
        The plant's configuration.

    Returns
    -------
    ndarray, shape (r, r)
        ``S``, invertible.

    Raises
    ------
    ValueError
        If ``A_r`` has a real pole (no oscillatory mode to weigh).
    """
    A = np.asarray(A_r, dtype=float)
    B = np.asarray(B_r, dtype=float).reshape(A.shape[0], -1)
    lam, V = np.linalg.eig(A)
    if np.any(np.abs(lam.imag) <= 1e-12 * np.abs(lam)):
        raise ValueError("the reduced model has a real pole: energy coordinates need oscillatory modes only")
    Vinv = np.linalg.inv(V)
    mm = full_modal_model(config)
    w_full = np.sqrt(mm.w2)
    b_all = mm.b[:, :B.shape[1]]
    rows = []
    for i in np.argsort(np.abs(lam)):
        if lam[i].imag <= 0:
            continue
        P = np.vstack([2 * Vinv[i].real, -2 * Vinv[i].imag])  # block coordinates of x
        W = np.column_stack([V[:, i].real, V[:, i].imag])
        w = abs(lam[i])
        k = int(np.argmin(np.abs(w_full - w)))
        j = int(np.argmax(np.abs(b_all[k])))  # several pairs: scaled by the pair that drives the mode most
        Ak, Bk = P @ A @ W, P @ B[:, j:j + 1]
        r = np.array([-Bk[1, 0], Bk[0, 0]])
        beta = float(r @ Ak @ Bk[:, 0])
        r = r * (b_all[k, j] / beta)
        rows += [w * (r @ P), r @ Ak @ P]
    return np.array(rows)


def reference_energy(config: SmartBeamConfig) -> float:
    """``E0``: the modal energy ``½ Σ ωᵢ² ηᵢ²`` of the reference release (at rest, ``w_tip = w0``).

    Parameters
    ----------
    config : SmartBeamConfig
        The plant's configuration.

    Returns
    -------
    float
    """
    mm = full_modal_model(config)
    n = mm.w2.shape[0]
    eta = mm.to_modal(initial_state(mm.model))[:n]
    return float(0.5 * np.sum(mm.w2 * eta**2))


def _peak_sensor_voltage(config: SmartBeamConfig, settings: ControllerSettings) -> np.ndarray:
    """Peak ``|V_s|`` of the free reference release over its first second, per sensor."""
    r = simulate(config, None, stop_time=1.0, step_size=settings.sample_period)
    names = [c for c in r.dtype.names or () if c.startswith("sensor_voltage")]
    return np.array([np.abs(r[c]).max() for c in names])


def design_lqg(A_r, B_r, C_r, config: SmartBeamConfig, settings: ControllerSettings) -> ObserverCompensator:
    """The discrete LQG compensator on the reduced model (see the module docstring).

    Parameters
    ----------
    A_r, B_r, C_r : array_like
        The continuous-time reduced model (with several pairs: every actuator weighed alike by
        ``r (u_k/V_max)²`` and every sensor's noise relative to its own peak).
    config : SmartBeamConfig
        The plant's configuration.
    settings : ControllerSettings
        The controller's settings.

    Returns
    -------
    ObserverCompensator
    """
    A = np.asarray(A_r, dtype=float)
    B = np.asarray(B_r, dtype=float).reshape(A.shape[0], -1)
    C = np.asarray(C_r, dtype=float).reshape(-1, A.shape[0])
    m = B.shape[1]
    S = energy_coordinates(A, B, config)
    Si = np.linalg.inv(S)
    T = settings.sample_period
    Phi, Gam = zoh(S @ A @ Si, S @ B, T)
    Cz = C @ Si
    n = A.shape[0]
    E0 = reference_energy(config)
    # J = Σ q E/E0 + r (u/V_max)², E = ½|z|²; scaled by V_max²/r so that the input weight is 1 (the DARE's
    # conditioning)
    Q = settings.lqg_state_weight * 0.5 * np.eye(n) / E0 * settings.voltage_limit**2 / settings.lqg_input_weight
    sw = settings.lqg_process_noise * np.sqrt(2 * E0)
    sv = settings.lqg_sensor_noise * _peak_sensor_voltage(config, settings)
    K, L = lqg_gains(Phi, Gam, Cz, Q, np.eye(m), sw**2 * np.eye(n), np.diag(sv**2))
    return ObserverCompensator(Phi, Gam, Cz, K, L, T, settings.voltage_limit,
                               np.linalg.eigvals(Phi - Gam @ K), np.linalg.eigvals(Phi - L @ Cz))


def lqg_gains(Phi, Gam, C, Q, R, W, V):
    """``(K, L)``: the discrete LQR gain for ``Σ xᵀQx + uᵀRu`` (``control.dlqr``) and the steady-state
    Kalman *predictor* gain for white process noise of covariance ``W`` on every state and sensor noise
    of covariance ``V`` (``control.dlqe``: ``x̂⁺ = Φ x̂ + Γ u + L (y − C x̂)``).

    scipy's Riccati solvers are used: SLICOT's (slycot) refused the reduced beam models'
    lightly damped poles ("roundoff changed values of some complex eigenvalues").

    Parameters
    ----------
    Phi, Gam, C : ndarray
        The discrete-time model (``Gam`` one column and ``C`` one row per pair).
    Q, R : ndarray
        The LQR weights of the state and the input.
    W, V : ndarray
        The covariances of the process noise (on every state) and of the sensor noise.

    Returns
    -------
    K : ndarray, shape (m, n)
    L : ndarray, shape (n, m)
    """
    K, _, _ = control.dlqr(Phi, Gam, Q, R, method="scipy")
    L, _, _ = control.dlqe(Phi, np.eye(np.shape(Phi)[0]), C, W, V, method="scipy")
    return np.asarray(K), np.asarray(L)


def ppf_gain_bound(config: SmartBeamConfig) -> float:
    """``1/P0``: PPF's static stability bound on the filters' total gain [V per V·s of integrated sensor].

    ``P0 = pᵀ K⁻¹ h`` is the static gain from actuator voltage to the integrated sensor signal
    ``pᵀq``. With a collocated pair (``h ∝ p``, the ``moment_pair`` actuator) the closed loop of
    the position PPF is stable for every total gain below ``1/P0`` and unstable above it
    (Fanson & Caughey 1990): the static stiffness ``K − h g pᵀ`` must stay positive definite.

    Parameters
    ----------
    config : SmartBeamConfig
        The plant's configuration.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        If ``P0 = 0`` (the patch neither senses nor actuates statically).
    """
    bounds = ppf_gain_bounds(config)
    if bounds.shape[0] > 1:
        raise ValueError(f"the beam has {bounds.shape[0]} sensor/actuator pairs: use ppf_gain_bounds")
    return float(bounds[0])


def ppf_gain_bounds(config: SmartBeamConfig) -> np.ndarray:
    """Per pair ``k``, ``1/P0_k`` with ``P0_k = p_kᵀ K⁻¹ h_k``: :func:`ppf_gain_bound` of each pair alone
    (the decentralised PPF of several pairs gives pair ``k`` filters of total gain ``γ/P0_k``).

    Parameters
    ----------
    config : SmartBeamConfig
        The plant's configuration.

    Returns
    -------
    ndarray, shape (max(n_pairs, 1),)

    Raises
    ------
    ValueError
        If a pair's ``P0 = 0`` (it neither senses nor actuates statically).
    """
    model = assemble(config)
    P, H = sensor_actuator_matrices(model)
    P0 = np.array([float(P[:, k] @ np.linalg.solve(model.K, H[:, k])) for k in range(P.shape[1])])
    for k, v in enumerate(P0):
        if v == 0.0:
            where = f"pair {k + 1}" if P0.size > 1 else "the patch"
            raise ValueError(f"{where} neither senses nor actuates statically (P0 = 0): no PPF bound")
    return 1.0 / P0


def ppf_continuous(frequencies, config: SmartBeamConfig, settings: ControllerSettings, washout: bool = True,
                   gain_fraction: float | None = None):
    """The continuous PPF compensator ``(A, B, Kc)``: ``ẋ = A x + B y``, ``u = Kc x``.

    ``washout=True``: ``x = [z, ξ₁, ξ̇₁, …]`` fed with the strain-rate sensor (``ż = y − ε z``);
    ``False``: ``x = [ξ₁, ξ̇₁, …]`` fed with a position signal ``y`` directly (the textbook form).
    ``gain_fraction``: ``γ`` instead of ``settings.ppf_gain_fraction`` (any value, to probe the bound).

    Parameters
    ----------
    frequencies : array_like
        The filters' angular frequencies [rad/s].
    config : SmartBeamConfig
        The plant's configuration.
    settings : ControllerSettings
        The controller's settings.
    washout : bool, optional
        The strain-rate form with its washout state (default) or the position form.
    gain_fraction : float, optional
        ``γ`` instead of ``settings.ppf_gain_fraction``.

    Returns
    -------
    A, B, Kc : ndarray
        With several pairs block-diagonal: pair ``k``'s bank of filters is fed by its sensor and drives its
        actuator, with total gain ``γ/P0_k`` (decentralised PPF).
    """
    w = np.asarray(frequencies, dtype=float)
    n = w.shape[0]
    zf = settings.ppf_damping
    gamma = settings.ppf_gain_fraction if gain_fraction is None else gain_fraction
    bounds = ppf_gain_bounds(config)
    off = 1 if washout else 0
    N1 = off + 2 * n  # one pair's filter bank
    m = bounds.shape[0]
    A = np.zeros((m * N1, m * N1))
    B = np.zeros((m * N1, m))
    Kc = np.zeros((m, m * N1))
    for k in range(m):
        g = gamma * bounds[k] / n
        o = k * N1
        if washout:
            A[o, o] = -settings.ppf_washout * w.min()
            B[o, k] = 1.0
        for i, wi in enumerate(w):
            a = o + off + 2 * i
            A[a, a + 1] = 1.0
            A[a + 1, a] = -wi**2
            A[a + 1, a + 1] = -2 * zf * wi
            if washout:
                A[a + 1, o] = wi**2
            else:
                B[a + 1, k] = wi**2
            Kc[k, a] = g
    return A, B, Kc


#: Most halvings of the PPF gain fraction in search of a loop that is stable with the full plant.
PPF_BACK_OFF_MAX = 6


def design_ppf(frequencies, config: SmartBeamConfig, settings: ControllerSettings,
               back_off: bool = True) -> ObserverCompensator:
    """The discrete PPF compensator for the mode ``frequencies`` [rad/s] (see the module docstring).

    ``1/P0`` bounds the textbook position form only: the leaky integral and the sampling move the bound
    of the law as run (with a collocated pair its continuous loop loses stability from ``γ ≈ 0.93``; at
    1 ms it is stable beyond 1), and with the reference's non-collocated pair there is none. So, with
    ``back_off``, ``γ`` starts at ``ppf_gain_fraction`` and is halved (at most :data:`PPF_BACK_OFF_MAX`
    times) until the loop with the full plant of ``config`` is stable; the result carries the ``γ`` used as
    ``gain_fraction`` (if no ``γ`` is stable, the last one: the build records it as unstable and the FMU
    refuses it).

    Parameters
    ----------
    frequencies : array_like
        The modes' angular frequencies [rad/s], one filter each.
    config : SmartBeamConfig
        The plant's configuration.
    settings : ControllerSettings
        The controller's settings.
    back_off : bool, optional
        Halve ``γ`` until the loop is stable (see above).

    Returns
    -------
    ObserverCompensator
        With ``gain_fraction`` the ``γ`` used.
    """
    T = settings.sample_period
    gamma = settings.ppf_gain_fraction
    for k in range(PPF_BACK_OFF_MAX + 1 if back_off else 1):
        A, B, Kc = ppf_continuous(frequencies, config, settings, gain_fraction=gamma)
        Phi, Gam = zoh(A, B, T)
        N = A.shape[0]
        # x⁺ = Φ x + Γ_y y, u = Kc x: the observer form with Γ = 0, C = 0, L = Γ_y, K = −Kc
        m = Gam.shape[1]
        comp = ObserverCompensator(Phi, np.zeros((N, m)), np.zeros((m, N)), -Kc, Gam, T, settings.voltage_limit,
                                   np.linalg.eigvals(Phi), np.zeros(0, dtype=complex), gain_fraction=gamma)
        if not back_off or np.abs(closed_loop_poles(config, comp)).max() < 1 or k == PPF_BACK_OFF_MAX:
            return comp
        gamma *= 0.5
    raise AssertionError("unreachable")


def pid_gains(modes, config: SmartBeamConfig, settings: ControllerSettings):
    """The PID rule's gains for each pair (see the module docstring).

    With several pairs the modes' first-order shifts add over the pairs (each pair's PID acts on its own
    channel, but every pair moves every mode), so one assignment solves for all ``3p`` gains: the smallest
    (in column-scaled norm) that put the target on the modes together.

    Parameters
    ----------
    modes : sequence of int
        The full-model modes (1-based) the gains assign damping to: the design model's retained modes.
    config : SmartBeamConfig
        The plant's configuration.
    settings : ControllerSettings
        The controller's settings (``target_damping_ratio``, ``sample_period``).

    Returns
    -------
    gains : ndarray, shape (m, 3)
        ``(K_p [V/V], K_i [V/(V s)], K_d [V s/V])`` per pair.
    eps : float
        The integral's leak ``ε`` [1/s].
    Tf : float
        The derivative filter's time constant [s].
    """
    mm = full_modal_model(config)
    m = mm.n_channels
    idx = np.asarray(sorted(modes), dtype=int) - 1
    w, c = np.sqrt(mm.w2[idx]), mm.c[idx]
    eps, Tf = float(w.min()), float(1.0 / (2.0 * w.max()))
    T = settings.sample_period
    plant = sampled_plant(config, T)
    N = plant.Eq.shape[1]
    a, cq, b, d = plant.Eq[0, idx], plant.Eq[1, idx], plant.Ev[0, idx], plant.Ev[1, idx]  # Φ_i = [[a, b], [c, d]]
    tr, det = a + d, a * d - b * cq
    z = tr / 2 + 1j * np.sqrt(np.maximum(det - tr**2 / 4, 0.0))  # each mode's sampled pole, upper half plane
    # the unit PID terms' transfers H(z) = K (zI − A)⁻¹ L from y to v at the poles (A: the unsaturated PID)
    unit = [pid_compensator(np.eye(3)[j], eps, Tf, settings, tracking_time=np.inf) for j in range(3)]
    H = np.array([[(u.K @ np.linalg.solve(zi * np.eye(3) - u.Phi, u.L))[0, 0] for u in unit] for zi in z])
    target = -np.maximum(settings.target_damping_ratio - c / (2 * w), 0.0) * w  # Re Δs per mode
    blocks = []
    for k in range(m):  # the pairs' shifts add to first order: one assignment for all their gains
        g0, g1, cs = plant.Gamma[idx, k], plant.Gamma[N + idx, k], plant.C[k, N + idx]
        residue = cs * (cq * g0 + (z - a) * g1) / (z - np.conj(z))  # of pair k's sampled mode i at z_i
        blocks.append((-residue[:, None] * H / (z[:, None] * T)).real)  # Re Δs_i per unit gain of pair k
    rows = np.hstack(blocks)
    scale = np.linalg.norm(rows, axis=0)
    scale[scale == 0.0] = 1.0
    sol, *_ = np.linalg.lstsq(rows / scale, target, rcond=None)
    return (sol / scale).reshape(m, 3), eps, Tf


def pid_compensator(gains, eps: float, Tf: float, settings: ControllerSettings,
                    gain_fraction: float = 1.0, tracking_time: float | None = None) -> ObserverCompensator:
    """The discrete PID of :func:`pid_gains` in the compensator form the FMUs run.

    Per pair the state is ``[y_k, ζ, x_f]`` (the last sample, the leaky integral and the derivative filter's
    state, ``ẏ_f = (y − x_f)/T_f``), ``v = −(K_p + K_d/T_f) y_k − K_i ζ + (K_d/T_f) x_f``, and the
    back-calculation ``ζ⁺ −= (T/(T_t K_i)) (u − v)`` enters as ``Γ`` and a term of ``Φ``: it vanishes while
    the command does not saturate.

    Parameters
    ----------
    gains : array_like, shape (m, 3)
        ``(K_p, K_i, K_d)`` per pair.
    eps, Tf : float
        The integral's leak [1/s] and the derivative filter's time constant [s].
    settings : ControllerSettings
        The controller's settings (``sample_period``, ``voltage_limit``).
    gain_fraction : float, optional
        The gains are scaled by this (the rule's back-off); recorded on the result.
    tracking_time : float, optional
        The back-calculation's ``T_t`` [s] (default ``1/ε``; ``inf``: no anti-windup).

    Returns
    -------
    ObserverCompensator
    """
    G = np.atleast_2d(np.asarray(gains, dtype=float)) * gain_fraction
    m = G.shape[0]
    T = settings.sample_period
    Pc, Gc = zoh(np.diag([-eps, -1.0 / Tf]), np.array([[1.0], [1.0 / Tf]]), T)
    Phi = np.zeros((3 * m, 3 * m))
    Gam = np.zeros((3 * m, m))
    K = np.zeros((m, 3 * m))
    L = np.zeros((3 * m, m))
    Tt = 1.0 / eps if tracking_time is None else float(tracking_time)
    for k, (Kp, Ki, Kd) in enumerate(G):
        o = 3 * k
        Phi[o + 1:o + 3, o + 1:o + 3] = Pc
        L[o, k], L[o + 1, k], L[o + 2, k] = 1.0, Gc[0, 0], Gc[1, 0]
        K[k, o:o + 3] = [Kp + Kd / Tf, Ki, -Kd / Tf]
        if Ki != 0.0 and np.isfinite(Tt):  # back-calculation: ζ⁺ −= a (u − v), v = −K x
            a = T / (Tt * Ki)
            Phi[o + 1] -= a * K[k]
            Gam[o + 1, k] = -a
    return ObserverCompensator(Phi, Gam, np.zeros((m, 3 * m)), K, L, T, settings.voltage_limit,
                               np.linalg.eigvals(Phi), np.zeros(0, dtype=complex), gain_fraction=gain_fraction)


def design_pid(modes, config: SmartBeamConfig, settings: ControllerSettings,
               back_off: bool = True) -> ObserverCompensator:
    """The discrete PID of every pair, tuned on ``modes`` and backed off until stable (module docstring).

    Parameters
    ----------
    modes : sequence of int
        The full-model modes (1-based) to damp: the design model's retained modes.
    config : SmartBeamConfig
        The plant's configuration.
    settings : ControllerSettings
        The controller's settings.
    back_off : bool, optional
        Halve the gains (at most :data:`PPF_BACK_OFF_MAX` times) until the loop with the full plant is stable;
        the result's ``gain_fraction`` is the fraction kept (the last one tried if none is stable: the build
        records it as unstable and the FMU refuses it).

    Returns
    -------
    ObserverCompensator
    """
    gains, eps, Tf = pid_gains(modes, config, settings)
    fraction = 1.0
    for k in range(PPF_BACK_OFF_MAX + 1 if back_off else 1):
        comp = pid_compensator(gains, eps, Tf, settings, fraction)
        if not back_off or np.abs(closed_loop_poles(config, comp)).max() < 1 or k == PPF_BACK_OFF_MAX:
            return comp
        fraction *= 0.5
    raise AssertionError("unreachable")


def design_law(law: str, config: SmartBeamConfig, settings: ControllerSettings, reduced=None) -> ObserverCompensator:
    """The compensator of a designed ``law`` (:data:`DESIGNED_LAWS`) for ``config``: on ``reduced`` (a
    :class:`~.reduction.ReducedModel`), by default the reduction ``settings.reduction_method`` of order
    ``settings.reduction_order``. What the controller FMU's build makes for each law and method.

    Parameters
    ----------
    law : str
        One of :data:`DESIGNED_LAWS`.
    config : SmartBeamConfig
        The plant's configuration.
    settings : ControllerSettings
        The controller's settings.
    reduced : ReducedModel, optional
        The design model (default: reduced as ``settings`` says).

    Returns
    -------
    ObserverCompensator

    Raises
    ------
    ValueError
        If ``law`` is not a designed law.
    """
    if reduced is None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DroppedModeWarning)
            reduced = reduce_model(config, settings.reduction_order, settings.reduction_method)
    if law == "pole_placement":
        return design_compensator(reduced.A, reduced.B, reduced.C, settings)
    if law == "lqg":
        return design_lqg(reduced.A, reduced.B, reduced.C, config, settings)
    if law == "ppf":
        return design_ppf([2 * np.pi * m.reduced_frequency_hz for m in reduced.retained], config, settings)
    if law == "pid":
        return design_pid(reduced.retained_modes, config, settings)
    raise ValueError(f"control_law = {law!r} has no design: the designed laws are {', '.join(DESIGNED_LAWS)}")
