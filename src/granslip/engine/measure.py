r"""Measurements of a packing, as arrays (freud style: ``compute()``, then read properties).

Conventions
-----------
* Stress: :math:`\sigma_{\alpha\beta} = \frac1V\sum_{c} r^\alpha_{ij} F^\beta_{ij}` over
  touching contacts c = (i, j), each once, with :math:`\mathbf r_{ij} = \mathbf x_i -
  (\mathbf x_j + \text{image shift})` the branch vector (the periodic image actually in contact)
  and :math:`\mathbf F_{ij}` the contact force on i (normal + tangential, damping included).
  This equals the paper's :math:`\frac1{2V}\sum_{j\ne i}`. Contacts of free particles with
  wall particles are included with their full branch vector, so that the stress is the one the
  walls carry. Positive pressure is compressive.
* :math:`P = \mathrm{tr}\,\sigma / d` with d = 2; in 2D a pressure is a force per length.
* V: the region the caller names (for walls, the area between the wall centre lines minus
  half a wall-particle diameter, see `granslip.protocol.packing`); default the box area.
* Coordination: contacts of free particles (free-free counted for both, free-wall for the
  free one). Rattlers (free particles with fewer than ``rattler_contacts`` contacts, removed
  recursively) are reported separately: ``z`` is over non-rattlers.
* Mobilized contact: :math:`|F_t| \ge \mu F_n (1-\varepsilon)`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from granslip.engine.integrate import undamped
from granslip.engine.laws.base import normal_energy, tangential_factor
from granslip.engine.state import MOBILIZED0, SLIPPED, TRUNCATED


@dataclass
class Contacts:
    """Touching contacts at one instant (each pair once)."""

    pair: np.ndarray  # index into the neighbor list (`ContactHistory`)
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


@nb.njit(cache=True)
def max_pair_overlap(x, radius, pi, pj, shift):
    """The largest overlap R_i + R_j - r over the neighbor pairs (0 without a touching one)."""
    worst = 0.0
    for p in range(pi.shape[0]):
        i = pi[p]
        j = pj[p]
        bx, by = branch_vector(x, shift, i, j, p)
        ov = (radius[i] + radius[j]) - np.hypot(bx, by)  # as `pair_overlaps`, bit for bit
        if ov > worst:
            worst = ov
    return worst


def largest_overlap(state) -> float:
    """``pair_overlaps(state).max(initial=0.0)``, without the arrays."""
    c = state.contacts
    return float(max_pair_overlap(state.x, state.radius, c.i, c.j, c.shift))


def pair_overlaps(state) -> np.ndarray:
    """Overlap R_i + R_j - r of every neighbor pair (negative: a gap)."""
    c = state.contacts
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
        bx, by = branch_vector(x, shift, i, j, p)
        r = np.sqrt(bx * bx + by * by)
        keep[p] = (radius[i] + radius[j]) - r > 0.0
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


@nb.njit(cache=True)
def _block_sum(a, lo, n):
    """numpy's sum of at most 128 values: 8 running sums, then the rest in order."""
    if n < 8:
        res = 0.0
        for k in range(lo, lo + n):
            res += a[k]
        return res
    r = a[lo:lo + 8].copy()
    k = 8
    while k < n - (n % 8):
        for m in range(8):
            r[m] += a[lo + k + m]
        k += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while k < n:
        res += a[lo + k]
        k += 1
    return res


@nb.njit(cache=True)
def pairwise_sum(a, lo, n):
    """``a[lo:lo + n].sum()`` in numpy's order (halves, cut at multiples of 8, down to
    blocks of 128: `_block_sum`), so that a compiled measurement gives numpy's result to the
    bit. The halving is walked with an explicit stack (numba's cache does not keep
    recursive functions)."""
    if n <= 128:
        return _block_sum(a, lo, n)
    start = np.empty(64, np.int64)
    size = np.empty(64, np.int64)
    left = np.empty(64)
    stage = np.zeros(64, np.int64)  # 0: left half not summed yet, 1: it is, in left[]
    start[0], size[0], top = lo, n, 1
    value = 0.0
    while True:
        f = top - 1
        if size[f] <= 128:
            value = _block_sum(a, start[f], size[f])
            top -= 1
            while top > 0:  # hand the value up to the frames waiting for it
                f = top - 1
                if stage[f] == 0:
                    left[f] = value
                    stage[f] = 1
                    h = size[f] // 2
                    h -= h % 8
                    start[top], size[top], stage[top] = start[f] + h, size[f] - h, 0
                    top += 1
                    break
                value = left[f] + value
                top -= 1
            if top == 0:
                return value
        else:
            h = size[f] // 2
            h -= h % 8
            start[top], size[top], stage[top] = start[f], h, 0
            top += 1


