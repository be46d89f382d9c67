"""Velocity Verlet for translation and rotation, as LAMMPS ``fix nve/sphere``, with LAMMPS'
post-force damping fixes.

One timestep, in LAMMPS' order:

1. half kick and drift of free particles, ``v += dt/2 F/m``, ``x += dt v``,
   ``omega += dt/2 tau/I``; wall particles drift with their prescribed velocity;
2. the neighbor check: if a particle moved more than half the skin since the last build, the
   compiled loop returns and the caller rebuilds the list before the force evaluation;
3. all contact forces and torques (history incremented and committed);
4. post-force damping of free particles (`Damping`), in the order a deck that defines
   ``fix viscous``, ``fix viscous/sphere`` and ``fix damping/cundall`` in that order applies it;
5. second half kick.

2D is enforced by construction: positions and velocities have two components, spins one.
The whole loop of many steps runs compiled; it leaves Python only for a neighbor rebuild.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from granslip.engine.contact import MODE_STEP, pair_forces

# layout of the damping array the compiled loops take
VISCOUS, VISCOUS_ROTATION, CUNDALL_LINEAR, CUNDALL_ANGULAR = 0, 1, 2, 3


@dataclass(frozen=True)
class Damping:
    """Post-force damping of free particles, each term as the LAMMPS fix of the same effect:

    * ``viscous`` gamma_v: ``F -= gamma_v v`` (``fix viscous``);
    * ``viscous_rotation`` gamma_r: ``tau -= gamma_r omega`` (``fix viscous/sphere``): without
      it nothing but friction removes spin, and spinning rattlers keep rubbing their
      neighbours;
    * ``cundall_linear``, ``cundall_angular`` gamma_l, gamma_a: Cundall's local non-viscous
      damping, per component ``F_k *= 1 - gamma_l sign(F_k v_k)`` and
      ``tau *= 1 - gamma_a sign(tau omega)`` with sign(0) = +1 (``fix damping/cundall``,
      YADE's ``NewtonIntegrator(damping=...)``): it removes a fixed fraction of the force's
      work whatever the velocity, so it does not slow the slow modes more than the fast ones.
    """

    viscous: float = 0.0
    viscous_rotation: float = 0.0
    cundall_linear: float = 0.0
    cundall_angular: float = 0.0

    def __post_init__(self) -> None:
        for name in ("viscous", "viscous_rotation"):
            val = getattr(self, name)
            if not (math.isfinite(val) and val >= 0):
                raise ValueError(f"{name}: the damping coefficient must be a finite number "
                                 f">= 0, got {val}")
        for name in ("cundall_linear", "cundall_angular"):
            val = getattr(self, name)
            if not (0.0 <= val < 1.0):
                raise ValueError(f"{name}: Cundall's damping is a fraction in [0, 1), got "
                                 f"{val}")

    @property
    def active(self) -> bool:
        return any(self.array())

    def array(self) -> np.ndarray:
        return np.array([self.viscous, self.viscous_rotation, self.cundall_linear,
                         self.cundall_angular])


@nb.njit(cache=True)
def initial_integrate(dt, x, v, omega, ft, mass, moment, wall, x_build):
    """Step 1; returns the largest squared displacement since the last neighbor build."""
    dtf = 0.5 * dt
    maxd2 = 0.0
    for i in range(x.shape[0]):
        if wall[i] < 0:
            dtfm = dtf / mass[i]
            v[i, 0] += dtfm * ft[i, 0]
            v[i, 1] += dtfm * ft[i, 1]
            omega[i] += (dtf / moment[i]) * ft[i, 2]
        x[i, 0] += dt * v[i, 0]
        x[i, 1] += dt * v[i, 1]
        d0 = x[i, 0] - x_build[i, 0]
        d1 = x[i, 1] - x_build[i, 1]
        d2 = d0 * d0 + d1 * d1
        if d2 > maxd2:
            maxd2 = d2
    return maxd2


@nb.njit(cache=True, inline="always")
def _cundall_factor(f, w, gamma):
    return 1.0 - gamma if f * w >= 0.0 else 1.0 + gamma


@nb.njit(cache=True)
def post_force(damping, v, omega, ft, wall):
    """Step 4 on the forces and torques in ``ft`` (see `Damping`)."""
    gv = damping[VISCOUS]
    gr = damping[VISCOUS_ROTATION]
    gl = damping[CUNDALL_LINEAR]
    ga = damping[CUNDALL_ANGULAR]
    if gv == 0.0 and gr == 0.0 and gl == 0.0 and ga == 0.0:
        return
    for i in range(v.shape[0]):
        if wall[i] < 0:
            ft[i, 0] -= gv * v[i, 0]
            ft[i, 1] -= gv * v[i, 1]
            ft[i, 2] -= gr * omega[i]
            if gl > 0.0:
                ft[i, 0] *= _cundall_factor(ft[i, 0], v[i, 0], gl)
                ft[i, 1] *= _cundall_factor(ft[i, 1], v[i, 1], gl)
            if ga > 0.0:
                ft[i, 2] *= _cundall_factor(ft[i, 2], omega[i], ga)


@nb.njit(cache=True)
def final_integrate(dt, damping, v, omega, ft, mass, moment, wall):
    """Steps 4 and 5."""
    post_force(damping, v, omega, ft, wall)
    dtf = 0.5 * dt
    for i in range(v.shape[0]):
        if wall[i] < 0:
            dtfm = dtf / mass[i]
            v[i, 0] += dtfm * ft[i, 0]
            v[i, 1] += dtfm * ft[i, 1]
            omega[i] += (dtf / moment[i]) * ft[i, 2]


NO_DAMPING = np.zeros(4)


@nb.njit(cache=True)
def run_verlet(nsteps, resume_at_force, dt, damping, half_skin_sq, x, v, omega, ft, radius,
               mass, moment, wall, x_build, pi, pj, shift, shear, flags, onsets, slip, work,
               meff, reff, law, kn, kt, gamman, gammat, xmu, limit_damping, nchunk, buf, rec):
    """Run up to ``nsteps`` steps. Returns (steps completed, rebuild needed).

    When a rebuild is needed, the step after the completed ones has done its drift (step 1)
    and must be resumed at the force evaluation: call again with ``resume_at_force``.
    """
    for s in range(nsteps):
        if not (s == 0 and resume_at_force):
            maxd2 = initial_integrate(dt, x, v, omega, ft, mass, moment, wall, x_build)
            if maxd2 > half_skin_sq:
                return s, True
        pair_forces(nchunk, buf, pi, pj, shift, shear, flags, onsets, slip, work, meff, reff, x,
                    v, omega, radius, law, kn, kt, gamman, gammat, xmu, limit_damping, dt,
                    MODE_STEP, rec, ft)
        final_integrate(dt, damping, v, omega, ft, mass, moment, wall)
    return nsteps, False
