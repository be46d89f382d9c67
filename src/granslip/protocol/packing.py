"""Preparing packings: bidisperse disks placed at random, overlaps relaxed away.

Disks have diameters 1 and 1.4 (radii 0.5 and 0.7), half each, unit mass (the paper).
Random positions at a given packing fraction overlap heavily; they are separated by damped
dynamics of frictionless Hookean contacts (a bounded force, so arbitrarily large overlaps are
safe) until the largest overlap is below ``max_overlap``.
"""

from __future__ import annotations

import numpy as np

from granslip.engine.contact import ContactLaw
from granslip.engine.simulation import Simulation
from granslip.engine.state import Box, State

SMALL_RADIUS = 0.5
LARGE_RADIUS = 0.7


def bidisperse_radii(n: int, rng: np.random.Generator) -> np.ndarray:
    r = np.full(n, SMALL_RADIUS)
    r[: n // 2] = LARGE_RADIUS
    rng.shuffle(r)
    return r


def relax_overlaps(state: State, max_overlap: float = 0.01, max_steps: int = 200_000,
                   threads: int = 1) -> int:
    """Push overlapping disks apart with frictionless damped Hooke dynamics (kn = 1, m = 1).

    Velocities and spins are zeroed afterwards. Returns the number of steps used; raises if
    the largest overlap does not fall below ``max_overlap`` (the packing fraction is above
    what frictionless disks can fill with such overlaps).
    """
    mass, moment = state.mass.copy(), state.moment.copy()
    state.mass[:] = 1.0
    state.moment[:] = 0.5 * state.radius**2
    law = ContactLaw("hooke", kn=1.0, kt=0.0, gamman=1.0, xmu=0.0, dampflag=0)
    sim = Simulation(state, law, dt=0.1, viscous=0.5, skin=0.4, threads=threads)
    steps = 0
    try:
        while steps < max_steps:
            sim.run(500)
            steps += 500
            c = state.contacts
            d = state.x[c.i] - (state.x[c.j] + c.shift)
            ov = state.radius[c.i] + state.radius[c.j] - np.hypot(d[:, 0], d[:, 1])
            both_walls = (state.wall[c.i] >= 0) & (state.wall[c.j] >= 0)
            worst = float(ov[~both_walls].max(initial=0.0))
            if worst < max_overlap:
                return steps
        raise RuntimeError(f"could not separate the disks below an overlap of {max_overlap} "
                           f"in {max_steps} steps (largest overlap {worst:.3g}); lower the "
                           "packing fraction")
    finally:
        state.v[state.wall < 0] = 0.0
        state.omega[:] = 0.0
        state.force_torque[:] = 0.0
        state.contacts.shear[:] = 0.0
        state.contacts.flags[:] = 0
        state.contacts.onsets[:] = 0
        state.mass[:] = mass
        state.moment[:] = moment


def periodic_packing(n: int, phi: float, seed: int, max_overlap: float = 0.02,
                     aspect: float = 1.0) -> State:
    """N bidisperse disks at packing fraction ``phi`` in a doubly periodic box."""
    rng = np.random.default_rng(seed)
    radius = bidisperse_radii(n, rng)
    area = np.pi * np.sum(radius**2) / phi
    lx = np.sqrt(area / aspect)
    ly = area / lx
    box = Box([0.0, 0.0], [lx, ly], (True, True))
    x = rng.uniform(0.0, 1.0, (n, 2)) * box.length
    state = State(x, radius, box)
    relax_overlaps(state, max_overlap)
    return state
