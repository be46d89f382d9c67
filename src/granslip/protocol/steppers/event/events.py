"""The next contact event along the event stepper's linear path (see the package)."""

from __future__ import annotations

import math

import numpy as np

from granslip.engine import measure
from granslip.engine.tangent import ContactRates
from granslip.protocol.steppers.event.system import at_cap


def next_event(sim, solver, eps: float, act, c: ContactRates, rates: dict,
               u) -> tuple[float, tuple | None]:
    """The load (wall displacement) from the state of ``sim`` to the next contact event
    along the linear path of ``solver`` (its contacts ``act``, their forces and stiffnesses
    ``c``, their ``rates`` per unit load, the disks' motion ``u``; ``eps``: the at-cap
    margin ``slips.mobilized_eps``), and the event: ``("coulomb", k, sign)`` (sticking
    contact k, a system index, reaching F_t = sign mu F_n) or ``("contact",)`` (a Hooke
    contact opening or a gap closing); (inf, None) where none comes.

    Both laws scale the normal and the tangential force of a contact by the same factor
    p (Hertz: sqrt(R delta), Hooke: 1): F_n = k_n p delta, F_t = -k_t p s, with s the
    shear spring. So p cancels from the Coulomb condition |k_t s| = mu k_n delta, which is
    linear in the spring and the overlap, and these are linear along the path: the
    predicted event is exact to second order in the motion, however far it is (the
    forces themselves are not linear in the load for Hertz). A Hertz contact's force and
    stiffness vanish continuously at zero overlap, so its openings and closings are not
    events: the system drops or adds its block at the next prediction. A Hooke contact's
    stiffness jumps there, so the linear path stops at them."""
    mu = sim.law.xmu
    ft_rate = -c.kt * (rates["xi"] - rates["psi"])  # at fixed p
    with np.errstate(divide="ignore", invalid="ignore"):
        limit_rate = mu * c.fn * rates["delta"] / c.overlap  # mu k_n p d(delta)
    # a contact already at the cap cannot reach it: one set sticking there is neutral
    # (sliding would unload it, sticking would load it), and the kernel's cap decides
    stick = ~solver.sliding[act] & ~at_cap(c, mu, eps)
    best: tuple[float, tuple | None] = (math.inf, None)
    for sign in (1.0, -1.0):  # F_t + F_t' l = sign mu F_n (1 + delta' l / delta)
        den = ft_rate - sign * limit_rate
        num = sign * mu * c.fn - c.ft
        with np.errstate(divide="ignore", invalid="ignore"):
            load = num / den
        hit = np.flatnonzero(stick & (sign * den > 0) & (load >= 0))
        if len(hit):
            k = int(hit[np.argmin(load[hit])])
            if load[k] < best[0]:
                best = (float(load[k]), ("coulomb", int(act[k]), sign))
    if sim.law.contact_model.loaded_when_opening:
        opening = rates["delta"] < 0
        first = min(float((-c.overlap[opening] / rates["delta"][opening]).min(
            initial=math.inf)), gap_closing(sim.state, u))
        if first < best[0]:
            best = (first, ("contact",))
    return best


def gap_closing(st, u) -> float:
    """Load at which the first open neighbor pair of the state ``st`` closes (its disks
    moving as ``u`` per unit)."""
    cts = st.pairs
    gap = -measure.pair_overlaps(st)
    d = st.x[cts.i] - (st.x[cts.j] + cts.shift)
    n = d / np.linalg.norm(d, axis=1)[:, None]
    rate = np.einsum("ij,ij->i", n, u[cts.i] - u[cts.j])
    closing = (gap > 0) & (rate < 0)
    return float((gap[closing] / -rate[closing]).min(initial=math.inf))
