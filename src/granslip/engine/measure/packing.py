"""The static measurements of a packing: stress, pressure, coordination with rattlers removed,
mobilized contacts, packing fraction (the conventions are the package's)."""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from granslip.engine.measure.contacts import Contacts, pair_geometry
from granslip.engine.state import MOBILIZED0
from granslip.engine.sums import pairwise_sum


@nb.njit(cache=True)
def _packing(x, radius, wall, tag, pi, pj, shift, flags, rec, contact_ft, xmu, area,
             rattler_contacts, mobilized_eps, top_group):
    """One pass for `packing`: the stress, coordination, load-bearing and mobilized
    contacts, packing fraction and the force on one wall group, summed in the order the
    numpy expressions they replace sum (``np.einsum`` for the stress, pairwise for sums
    over one axis, row by row for a column sum)."""
    n = x.shape[0]
    npair = pi.shape[0]
    s00 = s01 = s10 = s11 = 0.0
    ci = np.empty(npair, np.int64)
    cj = np.empty(npair, np.int64)
    pair = np.empty(npair, np.int64)
    overlap = np.empty(npair)
    mob = np.empty(npair, np.bool_)
    c = 0
    mobilized = 0
    at_cap = 0
    started = 0
    stopped = 0
    for p in range(npair):
        i = pi[p]
        j = pj[p]
        bx, by, r, ov = pair_geometry(x, shift, radius, i, j, p)
        if ov <= 0.0:
            if flags[p] & MOBILIZED0:
                stopped += 1  # at the cap when the step started, open now
            continue
        f = rec[p, 0]
        fx = f * (bx / r) + rec[p, 1]
        fy = f * (by / r) + rec[p, 2]
        s00 += bx * fx
        s01 += bx * fy
        s10 += by * fx
        s11 += by * fy
        m = np.hypot(rec[p, 1], rec[p, 2]) >= (xmu * abs(f)) * (1.0 - mobilized_eps)
        mob[c] = m
        if m and wall[i] < 0 and wall[j] < 0:
            mobilized += 1
        was = (flags[p] & MOBILIZED0) > 0
        if m:
            at_cap += 1
            if not was:
                started += 1
        elif was:
            stopped += 1
        ci[c] = i
        cj[c] = j
        pair[c] = p
        overlap[c] = ov
        c += 1
    free = wall < 0
    counts, alive, active, counts_all = _rattler_removal(n, free, ci[:c], cj[:c],
                                                         rattler_contacts)
    nfree = 0
    nnr = 0
    zall = 0
    zsum = 0
    r2 = np.empty(n)
    top = 0.0
    for p in range(n):
        if free[p]:
            r2[nfree] = radius[p] * radius[p]
            nfree += 1
            zall += counts_all[p]
            if alive[p]:
                nnr += 1
                zsum += counts[p]
        elif wall[p] == top_group:
            top += contact_ft[p, 1]
    nb_ = 0
    bearing_ov = np.empty(c)
    for k in range(c):
        if active[k]:
            bearing_ov[nb_] = overlap[k]
            nb_ += 1
    mean_overlap = (0.0 + pairwise_sum(bearing_ov, 0, nb_)) / nb_ if nb_ else 0.0
    phi = np.pi * (0.0 + pairwise_sum(r2, 0, nfree)) / area
    # per touching contact: its pair, overlap, mobilized, load-bearing, key
    keys = np.empty(c, np.int64)
    for k in range(c):
        a, b = tag[ci[k]], tag[cj[k]]
        keys[k] = (np.int64(min(a, b)) << 32) | np.int64(max(a, b))
    sigma = np.array([[s00 / area, s01 / area], [s10 / area, s11 / area]])
    z = zsum / nnr if nnr else 0.0
    z_all = zall / max(nfree, 1)
    return (sigma, z, z_all, nfree - nnr, c, mean_overlap, mobilized, phi, top,
            pair[:c].copy(), overlap[:c].copy(), mob[:c].copy(), active.copy(), keys,
            at_cap, started, stopped)


@dataclass(frozen=True)
class Packing:
    """The static measurements of a packing at one instant (`packing`): stress tensor and
    P, coordination (``z`` over non-rattlers), touching contacts, mean overlap of the
    load-bearing ones, mobilized free-free contacts, packing fraction, the force on one wall
    group; and per touching contact its pair index, overlap, whether it is mobilized and
    whether it is load-bearing, and its `neighbor.pair_keys` key. ``at_cap``: contacts
    (wall contacts included) at the Coulomb limit now; ``started``/``stopped``: of them, those
    not at it when the step started (`State.reset_slip_marks`' MOBILIZED0 mark), and those
    at it then that are no longer (below the limit, or opened)."""

    sigma: np.ndarray
    pressure: float
    z: float
    z_all: float
    rattlers: int
    contacts: int
    mean_overlap: float
    mobilized: int
    phi: float
    wall_force_y: float
    pair: np.ndarray
    overlap: np.ndarray
    mobilized_mask: np.ndarray
    load_bearing: np.ndarray
    keys: np.ndarray
    at_cap: int
    started: int
    stopped: int


