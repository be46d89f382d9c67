"""Timescales of the contact laws: the contact time, the damping time, and the timesteps they
allow (velocity Verlet integrates both the springs and the damping explicitly)."""

from __future__ import annotations

import math

from granslip.engine.laws import ContactLaw

# the effective radius R_i R_j / (R_i + R_j) of two small disks (diameter a = 1)
SMALL_PAIR_RADIUS = 0.25


def contact_time(law: ContactLaw, overlap: float, mass: float = 1.0) -> float:
    """Duration pi / omega of a contact of two small disks (m_eff = mass/2, R_eff = 1/4) at
    the stiffness dF/d(overlap) of the law at ``overlap``."""
    meff = 0.5 * mass
    k = float(law.contact_model.normal_stiffness(law.kn, overlap, SMALL_PAIR_RADIUS))
    return math.pi * math.sqrt(meff / k)


def damping_time(law: ContactLaw, overlap: float, r2_over_i: float = 2.0) -> float:
    """Decay time 1 / lambda of the most damped contact mode of two equal free disks at
    ``overlap``: the tangential one, whose relative velocity the damping force
    m_eff gamma_t p v_t slows at the rate lambda = gamma_t p m_eff (2/m + 2 R^2/I) =
    gamma_t p (1 + m R^2 / I) (rotation included; m R^2 / I = 2 for disks), or the normal one,
    lambda = gamma_n p, whichever is faster (p the law's factors: sqrt(R_eff overlap) for
    Hertz, 1 for Hooke).
    Damping is integrated explicitly, so the timestep must resolve this time as well as the
    contact time: it binds for the strongly damped Hooke contacts (gamman = 50, kn = 1e4:
    1 / 75 against a contact time of 1 / 45), not for Hertz, whose damping is weighted by p."""
    model = law.contact_model
    pn = float(model.normal_factor(overlap, SMALL_PAIR_RADIUS))
    pt = float(model.tangential_factor(overlap, SMALL_PAIR_RADIUS))
    rate = max(law.gamman * pn, law.gammat_value * (1.0 + r2_over_i) * pt)
    return math.inf if rate == 0.0 else 1.0 / rate


def stable_timestep(law: ContactLaw, overlap: float) -> float:
    """Hard bound: dt * omega <= 0.5, for the stiffest normal mode of a two-disk contact at
    ``overlap`` (velocity Verlet is unstable above dt * omega = 2; the margin covers several
    contacts per disk and the damping)."""
    return 0.5 * contact_time(law, overlap) / math.pi


def default_timestep(law: ContactLaw, overlap: float) -> float:
    return contact_time(law, overlap) / 50.0
