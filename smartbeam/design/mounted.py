"""The mounted beam assembled exactly with its support, and the stability of their co-simulation (scipy).

The beam's modal equations (:class:`~smartbeam.runtime.model.ModalModel`) with
the clamp moving at the support's acceleration ``a``, and the support of
``Support.fmu`` (:mod:`smartbeam.runtime.support`) carrying the beam's
``clamp_mass`` and its force ``clamp_force_dynamic``, are one linear system in
``X = [η; η̇; z; ż]`` with the inputs ``U = [V_a, F_tip, F_drive, a_ground]``:

    ``(m + m_c) a = F_drive + f_dyn(η, η̇, V_a, F_tip) − c ż − k z``,
    ``η̈ = b_act V_a + b_tip F_tip − l a − c∘η̇ − ω²∘η``,   ``z̈ = a − a_ground``.

:func:`coupled_model` assembles it (no iteration, no splitting: the reference
the co-simulation is checked against). The co-simulation exchanges ``a`` and
``f_dyn`` at the communication points and holds them over each step (a Jacobi
scheme: the support's ``acceleration`` at ``t_k`` is formed from the beam's
force at ``t_k``, the beam then holds it over the step). Its error is first
order in the step; :func:`coupling_spectral_radius` gives the spectral radius
of one step of the co-simulated pair (below 1: stable), the stability
condition of the scheme for a given beam, support and step.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..runtime.config import SmartBeamConfig
from ..runtime.model import ModalModel, modal_model
from ..runtime.support import SupportModel
from .statespace import sampled_plant

__all__ = ["CoupledModel", "coupled_model", "coupling_spectral_radius", "simulate_coupled", "transmissibility",
           "resonance_peaks"]

#: The coupled model's inputs, in column order of ``B``.
INPUTS = ("actuator_voltage", "tip_force", "drive_force", "ground_acceleration")


@dataclass(frozen=True)
class CoupledModel:
    """``Ẋ = A X + B U`` of the beam on its support, with outputs ``Y = C X + D U``.

    Attributes
    ----------
    A, B, C, D : ndarray
        States ``[η; η̇; z; ż]``, inputs :data:`INPUTS`, outputs ``[tip_displacement, clamp_force, acceleration,
        displacement]`` (the tip relative to the clamp; the force on the support; the support's absolute
        acceleration and its displacement from the ground).
    modal : ModalModel
        The beam's.
    support : SupportModel
        The support's, with ``attached_mass`` = the beam's ``clamp_mass``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    modal: ModalModel
    support: SupportModel


def _one_pair(config: SmartBeamConfig) -> ModalModel:
    """The modal model of a beam of one pair (or none): the mounted beam's models are of one pair so far."""
    if config.n_pairs > 1:
        raise ValueError(f"the beam has {config.n_pairs} sensor/actuator pairs: the mounted beam's models "
                         "(smartbeam.design.mounted) are of one pair so far")
    return modal_model(config)


def _support(mass: float, stiffness: float, damping: float, modal: ModalModel) -> SupportModel:
    return SupportModel(mass, stiffness, damping, modal.clamp_mass)


