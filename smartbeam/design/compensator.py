"""Digital output-feedback compensator by pole placement: the design, made at build time.

The reduced model is discretised with zero-order hold at ``T_s``; each retained
mode keeps its natural frequency and gets the target damping ratio; the
state-feedback gain ``K`` and the prediction-observer gain ``L`` come from
robust pole assignment (``control.place``, Tits–Yang as MATLAB ``place``). The
saturated actuator command is what the observer sees (no wind-up). The
monolithic closed-loop simulation here is the reference the co-simulation
is checked against.
"""
from __future__ import annotations

import numpy as np

from ..runtime.config import ControllerSettings, SmartBeamConfig
from ..runtime.interface import RESULT_COLUMNS
from ..runtime.laws import DirectFeedback, ObserverCompensator
from ..runtime.model import initial_state, modal_model
from ..runtime.plant import DiscretePlant
from .statespace import state_space_matrices, zoh

__all__ = [
    "ObserverCompensator",
    "DirectFeedback",
    "design_poles",
    "design_compensator",
    "closed_loop_poles",
    "direct_gain_interval",
    "simulate",
    "RESULT_COLUMNS",
]

def design_poles(A_r: np.ndarray, settings: ControllerSettings):
    """Continuous regulator and observer poles for the reduced model ``A_r``.

    Each pole pair ``λ`` of ``A_r`` keeps its natural frequency ``ω = |λ|``
    and gets ``s = −ζ ω ± j ω √(1 − ζ²)``, with ``ζ = ζ_d`` for the regulator
    and ``ζ = observer_speed · ζ_d`` for the observer: the observer's decay
    rate is ``observer_speed`` times the regulator's at the same frequency.
    (Scaling the whole pole radially instead also raises the observer's
    frequencies, and with them the spillover into the unmodelled modes: for
    the reference case that destabilised mode 4.)
    """
    lam = np.linalg.eigvals(A_r)
    zeta_r = settings.target_damping_ratio
    zeta_o = settings.observer_damping_ratio
    reg, obs = [], []
    for l in lam:
        w = abs(l)
        if abs(l.imag) > 1e-12 * max(w, 1.0):
            sg = np.sign(l.imag)
            reg.append(-zeta_r * w + 1j * sg * w * np.sqrt(1 - zeta_r**2))
            obs.append(-zeta_o * w + 1j * sg * w * np.sqrt(1 - zeta_o**2))
        else:  # a real reduced pole: keep it for the regulator, speed it up for the observer
            reg.append(complex(l.real, 0.0))
            obs.append(complex(settings.observer_speed * l.real, 0.0))
    return np.array(reg), np.array(obs)


def design_compensator(A_r, B_r, C_r, settings: ControllerSettings) -> ObserverCompensator:
    """Design the discrete observer-based compensator.

    The reduced model is discretised with zero-order hold at ``T_s``; each
    retained mode keeps its natural frequency and gets the target damping
    ratio (:func:`design_poles`); ``K`` and the prediction observer's ``L``
    come from ``control.place`` (Tits–Yang robust assignment, as MATLAB
    ``place``).

    Parameters
    ----------
    A_r, B_r, C_r : array_like
        Continuous reduced model (SISO: ``B_r`` one column, ``C_r`` one row).
    settings : ControllerSettings

    Returns
    -------
    ObserverCompensator
    """
    import control

    A_r = np.asarray(A_r, dtype=float)
    B_r = np.asarray(B_r, dtype=float).reshape(A_r.shape[0], 1)
    C_r = np.asarray(C_r, dtype=float).reshape(1, A_r.shape[0])
    T = settings.sample_period
    Phi, Gamma = zoh(A_r, B_r, T)
    s_reg, s_obs = design_poles(A_r, settings)
    z_reg, z_obs = np.exp(s_reg * T), np.exp(s_obs * T)
    K = np.asarray(control.place(Phi, Gamma, z_reg))
    L = np.asarray(control.place(Phi.T, C_r.T, z_obs)).T
    return ObserverCompensator(Phi, Gamma, C_r, K, L, T, settings.voltage_limit, z_reg, z_obs)


