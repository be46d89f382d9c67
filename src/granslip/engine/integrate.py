"""Velocity Verlet for translation and rotation, as LAMMPS ``fix nve/sphere`` (+ ``viscous``).

One timestep, in LAMMPS' order:

1. half kick and drift of free particles, ``v += dt/2 F/m``, ``x += dt v``,
   ``omega += dt/2 tau/I``; wall particles drift with their prescribed velocity;
2. the neighbor check: if a particle moved more than half the skin since the last build, the
   compiled loop returns and the caller rebuilds the list before the force evaluation;
3. all contact forces and torques (history incremented and committed);
4. global viscous damping ``F -= gamma_v v`` on free particles (``fix viscous``, forces only);
5. second half kick.

2D is enforced by construction: positions and velocities have two components, spins one.
The whole loop of many steps runs compiled; it leaves Python only for a neighbor rebuild.
"""

from __future__ import annotations

import numba as nb

from granslip.engine.contact import MODE_STEP, pair_forces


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


@nb.njit(cache=True)
def final_integrate(dt, viscous, v, omega, ft, mass, moment, wall):
    """Steps 4 and 5."""
    dtf = 0.5 * dt
    for i in range(v.shape[0]):
        if wall[i] < 0:
            if viscous > 0.0:
                ft[i, 0] -= viscous * v[i, 0]
                ft[i, 1] -= viscous * v[i, 1]
            dtfm = dtf / mass[i]
            v[i, 0] += dtfm * ft[i, 0]
            v[i, 1] += dtfm * ft[i, 1]
            omega[i] += (dtf / moment[i]) * ft[i, 2]


@nb.njit(cache=True)
def apply_viscous(viscous, v, ft, wall):
    for i in range(v.shape[0]):
        if wall[i] < 0:
            ft[i, 0] -= viscous * v[i, 0]
            ft[i, 1] -= viscous * v[i, 1]


@nb.njit(cache=True)
def run_verlet(nsteps, resume_at_force, dt, viscous, half_skin_sq, x, v, omega, ft, radius,
               mass, moment, wall, x_build, pi, pj, shift, shear, flags, onsets, meff, reff, law,
               kn, kt, gamman, gammat, xmu, limit_damping, nchunk, buf, rec):
    """Run up to ``nsteps`` steps. Returns (steps completed, rebuild needed).

    When a rebuild is needed, the step after the completed ones has done its drift (step 1)
    and must be resumed at the force evaluation: call again with ``resume_at_force``.
    """
    for s in range(nsteps):
        if not (s == 0 and resume_at_force):
            maxd2 = initial_integrate(dt, x, v, omega, ft, mass, moment, wall, x_build)
            if maxd2 > half_skin_sq:
                return s, True
        pair_forces(nchunk, buf, pi, pj, shift, shear, flags, onsets, meff, reff, x, v, omega,
                    radius, law, kn, kt, gamman, gammat, xmu, limit_damping, dt, MODE_STEP, rec,
                    ft)
        final_integrate(dt, viscous, v, omega, ft, mass, moment, wall)
    return nsteps, False
