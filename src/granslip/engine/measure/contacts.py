"""Touching contacts of a state (`Contacts`, read from the kernel's own evaluation) and the
overlaps of the pairs within the skin."""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from granslip.engine.state import SLIPPED, TRUNCATED


@dataclass
class Contacts:
    """Touching contacts at one instant (each pair once)."""

    pair: np.ndarray  # index into the neighbor list (`PairList`)
    i: np.ndarray  # particle indices (current order)
    j: np.ndarray
    tag_i: np.ndarray
    tag_j: np.ndarray
    branch: np.ndarray  # (C, 2) r_ij, from j (image) to i
    overlap: np.ndarray
    fn: np.ndarray  # signed normal force c r (positive repulsive), damping included
    ft: np.ndarray  # (C, 2) tangential force on i
    shear: np.ndarray  # (C, 2) shear history (elastic tangential displacement of i)
    mu_fn: np.ndarray  # Coulomb limit mu |F_n|
    truncated: np.ndarray  # bool: truncated at the last timestep
    slipped: np.ndarray  # bool: truncated at least once since the last reset
    wall_contact: np.ndarray  # bool: one partner is a wall particle
    force: np.ndarray  # (C, 2) total contact force on i, F_n n + F_t

    @property
    def ft_norm(self) -> np.ndarray:
        return np.hypot(self.ft[:, 0], self.ft[:, 1])

    def mobilized(self, eps: float = 1e-3) -> np.ndarray:
        return self.ft_norm >= self.mu_fn * (1.0 - eps)

    def __len__(self) -> int:
        return len(self.i)


@nb.njit(cache=True, inline="always")
def branch_vector(x, shift, i, j, p):
    """The branch vector r_ij = x_i - (x_j + image shift) of pair ``p`` (i, j), as the numpy
    expressions of this module compute it."""
    return x[i, 0] - (x[j, 0] + shift[p, 0]), x[i, 1] - (x[j, 1] + shift[p, 1])


@nb.njit(cache=True, inline="always")
def pair_geometry(x, shift, radius, i, j, p):
    """Branch vector (bx, by), its length r and the overlap R_i + R_j - r of pair ``p``."""
    bx, by = branch_vector(x, shift, i, j, p)
    r = np.sqrt(bx * bx + by * by)
    return bx, by, r, (radius[i] + radius[j]) - r


# |sqrt(a^2 + b^2) - hypot(a, b)| is below 3 ulp of the result, and below TINY where a^2
# underflows (|a| < 1e-154)
ULP_MARGIN = 8.0 * np.finfo(np.float64).eps
TINY = 1e-150


@nb.njit(cache=True, inline="always")
def hypot_bounds(a, b):
    """(lower, upper) bounds of ``hypot(a, b)`` from a square root, which is several times
    cheaper: a maximum of hypot takes hypot only where the bound says it can change it (an
    overflow or a NaN gives bounds that compare false, as hypot's own NaN would)."""
    s = np.sqrt(a * a + b * b)
    m = ULP_MARGIN * s + TINY
    return s - m, s + m


@nb.njit(cache=True)
def max_pair_overlap(x, radius, pi, pj, shift):
    """The largest overlap R_i + R_j - r over the neighbor pairs (0 without a touching one)."""
    worst = 0.0
    for p in range(pi.shape[0]):
        i = pi[p]
        j = pj[p]
        bx, by = branch_vector(x, shift, i, j, p)
        if (radius[i] + radius[j]) - hypot_bounds(bx, by)[0] > worst:
            ov = (radius[i] + radius[j]) - np.hypot(bx, by)  # as `pair_overlaps`, to the bit
            if ov > worst:
                worst = ov
    return worst


def largest_overlap(state) -> float:
    """``pair_overlaps(state).max(initial=0.0)``, without the arrays."""
    c = state.pairs
    return float(max_pair_overlap(state.x, state.radius, c.i, c.j, c.shift))


def pair_overlaps(state) -> np.ndarray:
    """Overlap R_i + R_j - r of every neighbor pair (negative: a gap)."""
    c = state.pairs
    d = state.x[c.i] - (state.x[c.j] + c.shift)
    return state.radius[c.i] + state.radius[c.j] - np.hypot(d[:, 0], d[:, 1])


@nb.njit(cache=True)
def _touching(x, radius, wall, tag, pi, pj, shift, shear, flags, rec, xmu):
    """The touching pairs of the list and their per-contact arrays, in one pass (the
    arithmetic of the numpy expressions they replace, operation for operation)."""
    npair = pi.shape[0]
    keep = np.empty(npair, np.bool_)
    rr = np.empty(npair)
    bxs = np.empty(npair)
    bys = np.empty(npair)
    c = 0
    for p in range(npair):
        i = pi[p]
        j = pj[p]
        bx, by, r, ov = pair_geometry(x, shift, radius, i, j, p)
        keep[p] = ov > 0.0
        rr[p] = r
        bxs[p] = bx
        bys[p] = by
        if keep[p]:
            c += 1
    pair = np.empty(c, np.int64)
    ci = np.empty(c, pi.dtype)
    cj = np.empty(c, pj.dtype)
    ti = np.empty(c, tag.dtype)
    tj = np.empty(c, tag.dtype)
    branch = np.empty((c, 2))
    overlap = np.empty(c)
    fn = np.empty(c)
    ft = np.empty((c, 2))
    sh = np.empty((c, 2))
    mu_fn = np.empty(c)
    trunc = np.empty(c, np.bool_)
    slipped = np.empty(c, np.bool_)
    wall_contact = np.empty(c, np.bool_)
    force = np.empty((c, 2))
    k = 0
    for p in range(npair):
        if not keep[p]:
            continue
        i = pi[p]
        j = pj[p]
        r = rr[p]
        pair[k] = p
        ci[k] = i
        cj[k] = j
        ti[k] = tag[i]
        tj[k] = tag[j]
        branch[k, 0] = bxs[p]
        branch[k, 1] = bys[p]
        overlap[k] = (radius[i] + radius[j]) - r
        f = rec[p, 0]
        fn[k] = f
        ft[k, 0] = rec[p, 1]
        ft[k, 1] = rec[p, 2]
        sh[k, 0] = shear[p, 0]
        sh[k, 1] = shear[p, 1]
        mu_fn[k] = xmu * abs(f)
        trunc[k] = (flags[p] & TRUNCATED) > 0
        slipped[k] = (flags[p] & SLIPPED) > 0
        wall_contact[k] = (wall[i] >= 0) | (wall[j] >= 0)
        force[k, 0] = f * (bxs[p] / r) + rec[p, 1]
        force[k, 1] = f * (bys[p] / r) + rec[p, 2]
        k += 1
    return (pair, ci, cj, ti, tj, branch, overlap, fn, ft, sh, mu_fn, trunc, slipped,
            wall_contact, force)


def contacts(sim) -> Contacts:
    """Touching contacts of ``sim`` evaluated read-only at its current state."""
    return contacts_and_forces(sim)[0]


def contacts_and_forces(sim) -> tuple[Contacts, np.ndarray]:
    """The touching contacts and the per-particle contact force/torque (N, 3), from one
    read-only force evaluation."""
    s = sim.state
    rec, contact_ft = sim.contact_forces()
    c = s.pairs
    return Contacts(*_touching(s.x, s.radius, s.wall, s.tag, c.i, c.j, c.shift, c.shear,
                               c.flags, rec, sim.law.xmu)), contact_ft
