"""Digital output-feedback compensator by pole placement: the design, made at build time.

The reduced model is discretised with zero-order hold at ``T_s``; each retained
mode keeps its natural frequency and gets the target damping ratio; the
state-feedback gain ``K`` and the prediction-observer gain ``L`` come from
robust pole assignment (``control.place``, Tits–Yang as MATLAB ``place``). The
saturated actuator command is what the observer sees (no wind-up).

With several sensor/actuator pairs the poles do not fix the gains, and
Tits–Yang spends the freedom on well-conditioned eigenvectors: on two pairs
of the 16-element beam it gave regulator gains 100× larger than needed and
a modal design that spilled over into mode 4 (largest closed-loop pole
1.74). For more than one input the gains come from Varga's Schur method
instead (``control.place_varga``, SLICOT ``SB01BD``; A. Varga, "A Schur
method for pole assignment", IEEE Trans. Automatic Control 26(2), 1981),
which moves the poles one block at a time and gave gains 100× smaller and
both designs stable. One pair's gain is unique, so its design is unchanged. The
monolithic closed-loop simulation here is the reference the co-simulation
is checked against.
"""
from __future__ import annotations

import control
import numpy as np
from scipy.optimize import brentq

from ..runtime.config import ControllerSettings, SmartBeamConfig
from ..runtime.interface import RESULT_COLUMNS, result_columns
from ..runtime.laws import DirectFeedback, ObserverCompensator
from ..runtime.model import initial_state
from ..runtime.plant import DiscretePlant
from .statespace import full_modal_model, sampled_plant, zoh