@nb.njit(cache=True)
def _equilibrium(x, v, mass, radius, wall, pi, pj, shift, rec, contact_ft, area,
                 rattler_contacts, with_load):
    """One pass over a read-only evaluation: the translational kinetic energy of the free
    particles, <F_c> (mean |force| of the touching contacts), the largest net force and
    torque on a free particle, the number of touching contacts and, ``with_load``, the
    pressure and the non-rattler coordination. Sums in numpy's order (`pairwise_sum`; the
    stress as ``np.einsum`` sums it), so the numbers equal those of `kinetic_energy`,
    `mean_contact_force`, `residuals`, `stress_tensor` and `coordination` to the bit."""
    n = x.shape[0]
    npair = pi.shape[0]
    nfree = 0
    for p in range(n):
        if wall[p] < 0:
            nfree += 1
    ke2 = np.empty(2 * nfree)
    rad = np.empty(nfree)
    fmax = 0.0
    tmax = 0.0
    k = 0
    for p in range(n):
        if wall[p] < 0:
            ke2[k] = mass[p] * (v[p, 0] * v[p, 0])
            ke2[k + 1] = mass[p] * (v[p, 1] * v[p, 1])
            rad[k // 2] = radius[p]
            k += 2
            f = np.hypot(contact_ft[p, 0], contact_ft[p, 1])
            if f > fmax:
                fmax = f
            t = abs(contact_ft[p, 2])
            if t > tmax:
                tmax = t
    ke = 0.5 * (0.0 + pairwise_sum(ke2, 0, 2 * nfree))
    rmean = (0.0 + pairwise_sum(rad, 0, nfree)) / nfree if nfree else 0.0
    norms = np.empty(npair)
    ci = np.empty(npair, np.int64)
    cj = np.empty(npair, np.int64)
    sxx = 0.0
    syy = 0.0
    c = 0
    for p in range(npair):
        i = pi[p]
        j = pj[p]
        bx, by = branch_vector(x, shift, i, j, p)
        r = np.sqrt(bx * bx + by * by)
        if (radius[i] + radius[j]) - r > 0.0:
            fx = rec[p, 0] * (bx / r) + rec[p, 1]
            fy = rec[p, 0] * (by / r) + rec[p, 2]
            norms[c] = np.sqrt(fx * fx + fy * fy)
            sxx += bx * fx
            syy += by * fy
            ci[c] = i
            cj[c] = j
            c += 1
    fmean = (0.0 + pairwise_sum(norms, 0, c)) / c if c else 0.0
    pressure = 0.0
    z = 0.0
    if with_load:
        pressure = ((0.0 + sxx / area) + syy / area) / 2.0
        free = wall < 0
        counts, alive, active, counts_all = _rattler_removal(n, free, ci[:c], cj[:c],
                                                             rattler_contacts)
        nnr = 0
        total = 0
        for p in range(n):
            if alive[p]:
                nnr += 1
                total += counts[p]
        z = total / nnr if nnr else 0.0
    return ke, fmean, fmax, tmax, rmean, c, pressure, z


@nb.njit(cache=True)
def _worst_particle(x, v, omega, mass, moment, radius, wall, pi, pj, shift, flags,
                    contact_ft, unit, force_tol, torque_tol, rattler_contacts):
    """For `worst_particle`: kinetic energies, the free particle whose net force over
    ``unit force_tol`` or net torque over ``unit <R> torque_tol`` is largest, its contacts
    and whether it is a rattler, and the contacts Coulomb-truncated at the last evaluation;
    the arithmetic of the numpy expressions of `kinetic_energy`, `coordination` and
    `Contacts`."""
    n = x.shape[0]
    nfree = 0
    for p in range(n):
        if wall[p] < 0:
            nfree += 1
    ke2 = np.empty(2 * nfree)
    kr = np.empty(nfree)
    rad = np.empty(nfree)
    k = 0
    for p in range(n):
        if wall[p] < 0:
            ke2[2 * k] = mass[p] * (v[p, 0] * v[p, 0])
            ke2[2 * k + 1] = mass[p] * (v[p, 1] * v[p, 1])
            kr[k] = moment[p] * (omega[p] * omega[p])
            rad[k] = radius[p]
            k += 1
    ke_t = 0.5 * (0.0 + pairwise_sum(ke2, 0, 2 * nfree))
    ke_r = 0.5 * (0.0 + pairwise_sum(kr, 0, nfree))
    rmean = (0.0 + pairwise_sum(rad, 0, nfree)) / nfree
    fu = unit * force_tol
    tu = unit * rmean * torque_tol
    worst = -1
    best = -1.0
    for p in range(n):
        if wall[p] >= 0:
            continue
        rel = max(np.hypot(contact_ft[p, 0], contact_ft[p, 1]) / fu,
                  abs(contact_ft[p, 2]) / tu)
        if worst < 0 or rel > best or (np.isnan(rel) and not np.isnan(best)):
            worst, best = p, rel
    npair = pi.shape[0]
    ci = np.empty(npair, np.int64)
    cj = np.empty(npair, np.int64)
    c = 0
    sliding = 0
    for p in range(npair):
        i = pi[p]
        j = pj[p]
        bx, by = branch_vector(x, shift, i, j, p)
        if (radius[i] + radius[j]) - np.sqrt(bx * bx + by * by) > 0.0:
            ci[c] = i
            cj[c] = j
            c += 1
            if flags[p] & TRUNCATED:
                sliding += 1
    free = wall < 0
    counts, alive, active, counts_all = _rattler_removal(n, free, ci[:c], cj[:c],
                                                         rattler_contacts)
    return ke_t, ke_r, worst, counts_all[worst], free[worst] and not alive[worst], sliding


def worst_particle(sim, unit: float, force_tol: float, torque_tol: float,
                   rattler_contacts: int = 2, contact_ft: np.ndarray | None = None):
    """(translational and rotational kinetic energy of the free particles, index of the free
    particle with the largest net force over ``unit * force_tol`` or net torque over
    ``unit * <R> * torque_tol``, its contacts, whether it is a rattler, the contacts
    truncated at the last evaluation), from one read-only evaluation (``contact_ft``, its
    per-particle forces, where the caller has them), compiled."""
    s = sim.state
    if contact_ft is None:
        _, contact_ft = sim.contact_forces()
    c = s.contacts
    ke_t, ke_r, worst, ncon, rattler, sliding = _worst_particle(
        s.x, s.v, s.omega, s.mass, s.moment, s.radius, s.wall, c.i, c.j, c.shift, c.flags,
        contact_ft, float(unit), float(force_tol), float(torque_tol), int(rattler_contacts))
    return ke_t, ke_r, int(worst), int(ncon), bool(rattler), int(sliding)


@dataclass(frozen=True)
class Equilibrium:
    """How far a state is from static equilibrium, from one read-only evaluation
    (`equilibrium`): translational kinetic energy of the free particles, <F_c>, the largest
    net contact force and torque on a free particle over <F_c> (and <F_c> <R>, as
    `residuals`), the touching contacts and, where asked for, P and the non-rattler Z."""

    ke: float
    mean_force: float
    force_residual: float
    torque_residual: float
    contacts: int
    pressure: float
    z: float
    contact_ft: np.ndarray  # (N, 3) per-particle contact force and torque evaluated


def equilibrium(sim, area: float | None = None, rattler_contacts: int = 2) -> Equilibrium:
    """`Equilibrium` of ``sim`` now, compiled (no per-contact arrays); with ``area`` also P
    over that area and Z. Equals what `contacts_and_forces`, `kinetic_energy`,
    `mean_contact_force`, `residuals`, `stress_tensor` and `coordination` give."""
    s = sim.state
    rec, contact_ft = sim.contact_forces()
    c = s.contacts
    ke, fmean, fmax, tmax, rmean, ncon, p, z = _equilibrium(
        s.x, s.v, s.mass, s.radius, s.wall, c.i, c.j, c.shift, rec, contact_ft,
        float(area or 1.0), int(rattler_contacts), area is not None)
    fres = tres = 0.0
    if ncon and fmean != 0.0:
        fres, tres = fmax / fmean, tmax / (fmean * rmean)
    return Equilibrium(ke, fmean, fres, tres, ncon, p if area is not None else math.nan,
                       z if area is not None else math.nan, contact_ft)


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
        bx, by = branch_vector(x, shift, i, j, p)
        r = np.sqrt(bx * bx + by * by)
        ov = (radius[i] + radius[j]) - r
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
            wall_group: int = 1) -> Packing:
    """`Packing` of ``sim`` now, from one read-only evaluation, compiled: the numbers of
    `stress_tensor`, `pressure`, `coordination`, `packing_fraction`, `Contacts.mobilized`
    and `wall_forces` (``wall_group``'s y component) to the bit."""
    s = sim.state
    rec, contact_ft = sim.contact_forces()
    c = s.contacts
    (sigma, z, z_all, rattlers, ncon, mean_overlap, mobilized, phi, top, pair, overlap, mob,
     bearing, keys, at_cap, started, stopped) = _packing(
        s.x, s.radius, s.wall, s.tag, c.i, c.j, c.shift, c.flags, rec, contact_ft,
        float(sim.law.xmu), float(area), int(rattler_contacts), float(mobilized_eps),
        int(wall_group))
    p = float((sigma[0, 0] + sigma[1, 1]) / 2)
    return Packing(sigma, p, float(z), float(z_all), int(rattlers), int(ncon),
                   float(mean_overlap), int(mobilized), float(phi), float(top), pair,
                   overlap, mob, bearing, keys, int(at_cap), int(started), int(stopped))