def coupled_model(config: SmartBeamConfig, support_mass: float, support_stiffness: float,
                  support_damping: float) -> CoupledModel:
    """The beam on its support, assembled exactly (see the module docstring).

    Parameters
    ----------
    config : SmartBeamConfig
        The beam.
    support_mass, support_stiffness, support_damping : float
        The support's ``m`` [kg], ``k`` [N/m] and ``c`` [N s/m].

    Returns
    -------
    CoupledModel
    """
    mm = _one_pair(config)
    sup = _support(support_mass, support_stiffness, support_damping, mm)
    n = mm.w2.size
    N = 2 * n + 2
    M = sup.total_mass
    # a = ra @ X + sa @ U
    ra = np.zeros(N)
    ra[: 2 * n] = mm.C_clamp[0] / M
    ra[2 * n], ra[2 * n + 1] = -sup.stiffness / M, -sup.damping / M
    sa = np.array([mm.D_clamp[0, 0], mm.D_clamp[0, 1], 1.0, 0.0]) / M
    A = np.zeros((N, N))
    B = np.zeros((N, 4))
    i = np.arange(n)
    A[i, n + i] = 1.0
    A[n + i, i] = -mm.w2
    A[n + i, n + i] = -mm.c
    A[n:2 * n] += np.outer(mm.b[:, 2], ra)
    B[n:2 * n, 0], B[n:2 * n, 1] = mm.b[:, 0], mm.b[:, 1]
    B[n:2 * n] += np.outer(mm.b[:, 2], sa)
    A[2 * n, 2 * n + 1] = 1.0
    A[2 * n + 1] = ra
    B[2 * n + 1] = sa - np.array([0.0, 0.0, 0.0, 1.0])
    C = np.zeros((4, N))
    D = np.zeros((4, 4))
    C[0, :n] = mm.C[1, :n]
    # clamp_force = f_dyn - m_c a
    C[1, : 2 * n] = mm.C_clamp[0]
    C[1] -= mm.clamp_mass * ra
    D[1, :2] = mm.D_clamp[0, :2]
    D[1] -= mm.clamp_mass * sa
    C[2], D[2] = ra, sa
    C[3, 2 * n] = 1.0
    return CoupledModel(A, B, C, D, mm, sup)


def simulate_coupled(model: CoupledModel, x0: np.ndarray, inputs: np.ndarray, step: float) -> np.ndarray:
    """The coupled model's outputs at ``t_k = k step``, its inputs held over each step (exact, one ``expm``).

    Parameters
    ----------
    model : CoupledModel
    x0 : ndarray
        The initial state ``[η; η̇; z; ż]``.
    inputs : ndarray, shape (n_steps, 4)
        Row ``k``: the inputs held over ``[t_k, t_{k+1})``.
    step : float
        [s].

    Returns
    -------
    ndarray, shape (n_steps + 1, 4)
        The outputs at ``t_0 .. t_n`` (at ``t_n`` with the last row's inputs).
    """
    N = model.A.shape[0]
    aug = np.zeros((N + 4, N + 4))
    aug[:N, :N], aug[:N, N:] = model.A, model.B
    E = scipy.linalg.expm(aug * step)
    Phi, Gam = E[:N, :N], E[:N, N:]
    x = np.array(x0, dtype=float)
    out = np.zeros((len(inputs) + 1, 4))
    for k, u in enumerate(inputs):
        out[k] = model.C @ x + model.D @ u
        x = Phi @ x + Gam @ u
    out[-1] = model.C @ x + model.D @ inputs[-1]
    return out


def coupling_spectral_radius(config: SmartBeamConfig, support_mass: float, support_stiffness: float,
                             support_damping: float, step: float) -> float:
    """The spectral radius of one step of the co-simulated beam and support (the stability condition: < 1).

    One communication step maps ``[η; η̇; z; ż]`` linearly: the support's acceleration is formed at ``t_k``
    from the beam's ``clamp_force_dynamic`` at ``t_k`` and held by the beam over the step; the force is held
    by the support. Each side steps exactly (as both kinds of FMU do), so the map is exact. With the
    controller off (its loop with the beam is the closed loop's own matter). It is close to 1 in any case (the
    beam's first mode is lightly damped): the exchange's lag acts as a negative damping against the Rayleigh
    damping, so the verdict shifts with the damping settings, and a radius below 1 means no growth, not
    accuracy.

    Parameters
    ----------
    config : SmartBeamConfig
    support_mass, support_stiffness, support_damping : float
        The support's ``m`` [kg], ``k`` [N/m] and ``c`` [N s/m].
    step : float
        The communication step [s].

    Returns
    -------
    float
    """
    mm = _one_pair(config)
    sup = _support(support_mass, support_stiffness, support_damping, mm)
    n = mm.w2.size
    M = sup.total_mass
    p = sampled_plant(config, step)  # the beam's exact step, as the FMUs take it
    e00, e10, v00, v10, g0, g1 = sup.discretisation(step)  # the support's
    f = mm.C_clamp[0]  # the force the support is handed, from the beam's state
    a = np.concatenate([f / M, [-sup.stiffness / M, -sup.damping / M]])  # the acceleration the beam is handed
    T = np.zeros((2 * n + 2, 2 * n + 2))
    T[: 2 * n, : 2 * n] = p.Phi
    T[: 2 * n] += np.outer(p.Gamma_base[:, 0], a)
    T[2 * n:, 2 * n:] = [[e00, v00], [e10, v10]]
    T[2 * n:, : 2 * n] += np.outer([g0[1], g1[1]], f)  # the held beam_force
    return float(np.abs(np.linalg.eigvals(T)).max())


