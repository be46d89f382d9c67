r"""Velocity Verlet for translation and rotation, as LAMMPS ``fix nve/sphere``, with LAMMPS'
post-force damping fixes.

One timestep, in LAMMPS' order:

1. half kick and drift of free particles, ``v += dt/2 F/m``, ``x += dt v``,
   ``omega += dt/2 tau/I``; wall particles drift with their prescribed velocity;
2. the neighbor check: if a particle moved more than half the skin since the last build, the
   compiled loop returns and the caller rebuilds the list before the force evaluation;
3. all contact forces and torques (history incremented and committed);
4. post-force damping of free particles (`damping.Damping`), in the order a deck that defines
   ``fix viscous``, ``fix viscous/sphere`` and ``fix damping/cundall`` in that order applies it;
5. second half kick.

The energy bookkeeping (`State.energy`): the force evaluation books what the dashpots
dissipate and leaves each particle's friction force (truncated contacts), the post-force
damping its own force, and every kick books their work with the kick's mean velocity and
spin, :math:`-\mathbf F_d\cdot(\mathbf v_a + \mathbf v_b)/2\,\Delta t`, an exact share of
the kick's change of kinetic energy. The dashpots' power is taken at the evaluation's
(half-step) velocities instead, which saves the kernel a scattered store per pair: its
first-order error sums to a boundary term in the kinetic energy, which vanishes for a
relaxation from rest to rest (a quasistatic step).

2D is enforced by construction: positions and velocities have two components, spins one.
The whole loop of many steps runs compiled; it leaves Python only for a neighbor rebuild.
Inside it, step 4-5 of one step and step 1 of the next are one pass over the particles
(`kick_kick_drift`): the same operations in the same order, so bit for bit the same numbers,
with one sweep of the particle arrays less per timestep.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from granslip.engine.contact import MODE_STEP, pair_rows
from granslip.engine.damping import damped, keep_damping_force, post_force, undamped
from granslip.engine.parallel import barrier, grab
from granslip.engine.state import (
    DAMPING,
    DAMPING_FORCE,
    FRICTION_FORCE,
    TRUNCATIONS,
)


@nb.njit(cache=True, inline="always")
def _drift(i, dt, x, v, x_build):
    """x += dt v for particle i; returns its squared displacement since the last build."""
    x[i, 0] += dt * v[i, 0]
    x[i, 1] += dt * v[i, 1]
    d0 = x[i, 0] - x_build[i, 0]
    d1 = x[i, 1] - x_build[i, 1]
    return d0 * d0 + d1 * d1


@nb.njit(cache=True, inline="always")
def _book(energy, i, vx0, vy0, w0, vx1, vy1, w1, span):
    """Book the work of particle i's damping and friction forces (left in ``energy``) over a
    kick of ``span`` that took its velocity and spin from (vx0, vy0, w0) to (vx1, vy1, w1)."""
    mx = 0.5 * (vx0 + vx1)
    my = 0.5 * (vy0 + vy1)
    mw = 0.5 * (w0 + w1)
    energy[i, DAMPING] -= span * (energy[i, DAMPING_FORCE] * mx
                                  + energy[i, DAMPING_FORCE + 1] * my
                                  + energy[i, DAMPING_FORCE + 2] * mw)
    energy[i, TRUNCATIONS] -= span * (energy[i, FRICTION_FORCE] * mx
                                      + energy[i, FRICTION_FORCE + 1] * my
                                      + energy[i, FRICTION_FORCE + 2] * mw)


@nb.njit(cache=True, inline="always")
def _clear_dissipative(energy, i):
    """Clear particle i's friction force for the next evaluation to add into."""
    for k in range(3):
        energy[i, FRICTION_FORCE + k] = 0.0


@nb.njit(cache=True)
def initial_integrate(dt, x, v, omega, ft, mass, moment, wall, x_build, energy):
    """Step 1; returns the largest squared displacement since the last neighbor build."""
    dtf = 0.5 * dt
    maxd2 = 0.0
    for i in range(x.shape[0]):
        if wall[i] < 0:
            vx0, vy0, w0 = v[i, 0], v[i, 1], omega[i]
            dtfm = dtf / mass[i]
            v[i, 0] += dtfm * ft[i, 0]
            v[i, 1] += dtfm * ft[i, 1]
            omega[i] += (dtf / moment[i]) * ft[i, 2]
            if energy is not None:
                _book(energy, i, vx0, vy0, w0, v[i, 0], v[i, 1], omega[i], dtf)
        maxd2 = max(maxd2, _drift(i, dt, x, v, x_build))
    return maxd2