def contacts(sim) -> Contacts:
    """Touching contacts of ``sim`` evaluated read-only at its current state."""
    return contacts_and_forces(sim)[0]


def contacts_and_forces(sim) -> tuple[Contacts, np.ndarray]:
    """The touching contacts and the per-particle contact force/torque (N, 3), from one
    read-only force evaluation."""
    s = sim.state
    rec, contact_ft = sim.contact_forces()
    c = s.contacts
    return Contacts(*_touching(s.x, s.radius, s.wall, s.tag, c.i, c.j, c.shift, c.shear,
                               c.flags, rec, sim.law.xmu)), contact_ft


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


def kinetic_energy(state) -> tuple[float, float]:
    """(translational, rotational) kinetic energy of the free particles."""
    free = state.wall < 0
    kt = 0.5 * float(np.sum(state.mass[free, None] * state.v[free] ** 2))
    kr = 0.5 * float(np.sum(state.moment[free] * state.omega[free] ** 2))
    return kt, kr


def mean_contact_force(con: Contacts) -> float:
    """<F_c>, the mean magnitude of the contact forces (0 without contacts): the force unit of
    the relaxation criteria."""
    return float(np.mean(np.linalg.norm(con.force, axis=1))) if len(con) else 0.0


def residuals(state, contact_ft: np.ndarray, con: Contacts) -> tuple[float, float]:
    """Largest net contact force and torque on a free particle, relative to the mean contact
    force (torque relative to mean force times mean radius). ``contact_ft`` is the per-particle
    contact force/torque (no damping term)."""
    free = state.wall < 0
    if len(con) == 0 or not free.any():
        return 0.0, 0.0
    fmean = mean_contact_force(con)
    if fmean == 0.0:
        return 0.0, 0.0
    fmax = float(np.max(np.hypot(contact_ft[free, 0], contact_ft[free, 1])))
    tmax = float(np.max(np.abs(contact_ft[free, 2])))
    rmean = float(np.mean(state.radius[free]))
    return fmax / fmean, tmax / (fmean * rmean)