def transmissibility(config: SmartBeamConfig, frequencies, sample_period: float,
                     compensator=None) -> np.ndarray:
    """The tip displacement per base acceleration [m per m/s², i.e. s²] at ``frequencies`` [Hz].

    Sampled as the co-simulation runs it: the base acceleration held over each ``sample_period`` (zero-order
    hold, the beam's exact step), the tip displacement at the sample instants, ``H(e^{jωT})``; open loop, or
    closed by ``compensator`` (an observer compensator of :mod:`smartbeam.design.compensator`, unsaturated: the
    small-amplitude response). The displacement is relative to the clamp.

    Parameters
    ----------
    config : SmartBeamConfig
    frequencies : array_like
        [Hz], below the Nyquist frequency ``1 / (2 T)``.
    sample_period : float
        ``T`` [s] (the compensator's, when one is given).
    compensator : ObserverCompensator, optional
        Closes the loop from the sensor voltage to the actuator voltage.

    Returns
    -------
    ndarray of complex
        Of the shape of ``frequencies``.
    """
    f = np.asarray(frequencies, dtype=float)
    T = float(sample_period)
    mm = _one_pair(config)
    n = mm.w2.size
    p = sampled_plant(config, T)
    Ga = p.Gamma_base
    Ct = mm.C[1]
    if compensator is None:
        A, B, C = p.Phi, Ga, Ct
    else:
        c = compensator
        top = np.hstack([p.Phi, -p.Gamma @ c.K])
        bottom = np.hstack([c.L @ p.C, c.Phi - c.Gamma @ c.K - c.L @ c.C])
        A = np.vstack([top, bottom])
        B = np.vstack([Ga, np.zeros((c.Phi.shape[0], 1))])
        C = np.concatenate([Ct, np.zeros(c.Phi.shape[0])])
    eye = np.eye(A.shape[0])
    out = np.empty(f.shape, dtype=complex)
    for idx, fk in np.ndenumerate(f):
        z = np.exp(2j * np.pi * fk * T)
        out[idx] = C @ np.linalg.solve(z * eye - A, B[:, 0])
    assert n == Ct.size // 2
    return out


def resonance_peaks(config: SmartBeamConfig, sample_period: float, compensator=None, modes: int = 3,
                    band: float = 0.1, points: int = 801) -> list[tuple[float, float]]:
    """The transmissibility's peaks near the first ``modes`` natural frequencies: ``(frequency [Hz], |H| [s²])``.

    Each is the largest ``|H|`` on a grid of ``points`` over ``f_i (1 ± band)`` (open loop: the resonance;
    closed loop: what the controller leaves of it).

    Parameters
    ----------
    config : SmartBeamConfig
    sample_period : float
        [s].
    compensator : ObserverCompensator, optional
        Closes the loop (None: open loop).
    modes : int, optional
        How many modes.
    band : float, optional
        The relative half-width of each search band.
    points : int, optional
        Grid points per band.

    Returns
    -------
    list of (float, float)
    """
    mm = _one_pair(config)
    out = []
    for w2 in mm.w2[:modes]:
        fi = float(np.sqrt(w2) / (2 * np.pi))
        grid = np.linspace(fi * (1 - band), fi * (1 + band), points)
        mag = np.abs(transmissibility(config, grid, sample_period, compensator))
        k = int(np.argmax(mag))
        out.append((float(grid[k]), float(mag[k])))
    return out