@nb.njit(cache=True)
def max_drift_sq(x, dx, x_build):
    """The largest squared displacement of ``x + dx`` from ``x_build`` (``dx`` may be
    None: of ``x`` itself)."""
    maxd2 = 0.0
    for i in range(x.shape[0]):
        x0, x1 = x[i, 0], x[i, 1]
        if dx is not None:
            x0 += dx[i, 0]
            x1 += dx[i, 1]
        d0 = x0 - x_build[i, 0]
        d1 = x1 - x_build[i, 1]
        maxd2 = max(maxd2, d0 * d0 + d1 * d1)
    return maxd2


@nb.njit(cache=True)
def final_integrate(dt, damping, v, omega, ft, mass, moment, wall, energy):
    """Steps 4 and 5."""
    post_force(damping, v, omega, ft, wall, energy)
    dtf = 0.5 * dt
    for i in range(v.shape[0]):
        if wall[i] < 0:
            vx0, vy0, w0 = v[i, 0], v[i, 1], omega[i]
            dtfm = dtf / mass[i]
            v[i, 0] += dtfm * ft[i, 0]
            v[i, 1] += dtfm * ft[i, 1]
            omega[i] += (dtf / moment[i]) * ft[i, 2]
            if energy is not None:
                _book(energy, i, vx0, vy0, w0, v[i, 0], v[i, 1], omega[i], dtf)


@nb.njit(cache=True)
def half_kicks(dt, mass, moment):
    """dt/2m and dt/2I per particle (LAMMPS' dtfm, dtirotate): computed once per run."""
    dtf = 0.5 * dt
    return dtf / mass, dtf / moment


@nb.njit(cache=True)
def kick_kick_drift(a, b, dt, damping, x, v, omega, ft, dtfm, dtfi, wall, x_build, energy):
    """Particles a..b-1: post-force damping and the closing half kick of one step, then the
    opening half kick and drift of the next, in one pass; the forces are then cleared for
    the next evaluation to add into. Returns the largest squared displacement since the
    last neighbor build."""
    maxd2 = 0.0
    for i in range(a, b):
        if wall[i] < 0:
            fx, fy, t = damped(ft[i, 0], ft[i, 1], ft[i, 2], v[i, 0], v[i, 1], omega[i],
                               damping)
            if energy is not None:
                keep_damping_force(energy, i, fx, fy, t, ft[i, 0], ft[i, 1], ft[i, 2])
            vx0, vy0, w0 = v[i, 0], v[i, 1], omega[i]
            m = dtfm[i]
            w = dtfi[i]
            v[i, 0] += m * fx  # closing half kick of this step ...
            v[i, 1] += m * fy
            omega[i] += w * t
            v[i, 0] += m * fx  # ... and opening half kick of the next, both with the damped
            v[i, 1] += m * fy  # forces (as the unfused loop leaves them in ft)
            omega[i] += w * t
            if energy is not None:
                _book(energy, i, vx0, vy0, w0, v[i, 0], v[i, 1], omega[i], dt)
        ft[i, 0] = 0.0
        ft[i, 1] = 0.0
        ft[i, 2] = 0.0
        if energy is not None:
            _clear_dissipative(energy, i)
        maxd2 = max(maxd2, _drift(i, dt, x, v, x_build))
    return maxd2