__all__ = [
    "ObserverCompensator",
    "DirectFeedback",
    "design_poles",
    "design_compensator",
    "closed_loop_poles",
    "direct_gain_interval",
    "simulate",
    "result_columns",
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

    Parameters
    ----------
    A_r : ndarray
        The continuous-time reduced model's ``A``.
    settings : ControllerSettings
        The controller's settings.

    Returns
    -------
    regulator, observer : ndarray of complex
        One pole per eigenvalue of ``A_r``, in its order.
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
    ``place``), for several pairs from ``control.place_varga`` (see the module
    docstring).

    Parameters
    ----------
    A_r, B_r, C_r : array_like
        Continuous reduced model (``B_r`` one column and ``C_r`` one row per sensor/actuator pair; with
        several, ``control.place`` assigns the poles with the inputs' freedom used for robustness and the
        observer sees every sensor).
    settings : ControllerSettings

    Returns
    -------
    ObserverCompensator
    """
    A_r = np.asarray(A_r, dtype=float)
    B_r = np.asarray(B_r, dtype=float).reshape(A_r.shape[0], -1)
    C_r = np.asarray(C_r, dtype=float).reshape(-1, A_r.shape[0])
    T = settings.sample_period
    Phi, Gamma = zoh(A_r, B_r, T)
    s_reg, s_obs = design_poles(A_r, settings)
    z_reg, z_obs = np.exp(s_reg * T), np.exp(s_obs * T)
    if Gamma.shape[1] == 1:  # one input: the gain is unique (Tits-Yang gives it, as MATLAB place)
        K = np.asarray(control.place(Phi, Gamma, z_reg))
        L = np.asarray(control.place(Phi.T, C_r.T, z_obs)).T
    else:  # several pairs: the freedom left is spent on small gains (see the module docstring)
        K = np.asarray(control.place_varga(Phi, Gamma, z_reg, dtime=True))
        L = np.asarray(control.place_varga(Phi.T, C_r.T, z_obs, dtime=True)).T
    return ObserverCompensator(Phi, Gamma, C_r, K, L, T, settings.voltage_limit, z_reg, z_obs)


def closed_loop_poles(config: SmartBeamConfig, compensator: ObserverCompensator | DirectFeedback) -> np.ndarray:
    """z-plane poles of the full plant with the compensator (unsaturated), sorted by modulus.

    The plant is :func:`~.statespace.sampled_plant` (computed once per configuration and sample period, in
    modal coordinates; the poles do not depend on the coordinates). Direct feedback ``u[k+1] = −g y[k]``
    has the held command as its one state.

    Parameters
    ----------
    config : SmartBeamConfig
        The plant's configuration.
    compensator : ObserverCompensator or DirectFeedback

    Returns
    -------
    ndarray of complex
        Ascending modulus; the loop is stable if all are inside the unit circle.
    """
    c = compensator
    key: tuple
    if isinstance(c, DirectFeedback):
        key = (config, c.sample_period, "direct", np.ascontiguousarray(c.gain, dtype=float).tobytes())
    else:
        key = (config, c.sample_period, "observer",
               *(np.ascontiguousarray(a, dtype=float).tobytes() for a in (c.Phi, c.Gamma, c.C, c.K, c.L)))
    lam = _POLES.get(key)
    if lam is None:
        p = sampled_plant(config, c.sample_period)
        Phi, Gam, Cs = p.Phi, p.Gamma, p.C
        if isinstance(c, DirectFeedback):
            m = Gam.shape[1]
            top = np.hstack([Phi, Gam])
            bottom = np.hstack([-np.reshape(c.gain, (-1, 1)) * Cs, np.zeros((m, m))])
        else:
            top = np.hstack([Phi, -Gam @ c.K])
            bottom = np.hstack([c.L @ Cs, c.Phi - c.Gamma @ c.K - c.L @ c.C])
        lam = np.linalg.eigvals(np.vstack([top, bottom]))
        lam = lam[np.argsort(np.abs(lam))]
        if len(_POLES) >= 32:
            _POLES.pop(next(iter(_POLES)))
        _POLES[key] = lam
    return lam.copy()


#: The last closed loops' poles (a build asks for the same loop more than once: PPF's back-off, then the record).
_POLES: dict = {}


def _direct_stable(config, g: float, sample_period: float, voltage_limit: float) -> bool:
    return bool(np.abs(closed_loop_poles(config, DirectFeedback(g, sample_period, voltage_limit))).max() < 1)


def _nyquist_crossings(plant) -> np.ndarray:
    """The gains ``g`` at which direct feedback puts a closed-loop pole on the unit circle.

    The loop is ``1 + g L(z)``, ``L(z) = C (zI − Φ)⁻¹ Γ / z`` (the one-sample delay of the held command), so a
    pole sits at ``z = e^{jθ}`` exactly when ``L(e^{jθ})`` is real and ``g = −1/L``. ``Im L`` is sampled on
    a grid refined around every mode's resonance (points at ``θ_d ± σT·k`` over six decades of ``k``), its
    sign changes are refined with ``brentq``, and ``θ = 0`` and ``π`` (where ``L`` is real) are added.
    """
    blocks = np.array([[plant.Eq[0], plant.Ev[0]], [plant.Eq[1], plant.Ev[1]]]).transpose(2, 0, 1)  # (N, 2, 2)
    lam = np.linalg.eigvals(blocks)  # each mode's two z-plane poles
    theta_d = np.abs(np.angle(lam)).ravel()
    r = np.abs(lam).ravel()
    with np.errstate(divide="ignore"):
        width = np.where(r > 0, np.abs(np.log(np.where(r > 0, r, 1.0))), np.pi)  # σT of each pole
    width = np.clip(width, 1e-12, np.pi)
    k = np.concatenate([[0.0], np.geomspace(1e-3, 1e3, 121)])
    pts = [np.linspace(0.0, np.pi, 4001)]
    for th, w in zip(theta_d, width):
        pts.append(th + w * k)
        pts.append(th - w * k)
    grid = np.unique(np.clip(np.concatenate(pts), 0.0, np.pi))

    def im_l(th):
        return float((plant.frequency_response(np.array([th]))[0] / np.exp(1j * th)).imag)

    L = plant.frequency_response(grid) / np.exp(1j * grid)
    im = L.imag
    gains = [-1.0 / L[0].real, -1.0 / L[-1].real]
    for i in np.nonzero(np.sign(im[:-1]) * np.sign(im[1:]) < 0)[0]:
        th = brentq(im_l, grid[i], grid[i + 1], xtol=1e-15, rtol=4 * np.finfo(float).eps)
        Lc = plant.frequency_response(np.array([th]))[0] / np.exp(1j * th)
        gains.append(-1.0 / Lc.real)
    for i in np.nonzero(im[1:-1] == 0.0)[0] + 1:  # a grid point exactly on a crossing
        gains.append(-1.0 / L[i].real)
    g = np.array(gains)
    return g[np.isfinite(g)]


def direct_gain_interval(config: SmartBeamConfig, sample_period: float, voltage_limit: float = 100.0,
                         rtol: float = 1e-6) -> tuple[float, float]:
    """``(g_min, g_max)``: the interval of gains around 0 for which direct feedback ``u[k+1] = −g V_s[k]`` is
    stable with the full plant (unsaturated; ±inf if stable throughout up to 1e12, the FMU's bound on
    ``direct_gain``).

    At ``g = 0`` the loop is the damped beam, stable, and the poles move continuously with ``g``: each end
    is the crossing gain nearest to 0 on its side (:func:`_nyquist_crossings`: O(n) per frequency point).
    Each end is then checked with the closed-loop eigenvalues (stable at ``(1 − rtol)`` times it: no crossing
    nearer to 0 was missed); should the check fail, that side is found by scanning decades and
    bisecting the eigenvalue test to ``rtol`` instead.

    Parameters
    ----------
    config : SmartBeamConfig
        The plant's configuration.
    sample_period : float
        [s].
    voltage_limit : float, optional
        [V], for the stability check's loop (the interval is of the unsaturated loop).
    rtol : float, optional
        The relative accuracy of each end.

    Returns
    -------
    g_min, g_max : float
        [V/V]; ``g_min < 0 < g_max``.
    """
    plant = sampled_plant(config, sample_period)
    crossings = _nyquist_crossings(plant)

    def stable(g):
        return _direct_stable(config, g, sample_period, voltage_limit)

    ends = []
    for sign in (-1.0, 1.0):
        side = crossings[crossings * sign > 0]
        cand = side[np.argmin(np.abs(side))] if side.size else sign * np.inf
        if np.isinf(cand) or abs(cand) > 1e12:
            if stable(sign * 1e12):
                ends.append(sign * np.inf)
                continue
        elif stable(cand * (1 - rtol)):  # no crossing missed on the way (one that only touches still ends it)
            ends.append(float(cand))
            continue
        lo, hi = 0.0, None  # the check failed: scan and bisect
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
    config : SmartBeamConfig
        The plant's configuration.
    compensator : ObserverCompensator, DirectFeedback or None
        The controller (None: open loop).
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
    numpy structured array with fields ``time`` and :func:`result_columns` (:data:`RESULT_COLUMNS` for one
    pair).

    Raises
    ------
    ValueError
        If ``step_size`` is not the compensator's sample period.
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
    modal = full_modal_model(config)
    plant = DiscretePlant(modal, initial_state(modal.model) if x0 is None else x0)
    n_steps = int(round(stop_time / step_size))
    m = modal.n_channels
    if m > 1:
        return _simulate_pairs(plant, compensator, m, n_steps, step_size, tip_force)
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


def _simulate_pairs(plant, compensator, m: int, n_steps: int, step_size: float, tip_force):
    out = np.zeros(n_steps + 1, dtype=[("time", float)] + [(c, float) for c in result_columns(m)])
    y = plant.output()
    zero = np.zeros(m)
    for k in range(n_steps + 1):
        t = k * step_size
        u = np.asarray(compensator.step(np.asarray(y[:m])) if compensator is not None else zero, dtype=float)
        out[k] = (t, y[m], y[m + 1], *y[:m], *u)
        if k == n_steps:
            break
        y = np.asarray(plant.step(step_size, u, tip_force(t) if tip_force is not None else 0.0))
    return out