@nb.njit(cache=True)
def step_residuals(v, omega, ft, mass, moment, wall, damping, dt):
    """(translational kinetic energy, largest |net contact force|, largest |net torque|) of the
    free particles from the forces a timestep left in ``ft``, without a force evaluation.

    After velocity Verlet's second half kick ``ft`` holds the contact force and torque after
    the post-force damping (`integrate.post_force`) at the half-step velocities, which are
    recovered as ``v - dt/2 ft/m``; each damping term is then undone in reverse order (a
    Cundall factor 1 -+ gamma keeps the sign of F v, so the sign is read off the damped force).
    The contact damping used the half-step velocities too, so this differs slightly from
    `residuals` of a read-only evaluation: a cheap pre-test, confirmed by `residuals` before a
    relaxation is called converged.
    """
    dtf = 0.5 * dt
    ke = 0.0
    fmax2 = 0.0
    tmax = 0.0
    for i in range(v.shape[0]):
        if wall[i] < 0:
            ke += 0.5 * mass[i] * (v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1])
            vx = v[i, 0] - dtf * ft[i, 0] / mass[i]
            vy = v[i, 1] - dtf * ft[i, 1] / mass[i]
            w = omega[i] - dtf * ft[i, 2] / moment[i]
            fx, fy, t = undamped(ft[i, 0], ft[i, 1], ft[i, 2], vx, vy, w, damping)
            f2 = fx * fx + fy * fy
            if f2 > fmax2:
                fmax2 = f2
            if abs(t) > tmax:
                tmax = abs(t)
    return ke, np.sqrt(fmax2), tmax


def wall_forces(state, contact_ft: np.ndarray) -> dict[int, np.ndarray]:
    """Reaction force on each wall group: the sum of the contact forces on its particles."""
    groups = np.unique(state.wall[state.wall >= 0])
    return {int(g): contact_ft[state.wall == g, :2].sum(axis=0) for g in groups}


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
    c = s.contacts
    normal, tangential = _elastic(s.x, c.i, c.j, c.shift, c.shear, sim.pair_constants(),
                                  sim.law.kernel())
    return float(normal), float(tangential)