def packing(sim, area: float, rattler_contacts: int = 2, mobilized_eps: float = 1e-3,
            wall_group: int = 1, evaluation: tuple | None = None) -> Packing:
    """`Packing` of ``sim`` now, from one read-only evaluation (``evaluation``, the
    (per pair, per particle) forces of `Simulation.contact_forces` where the caller has them
    for this very state), compiled: the numbers of `stress_tensor`, `pressure`,
    `coordination`, `packing_fraction`, `Contacts.mobilized` and `wall_forces`
    (``wall_group``'s y component) to the bit."""
    s = sim.state
    rec, contact_ft = evaluation or sim.contact_forces()
    c = s.pairs
    (sigma, z, z_all, rattlers, ncon, mean_overlap, mobilized, phi, top, pair, overlap, mob,
     bearing, keys, at_cap, started, stopped) = _packing(
        s.x, s.radius, s.wall, s.tag, c.i, c.j, c.shift, c.flags, rec, contact_ft,
        float(sim.law.xmu), float(area), int(rattler_contacts), float(mobilized_eps),
        int(wall_group))
    p = float((sigma[0, 0] + sigma[1, 1]) / 2)
    return Packing(sigma, p, float(z), float(z_all), int(rattlers), int(ncon),
                   float(mean_overlap), int(mobilized), float(phi), float(top), pair,
                   overlap, mob, bearing, keys, int(at_cap), int(started), int(stopped))


def stress_tensor(con: Contacts, volume: float) -> np.ndarray:
    f = con.force
    return np.einsum("ca,cb->ab", con.branch, f) / volume


def pressure(sigma: np.ndarray) -> float:
    return float(np.trace(sigma) / sigma.shape[0])


def packing_fraction(state, area: float) -> float:
    """Disk area of the free particles over ``area``."""
    free = state.wall < 0
    return float(np.pi * np.sum(state.radius[free] ** 2) / area)


@nb.njit(cache=True)
def _rattler_removal(n, free, ci, cj, rattler_contacts):
    """Remove free particles with fewer than ``rattler_contacts`` contacts until none is
    left: (contacts per particle over the active contacts, alive, active, all contacts per
    particle)."""
    nc = ci.shape[0]
    active = np.ones(nc, np.bool_)
    alive = free.copy()
    counts = np.zeros(n, np.int64)
    while True:
        counts[:] = 0
        for k in range(nc):
            if active[k]:
                counts[ci[k]] += 1
                counts[cj[k]] += 1
        found = False
        for p in range(n):
            if alive[p] and counts[p] < rattler_contacts:
                alive[p] = False
                found = True
        if not found:
            break
        for k in range(nc):
            if active[k]:
                a = ci[k]
                b = cj[k]
                active[k] = (alive[a] or not free[a]) and (alive[b] or not free[b])
    counts_all = np.zeros(n, np.int64)
    for k in range(nc):
        counts_all[ci[k]] += 1
        counts_all[cj[k]] += 1
    return counts, alive, active, counts_all


def coordination(state, con: Contacts, rattler_contacts: int = 2) -> dict:
    """Mean coordination of free particles, with rattlers removed recursively.

    Also returns the masks ``rattler`` (per particle) and ``load_bearing`` (per contact: the
    contacts left once the rattlers are removed, which carry the packing's stress)."""
    free = state.wall < 0
    counts, alive, active, counts_all = _rattler_removal(state.n, free, con.i, con.j,
                                                         int(rattler_contacts))
    nfree = int(free.sum())
    nnr = int(alive.sum())
    return {
        "z_all": float(counts_all[free].sum() / max(nfree, 1)),
        "z": float(counts[alive].sum() / nnr) if nnr else 0.0,
        "rattlers": nfree - nnr,
        "rattler": free & ~alive,
        "load_bearing": active,
    }


def wall_forces(state, contact_ft: np.ndarray) -> dict[int, np.ndarray]:
    """Reaction force on each wall group: the sum of the contact forces on its particles."""
    groups = np.unique(state.wall[state.wall >= 0])
    return {int(g): contact_ft[state.wall == g, :2].sum(axis=0) for g in groups}
