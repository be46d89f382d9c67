"""How far a state is from static equilibrium: net forces and torques over <F_c>, kinetic
energy, and the particle that most misses the tolerances."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from granslip.engine.damping import undamped
from granslip.engine.measure.contacts import Contacts, hypot_bounds, pair_geometry
from granslip.engine.measure.packing import _rattler_removal
from granslip.engine.state import TRUNCATED
from granslip.engine.sums import pairwise_sum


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
            a, b = contact_ft[p, 0], contact_ft[p, 1]
            if hypot_bounds(a, b)[1] > fmax:
                f = np.hypot(a, b)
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
        bx, by, r, ov = pair_geometry(x, shift, radius, i, j, p)
        if ov > 0.0:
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
def _kinetic_energies(v, omega, mass, moment, wall):
    """`kinetic_energy`: the sums of its numpy expressions in numpy's order (the
    translational one over the (free, 2) array of m v_a^2 in row order)."""
    n = v.shape[0]
    ke2 = np.empty(2 * n)
    kr = np.empty(n)
    k = 0
    for p in range(n):
        if wall[p] < 0:
            ke2[2 * k] = mass[p] * (v[p, 0] * v[p, 0])
            ke2[2 * k + 1] = mass[p] * (v[p, 1] * v[p, 1])
            kr[k] = moment[p] * (omega[p] * omega[p])
            k += 1
    return 0.5 * (0.0 + pairwise_sum(ke2, 0, 2 * k)), 0.5 * (0.0 + pairwise_sum(kr, 0, k))


@nb.njit(cache=True)
def _worst_particle(x, v, omega, mass, moment, radius, wall, pi, pj, shift, flags,
                    contact_ft, unit, force_tol, torque_tol, rattler_contacts):
    """For `worst_particle`: kinetic energies, the free particle whose net force over
    ``unit force_tol`` or net torque over ``unit <R> torque_tol`` is largest, its contacts
    and whether it is a rattler, and the contacts Coulomb-truncated at the last evaluation;
    the arithmetic of the numpy expressions of `kinetic_energy`, `coordination` and
    `Contacts`."""
    n = x.shape[0]
    ke_t, ke_r = _kinetic_energies(v, omega, mass, moment, wall)
    nfree = 0
    rad = np.empty(n)
    for p in range(n):
        if wall[p] < 0:
            rad[nfree] = radius[p]
            nfree += 1
    rmean = (0.0 + pairwise_sum(rad, 0, nfree)) / nfree
    fu = unit * force_tol
    tu = unit * rmean * torque_tol
    worst = -1
    best = -1.0
    for p in range(n):
        if wall[p] >= 0:
            continue
        a, b = contact_ft[p, 0], contact_ft[p, 1]
        bound = max(hypot_bounds(a, b)[1] / fu, abs(contact_ft[p, 2]) / tu)
        if worst >= 0 and bound <= best:  # cannot win
            continue
        rel = max(np.hypot(a, b) / fu, abs(contact_ft[p, 2]) / tu)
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
        if pair_geometry(x, shift, radius, i, j, p)[3] > 0.0:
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
    c = s.pairs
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
    pair_force: np.ndarray  # (P, 3) per pair: signed normal force, tangential force vector

    @property
    def evaluation(self) -> tuple[np.ndarray, np.ndarray]:
        """The read-only evaluation it was read from, as `Simulation.contact_forces` gives it."""
        return self.pair_force, self.contact_ft


def equilibrium(sim, area: float | None = None, rattler_contacts: int = 2) -> Equilibrium:
    """`Equilibrium` of ``sim`` now, compiled (no per-contact arrays); with ``area`` also P
    over that area and Z. Equals what `contacts_and_forces`, `kinetic_energy`,
    `mean_contact_force`, `residuals`, `stress_tensor` and `coordination` give."""
    s = sim.state
    rec, contact_ft = sim.contact_forces()
    c = s.pairs
    ke, fmean, fmax, tmax, rmean, ncon, p, z = _equilibrium(
        s.x, s.v, s.mass, s.radius, s.wall, c.i, c.j, c.shift, rec, contact_ft,
        float(area or 1.0), int(rattler_contacts), area is not None)
    fres = tres = 0.0
    if ncon and fmean != 0.0:
        fres, tres = fmax / fmean, tmax / (fmean * rmean)
    return Equilibrium(ke, fmean, fres, tres, ncon, p if area is not None else math.nan,
                       z if area is not None else math.nan, contact_ft, rec)


def kinetic_energy(state) -> tuple[float, float]:
    """(translational, rotational) kinetic energy of the free particles."""
    kt, kr = _kinetic_energies(state.v, state.omega, state.mass, state.moment, state.wall)
    return float(kt), float(kr)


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
    the post-force damping (`damping.post_force`) at the half-step velocities, which are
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