def closed_loop_poles(config: SmartBeamConfig, compensator: ObserverCompensator | DirectFeedback) -> np.ndarray:
    """z-plane poles of the full plant with the compensator (unsaturated), sorted by modulus.

    Direct feedback ``u[k+1] = −g y[k]`` has the held command as its one state.
    """
    m = state_space_matrices(config)
    Phi, Gam = zoh(m.A, m.B[:, :1], compensator.sample_period)
    Cs = m.C[:1, :]
    c = compensator
    if isinstance(c, DirectFeedback):
        top = np.hstack([Phi, Gam])
        bottom = np.hstack([-c.gain * Cs, np.zeros((1, 1))])
        lam = np.linalg.eigvals(np.vstack([top, bottom]))
        return lam[np.argsort(np.abs(lam))]
    top = np.hstack([Phi, -Gam @ c.K])
    bottom = np.hstack([c.L @ Cs, c.Phi - c.Gamma @ c.K - c.L @ c.C])
    lam = np.linalg.eigvals(np.vstack([top, bottom]))
    return lam[np.argsort(np.abs(lam))]


def direct_gain_interval(config: SmartBeamConfig, sample_period: float, voltage_limit: float = 100.0,
                         rtol: float = 1e-6) -> tuple[float, float]:
    """``(g_min, g_max)``: the interval of gains around 0 for which direct feedback ``u[k+1] = −g V_s[k]`` is
    stable with the full plant (unsaturated; the ends to a relative ``rtol``; ±inf if stable throughout).

    At ``g = 0`` the loop is the damped beam, stable; each side is scanned over decades up to 1e12 (the
    FMU's bound on ``direct_gain``) and the first loss of stability bisected.
    """
    def stable(g):
        return np.abs(closed_loop_poles(config, DirectFeedback(g, sample_period, voltage_limit))).max() < 1

    ends = []
    for sign in (-1.0, 1.0):
        lo, hi = 0.0, None
        for e in range(-3, 13):
            g = sign * 10.0**e
            if not stable(g):
                hi = g
                break
            lo = g
        if hi is None:
            ends.append(sign * np.inf)
            continue
        while abs(hi - lo) > rtol * abs(hi):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if stable(mid) else (lo, mid)
        ends.append(lo)
    return ends[0], ends[1]


def simulate(
    config: SmartBeamConfig,
    compensator: ObserverCompensator | DirectFeedback | None,
    stop_time: float | None = None,
    step_size: float = 1e-3,
    x0: np.ndarray | None = None,
    tip_force=None,
) -> np.ndarray:
    """Monolithic discrete-time simulation of plant (+ compensator), exact plant ZOH.

    At every communication point ``t_k = k h`` the plant outputs and the
    command ``u_k`` held over ``[t_k, t_k + h]`` are recorded; the compensator
    is stepped once per sample, from its reset state, on a copy (the caller's
    object is not touched, so repeated calls agree). ``compensator=None`` is
    open loop. The plant is the FMU's (:class:`~smartbeam.runtime.plant.DiscretePlant`),
    so that a co-simulation of the FMUs equals this to round-off.

    Parameters
    ----------
    stop_time : float, optional
        [s]; default the configuration's experiment stop time.
    step_size : float
        ``h`` [s]; must equal the compensator's sample period when one is given.
    x0 : ndarray, optional
        Initial plant state; default the reference initial condition.
    tip_force : callable or None
        ``tip_force(t) -> F`` [N], sampled at ``t_k`` and held.

    Returns
    -------
    numpy structured array with fields ``time`` and :data:`RESULT_COLUMNS`.
    """
    stop_time = config.experiment.stop_time if stop_time is None else stop_time
    if compensator is not None and not np.isclose(step_size, compensator.sample_period, rtol=1e-12, atol=0):
        raise ValueError(
            f"step_size = {step_size!r} s is invalid: must equal the compensator's sample period "
            f"{compensator.sample_period!r} s"
        )
    if isinstance(compensator, ObserverCompensator):
        compensator = ObserverCompensator.from_design(compensator.to_design())
    elif isinstance(compensator, DirectFeedback):
        compensator = DirectFeedback(compensator.gain, compensator.sample_period, compensator.voltage_limit)
    modal = modal_model(config)
    plant = DiscretePlant(modal, initial_state(modal.model) if x0 is None else x0)
    n_steps = int(round(stop_time / step_size))
    out = np.zeros(n_steps + 1, dtype=[("time", float)] + [(c, float) for c in RESULT_COLUMNS])
    y = plant.output().tolist()
    for k in range(n_steps + 1):
        t = k * step_size
        u = compensator.step(y[0]) if compensator is not None else 0.0
        out[k] = (t, y[1], y[2], y[0], u)
        if k == n_steps:
            break
        y = plant.step(step_size, u, tip_force(t) if tip_force is not None else 0.0)
    return out
