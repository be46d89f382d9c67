"""The energy stored in the contact springs (the elastic part of the energy balance)."""

from __future__ import annotations

import numba as nb
import numpy as np

from granslip.engine.laws.base import normal_energy, tangential_factor
from granslip.engine.measure.contacts import branch_vector


@nb.njit(cache=True)
def _elastic(x, pi, pj, shift, shear, pc, law):
    normal = 0.0
    tangential = 0.0
    for p in range(pi.shape[0]):
        bx, by = branch_vector(x, shift, pi[p], pj[p], p)
        d = pc[2, p] - np.sqrt(bx * bx + by * by)
        # a spring keeps its history, and the energy it holds at zero overlap (a Hooke
        # spring's; a Mindlin spring has none), until the next evaluation sees its pair open
        # and books that energy as lost
        stiff = tangential_factor(law, max(d, 0.0), pc[1, p])
        if d > 0.0:
            normal += normal_energy(law, d, pc[1, p])
        tangential += 0.5 * stiff * law.kt * (shear[p, 0] * shear[p, 0]
                                              + shear[p, 1] * shear[p, 1])
    return normal, tangential


def elastic_energies(sim) -> tuple[float, float]:
    """(normal, tangential) energy stored in the contact springs at the current positions and
    shear history.

    Normal: the springs' potentials (`laws.base.normal_energy`: kn d^2/2 for Hooke,
    2/5 kn sqrt(R_ij) d^(5/2) for Hertz). Tangential: p_t kt |t|^2/2 at the current factor p_t
    (Hertz: the Mindlin spring has no potential, its energy changes with the overlap at a
    fixed history).
    """
    s = sim.state
    c = s.pairs
    normal, tangential = _elastic(s.x, c.i, c.j, c.shift, c.shear, sim.pair_constants(),
                                  sim.law.kernel())
    return float(normal), float(tangential)


def elastic_energy(sim) -> float:
    """Energy stored in the contact springs (`elastic_energies`, summed)."""
    return sum(elastic_energies(sim))
