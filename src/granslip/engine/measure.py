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

from dataclasses import dataclass

import numba as nb
import numpy as np

from granslip.engine.state import SLIPPED, TRUNCATED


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

    @property
    def ft_norm(self) -> np.ndarray:
        return np.hypot(self.ft[:, 0], self.ft[:, 1])

    @property
    def force(self) -> np.ndarray:
        """Total contact force on i, (C, 2)."""
        n = self.branch / np.linalg.norm(self.branch, axis=1)[:, None]
        return self.fn[:, None] * n + self.ft

    def mobilized(self, eps: float = 1e-3) -> np.ndarray:
        return self.ft_norm >= self.mu_fn * (1.0 - eps)

    def __len__(self) -> int:
        return len(self.i)


def pair_overlaps(state) -> np.ndarray:
    """Overlap R_i + R_j - r of every neighbor pair (negative: a gap)."""
    c = state.contacts
    d = state.x[c.i] - (state.x[c.j] + c.shift)
    return state.radius[c.i] + state.radius[c.j] - np.hypot(d[:, 0], d[:, 1])


def contacts(sim) -> Contacts:
    """Touching contacts of ``sim`` evaluated read-only at its current state."""
    return contacts_and_forces(sim)[0]


def contacts_and_forces(sim) -> tuple[Contacts, np.ndarray]:
    """The touching contacts and the per-particle contact force/torque (N, 3), from one
    read-only force evaluation."""
    s = sim.state
    rec, contact_ft = sim.contact_forces()
    c = s.contacts
    branch_all = s.x[c.i] - (s.x[c.j] + c.shift)
    r = np.linalg.norm(branch_all, axis=1)
    overlap_all = s.radius[c.i] + s.radius[c.j] - r
    touch = overlap_all > 0
    i, j = c.i[touch], c.j[touch]
    fn = rec[touch, 0]
    return Contacts(
        pair=np.flatnonzero(touch), i=i, j=j, tag_i=s.tag[i], tag_j=s.tag[j],
        branch=branch_all[touch],
        overlap=overlap_all[touch], fn=fn, ft=rec[touch, 1:3], shear=c.shear[touch],
        mu_fn=sim.law.xmu * np.abs(fn),
        truncated=(c.flags[touch] & TRUNCATED) > 0, slipped=(c.flags[touch] & SLIPPED) > 0,
        wall_contact=(s.wall[i] >= 0) | (s.wall[j] >= 0)), contact_ft


def stress_tensor(con: Contacts, volume: float) -> np.ndarray:
    f = con.force
    return np.einsum("ca,cb->ab", con.branch, f) / volume


def pressure(sigma: np.ndarray) -> float:
    return float(np.trace(sigma) / sigma.shape[0])


def packing_fraction(state, area: float) -> float:
    """Disk area of the free particles over ``area``."""
    free = state.wall < 0
    return float(np.pi * np.sum(state.radius[free] ** 2) / area)


def coordination(state, con: Contacts, rattler_contacts: int = 2) -> dict:
    """Mean coordination of free particles, with rattlers removed recursively.

    Also returns the masks ``rattler`` (per particle) and ``load_bearing`` (per contact: the
    contacts left once the rattlers are removed, which carry the packing's stress)."""
    n = state.n
    free = state.wall < 0
    active = np.ones(len(con), bool)
    alive = free.copy()
    while True:
        counts = np.zeros(n, np.int64)
        np.add.at(counts, con.i[active], 1)
        np.add.at(counts, con.j[active], 1)
        ratt = alive & (counts < rattler_contacts)
        if not ratt.any():
            break
        alive &= ~ratt
        active &= (alive[con.i] | ~free[con.i]) & (alive[con.j] | ~free[con.j])
    counts_all = np.zeros(n, np.int64)
    np.add.at(counts_all, con.i, 1)
    np.add.at(counts_all, con.j, 1)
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
    gv, gr, gl, ga = damping[0], damping[1], damping[2], damping[3]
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
            fx, fy, t = ft[i, 0], ft[i, 1], ft[i, 2]
            if gl > 0.0:
                fx /= (1.0 - gl) if fx * vx >= 0.0 else (1.0 + gl)
                fy /= (1.0 - gl) if fy * vy >= 0.0 else (1.0 + gl)
            if ga > 0.0:
                t /= (1.0 - ga) if t * w >= 0.0 else (1.0 + ga)
            fx += gv * vx
            fy += gv * vy
            t += gr * w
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


def elastic_energy(sim, con: Contacts | None = None) -> float:
    """Energy stored in the contact springs.

    Normal: kn d^2/2 (Hooke) or 2/5 kn sqrt(R_ij) d^(5/2) (Hertz). Tangential: kt |t|^2/2
    (Hooke) or kt sqrt(R_ij d) |t|^2/2 (Hertz, at the current stiffness: the Mindlin spring has
    no potential, so this is exact only at fixed overlap).
    """
    s = sim.state
    con = contacts(sim) if con is None else con
    shear2 = np.sum(con.shear**2, axis=1)
    d = con.overlap
    law = sim.law
    if law.model == "hooke":
        return float(0.5 * law.kn * np.sum(d**2) + 0.5 * law.kt_value * np.sum(shear2))
    ri, rj = s.radius[con.i], s.radius[con.j]
    reff = ri * rj / (ri + rj)
    return float(np.sum(0.4 * law.kn * np.sqrt(reff) * d**2.5)
                 + 0.5 * law.kt_value * np.sum(np.sqrt(reff * d) * shear2))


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


def slip_clusters(state) -> SlipClusters:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    c = state.contacts
    sl = (c.flags & SLIPPED) > 0
    i, j = c.i[sl], c.j[sl]
    if len(i) == 0:
        z = np.zeros(0)
        return SlipClusters(z.astype(int), z.astype(int), z, np.zeros((0, 2)))
    n = state.n
    free_i, free_j = state.wall[i] < 0, state.wall[j] < 0
    both = free_i & free_j
    adj = coo_matrix((np.ones(both.sum()), (i[both], j[both])), shape=(n, n))
    _, label = connected_components(adj, directed=False)
    owner = np.where(free_i, i, j)  # a free particle of each contact
    lab = label[owner]
    # contact points, with the branch vector so periodic images stay together locally
    branch = state.x[i] - (state.x[j] + c.shift[sl])
    ri, rj = state.radius[i], state.radius[j]
    point = state.x[i] - branch * (ri / (ri + rj))[:, None]
    uniq, first, inv = np.unique(lab, return_index=True, return_inverse=True)
    k = len(uniq)
    size = np.bincount(inv, minlength=k)
    # minimum image relative to each cluster's first contact point
    rel = point - point[first[inv]]
    for d in range(2):
        if state.box.periodic[d]:
            length = state.box.length[d]
            rel[:, d] -= length * np.round(rel[:, d] / length)
    mean = np.stack([np.bincount(inv, rel[:, d], k) for d in range(2)], axis=1) / size[:, None]
    dev2 = np.sum((rel - mean[inv]) ** 2, axis=1)
    rg = np.sqrt(np.bincount(inv, dev2, k) / size)
    parts = np.unique(np.concatenate([i[free_i], j[free_j]]))
    nparts = np.bincount(np.searchsorted(uniq, label[parts]), minlength=k)
    return SlipClusters(size, nparts, rg, mean + point[first])