def elastic_energy(sim) -> float:
    """Energy stored in the contact springs (`elastic_energies`, summed)."""
    return sum(elastic_energies(sim))


@dataclass
class SlipClusters:
    """Avalanches of one step: slipped contacts joined when they share a free particle.

    Wall particles do not join clusters (a wall would link every slip along it). Each
    cluster has its size (slipped contacts), its particles and its radius of gyration over
    the contact points. Pairs that slipped and then left the neighbor list are not in any
    cluster.
    """

    size: np.ndarray
    particles: np.ndarray
    rg: np.ndarray
    centre: np.ndarray  # (K, 2)

    def __len__(self) -> int:
        return len(self.size)


@nb.njit(cache=True)
def _root(parent, a):
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


@nb.njit(cache=True)
def _slip_clusters(x, radius, wall, pi, pj, shift, flags, lx, ly, px, py):
    n = x.shape[0]
    parent = np.arange(n)
    sel = np.flatnonzero((flags & SLIPPED) > 0)
    m = sel.shape[0]
    for q in range(m):
        p = sel[q]
        i = pi[p]
        j = pj[p]
        if wall[i] < 0 and wall[j] < 0:
            a = _root(parent, i)
            b = _root(parent, j)
            if a != b:
                parent[max(a, b)] = min(a, b)
    # components numbered in the order of their lowest particle (scipy's labels)
    label = np.empty(n, np.int64)
    of_root = np.full(n, -1, np.int64)
    nlab = 0
    for v in range(n):
        r = _root(parent, v)
        if of_root[r] < 0:
            of_root[r] = nlab
            nlab += 1
        label[v] = of_root[r]
    lab = np.empty(m, np.int64)
    px_ = np.empty(m)
    py_ = np.empty(m)
    first_at = np.full(nlab, -1, np.int64)
    for q in range(m):
        p = sel[q]
        i = pi[p]
        j = pj[p]
        lab[q] = label[i] if wall[i] < 0 else label[j]
        bx, by = branch_vector(x, shift, i, j, p)
        w = radius[i] / (radius[i] + radius[j])
        px_[q] = x[i, 0] - bx * w
        py_[q] = x[i, 1] - by * w
        if first_at[lab[q]] < 0:
            first_at[lab[q]] = q
    index = np.full(nlab, -1, np.int64)
    k = 0
    for lb in range(nlab):
        if first_at[lb] >= 0:
            index[lb] = k
            k += 1
    size = np.zeros(k, np.int64)
    sx = np.zeros(k)
    sy = np.zeros(k)
    rx = np.empty(m)
    ry = np.empty(m)
    for q in range(m):
        c = index[lab[q]]
        f = first_at[lab[q]]
        dx = px_[q] - px_[f]
        dy = py_[q] - py_[f]
        if px:
            dx -= lx * np.rint(dx / lx)
        if py:
            dy -= ly * np.rint(dy / ly)
        rx[q] = dx
        ry[q] = dy
        size[c] += 1
        sx[c] += dx
        sy[c] += dy
    mx = sx / size
    my = sy / size
    dev = np.zeros(k)
    for q in range(m):
        c = index[lab[q]]
        ex = rx[q] - mx[c]
        ey = ry[q] - my[c]
        dev[c] += ex * ex + ey * ey
    rg = np.sqrt(dev / size)
    seen = np.zeros(n, np.bool_)
    nparts = np.zeros(k, np.int64)
    for q in range(m):
        p = sel[q]
        for a in (pi[p], pj[p]):
            if wall[a] < 0 and not seen[a]:
                seen[a] = True
                nparts[index[label[a]]] += 1
    centre = np.empty((k, 2))
    for lb in range(nlab):
        c = index[lb]
        if c >= 0:
            centre[c, 0] = mx[c] + px_[first_at[lb]]
            centre[c, 1] = my[c] + py_[first_at[lb]]
    return size, nparts, rg, centre


def slip_clusters(state) -> SlipClusters:
    """The slip clusters of the current step (see `SlipClusters`), compiled: components of
    the free particles joined by slipped contacts (union-find), numbered by their lowest
    particle index."""
    c = state.contacts
    box = state.box
    size, nparts, rg, centre = _slip_clusters(
        state.x, state.radius, state.wall, c.i, c.j, c.shift, c.flags,
        float(box.length[0]), float(box.length[1]), bool(box.periodic[0]),
        bool(box.periodic[1]))
    return SlipClusters(size, nparts, rg, centre)