@nb.njit(cache=True)
def closing_kick(a, b, dt, damping, v, omega, ft, dtfm, dtfi, mass, moment, wall, quick,
                 energy):
    """Particles a..b-1: post-force damping (left in ``ft``) and the closing half kick, as
    `final_integrate`, and per free particle what `measure.step_residuals` reads of the
    result, in its arithmetic: ``quick[i]`` = (kinetic energy, |net contact force|^2,
    |net torque|), the contact force and torque recovered from the damped ones."""
    dtf = 0.5 * dt
    for i in range(a, b):
        if wall[i] >= 0:
            continue
        fx, fy, t = damped(ft[i, 0], ft[i, 1], ft[i, 2], v[i, 0], v[i, 1], omega[i], damping)
        if energy is not None:
            keep_damping_force(energy, i, fx, fy, t, ft[i, 0], ft[i, 1], ft[i, 2])
        ft[i, 0] = fx
        ft[i, 1] = fy
        ft[i, 2] = t
        vx0, vy0, w0 = v[i, 0], v[i, 1], omega[i]
        m = dtfm[i]
        v[i, 0] += m * fx
        v[i, 1] += m * fy
        omega[i] += dtfi[i] * t
        if energy is not None:
            _book(energy, i, vx0, vy0, w0, v[i, 0], v[i, 1], omega[i], dtf)
        # `measure.step_residuals`, operation for operation
        quick[i, 0] = 0.5 * mass[i] * (v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1])
        vx = v[i, 0] - dtf * fx / mass[i]
        vy = v[i, 1] - dtf * fy / mass[i]
        w = omega[i] - dtf * t / moment[i]
        fx, fy, t = undamped(fx, fy, t, vx, vy, w, damping)
        quick[i, 1] = fx * fx + fy * fy
        quick[i, 2] = abs(t)


@nb.njit(cache=True)
def opening_kick(a, b, dt, x, v, omega, ft, dtfm, dtfi, wall, x_build, energy):
    """Particles a..b-1: the opening half kick and drift of a step from the forces in
    ``ft`` (as `initial_integrate`), which are then cleared; returns the largest squared
    displacement since the last neighbor build."""
    maxd2 = 0.0
    for i in range(a, b):
        if wall[i] < 0:
            vx0, vy0, w0 = v[i, 0], v[i, 1], omega[i]
            v[i, 0] += dtfm[i] * ft[i, 0]
            v[i, 1] += dtfm[i] * ft[i, 1]
            omega[i] += dtfi[i] * ft[i, 2]
            if energy is not None:
                _book(energy, i, vx0, vy0, w0, v[i, 0], v[i, 1], omega[i], 0.5 * dt)
        ft[i, 0] = 0.0
        ft[i, 1] = 0.0
        ft[i, 2] = 0.0
        if energy is not None:
            _clear_dissipative(energy, i)
        maxd2 = max(maxd2, _drift(i, dt, x, v, x_build))
    return maxd2


@nb.njit(cache=True, inline="always")
def _settled(quick, wall, tol):
    """The quick convergence test of `protocol.relaxation` on the per-particle values
    `closing_kick` left: ``tol`` = (free particles, <F_c>, <R>, ke, force and torque
    tolerances)."""
    ke = 0.0
    fmax2 = 0.0
    tmax = 0.0
    for i in range(wall.shape[0]):
        if wall[i] < 0:
            ke += quick[i, 0]
            if quick[i, 1] > fmax2:
                fmax2 = quick[i, 1]
            if quick[i, 2] > tmax:
                tmax = quick[i, 2]
    nfree, unit, rmean = tol[0], tol[1], tol[2]
    return (ke / nfree / unit < tol[3] and np.sqrt(fmax2) / unit < tol[4]
            and tmax / (unit * rmean) < tol[5])


class Tasks(NamedTuple):
    """How `run_verlet`'s threads share a timestep: the strips of particle rows (S, 2), where
    the pairs across a periodic y boundary begin (-1 without; `Simulation.strips`), the
    barrier's and the task counters' words (`parallel`) and each strip's largest drift."""

    strips: np.ndarray
    wrap_start: int
    sync: np.ndarray
    counters: np.ndarray
    strip_d2: np.ndarray


@nb.njit(cache=True, parallel=True)
def run_verlet(nthreads, nsteps, dt, damping, half_skin_sq, particles, pairs, law, tasks,
               result, chunk, done0, tol, quick, energy):
    """Up to ``nsteps`` timesteps from the force evaluation on (the caller has done the
    first step's drift and cleared the force), in one parallel region of ``nthreads``
    sharing the work as ``tasks`` (`Tasks`) says.

    Each timestep: the pair forces of the even strips, then of the odd ones (a strip's
    pairs write only its own particles and the next strip's, so strips of one colour never
    write the same particle; the pairs across a periodic y boundary, strip 0 with the last
    strip, go with the last strip), then the fused kick and drift of every strip's
    particles, then the neighbor check. Threads take strips as they come (`parallel.grab`)
    and meet at a barrier between phases; each particle sums its forces in the same order
    whichever thread does a strip, so the numbers do not depend on the thread count.
    ``result`` receives (steps completed, 1 if the step after them has drifted and needs a
    neighbor rebuild before its force evaluation, 1 if the quick convergence test passed).
    After the last step the caller does the closing half kick (`final_integrate`).

    With ``chunk`` > 0 (a relaxation's quick checks, `Simulation.run_checked`) every
    ``chunk``-th step since the run began (``done0`` steps before this call) ends with the
    closing half kick and the quick test (`closing_kick`, `_settled` with ``tol``, in the
    ``(N, 3)`` buffer ``quick``): the loop stops there when the test passes (and at
    ``nsteps``, a chunk's end), else the opening half kick and drift follow
    (`opening_kick`): the arithmetic of separate runs of ``chunk`` steps with a test
    between them, so the same numbers.
    """
    x, v, omega, ft = particles.x, particles.v, particles.omega, particles.force
    mass, moment, wall, x_build = (particles.mass, particles.moment, particles.wall,
                                   particles.x_build)
    strips, wrap_start, sync, counters, strip_d2 = tasks
    rec = np.zeros((0, 3))
    dtfm, dtfi = half_kicks(dt, mass, moment)
    nstrips = strips.shape[0]
    n = x.shape[0]
    ntasks0 = (nstrips + 1) // 2
    ntasks1 = nstrips // 2
    for t in nb.prange(nthreads):
        for s in range(nsteps):
            while True:  # even strips
                k = grab(counters, 0)
                if k >= ntasks0:
                    break
                a, b = strips[2 * k, 0], strips[2 * k, 1]
                jhi = wrap_start if (k == 0 and wrap_start >= 0) else n
                pair_rows(a, b, 0, jhi, pairs, particles, law, dt, MODE_STEP, rec, ft, energy)
            barrier(sync, nthreads, counters, 2)
            while True:  # odd strips (and strip 0's pairs across the periodic boundary)
                k = grab(counters, 1)
                if k >= ntasks1:
                    break
                st = 2 * k + 1
                a, b = strips[st, 0], strips[st, 1]
                pair_rows(a, b, 0, n, pairs, particles, law, dt, MODE_STEP, rec, ft, energy)
                if st == nstrips - 1 and wrap_start >= 0:
                    pair_rows(strips[0, 0], strips[0, 1], wrap_start, n, pairs, particles,
                              law, dt, MODE_STEP, rec, ft, energy)
            barrier(sync, nthreads, counters, 0)
            if chunk > 0 and (done0 + s + 1) % chunk == 0:
                while True:  # close the chunk: damping, half kick, the quick test's values
                    k = grab(counters, 2)
                    if k >= nstrips:
                        break
                    closing_kick(strips[k, 0], strips[k, 1], dt, damping, v, omega, ft, dtfm,
                                 dtfi, mass, moment, wall, quick, energy)
                barrier(sync, nthreads, counters, 2)
                settled = _settled(quick, wall, tol)  # every thread, the same answer
                if settled or s == nsteps - 1:
                    if t == 0:
                        result[0] = s + 1
                        result[1] = 0
                        result[2] = 1 if settled else 0
                    break
                while True:  # open the next one: half kick, drift
                    k = grab(counters, 2)
                    if k >= nstrips:
                        break
                    strip_d2[k] = opening_kick(strips[k, 0], strips[k, 1], dt, x, v, omega,
                                               ft, dtfm, dtfi, wall, x_build, energy)
                barrier(sync, nthreads, counters, 1)
            elif s == nsteps - 1:
                if t == 0:
                    result[0] = nsteps
                    result[1] = 0
                    result[2] = 0
                break
            else:
                while True:  # kick, kick, drift
                    k = grab(counters, 2)
                    if k >= nstrips:
                        break
                    strip_d2[k] = kick_kick_drift(strips[k, 0], strips[k, 1], dt, damping, x,
                                                  v, omega, ft, dtfm, dtfi, wall, x_build,
                                                  energy)
                barrier(sync, nthreads, counters, 1)
            worst = 0.0
            for k in range(nstrips):
                worst = max(worst, strip_d2[k])
            if worst > half_skin_sq:
                if t == 0:
                    result[0] = s + 1
                    result[1] = 1
                    result[2] = 0
                break
