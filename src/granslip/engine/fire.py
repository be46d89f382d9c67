r"""FIRE for frictional disks: fast relaxation that keeps the contact physics.

FIRE (Bitzek et al., PRL 97, 170201, 2006) is damped dynamics whose velocities are steered
along the force while the power :math:`\mathcal P = \sum_i (\mathbf F_i\cdot\mathbf v_i +
\tau_i\omega_i) > 0`, with a timestep that grows while it stays positive, and a full stop
(v = omega = 0, dt shrinks) when it turns negative. For frictional disks:

* rotation is a degree of freedom of its own: spins are integrated and steered like
  velocities, with :math:`\omega \bar R` and :math:`\tau/\bar R` (mean radius
  :math:`\bar R`) as the velocity and force components, so both carry the same units;
* the contact forces are the engine's, unchanged: the shear history is incremented by
  :math:`\mathbf v_t\,dt` along the actual path and Coulomb-truncated at every step, so the
  slips of a FIRE relaxation are counted exactly as in damped dynamics (the path, and so the
  history, is not that of damped dynamics: `benchmarks/relaxation.py` measures the effect);
* there is no energy to minimise (the Mindlin spring is not conservative), so convergence is
  judged on the force and torque residuals, as for damped dynamics;
* the largest timestep follows the stiffest contact: ``dt_max = dt_fraction * t_c`` with
  :math:`t_c` the two-disk contact time at the current largest overlap (Hertz contacts soften
  as overlaps shrink, so the step grows on decompression).
"""

from __future__ import annotations

import math
import time

import numba as nb
import numpy as np

from granslip.engine.contact import MODE_STEP, pair_forces
from granslip.engine.damping import NO_DAMPING
from granslip.engine.integrate import final_integrate, initial_integrate
from granslip.engine.measure import largest_overlap
from granslip.engine.state import DAMPING
from granslip.engine.timestep import contact_time, damping_time

# FIRE state vector (kept between calls so that a rebuild or a check does not reset it)
DT, ALPHA, NPOS = 0, 1, 2


@nb.njit(cache=True, inline="always")
def _kinetic(i, v, omega, mass, moment):
    return 0.5 * (mass[i] * (v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1])
                  + moment[i] * omega[i] * omega[i])


@nb.njit(cache=True)
def _fire_kick(dt, v, omega, ft, mass, moment, wall, rbar, state, dt_max, n_delay, f_inc,
               f_dec, alpha0, f_alpha, dt_min, energy):
    """Second half kick, then FIRE's mixing and timestep control. Returns the dt used. The
    kinetic energy the mixing and the stops remove is FIRE's damping (`state.DAMPING`)."""
    final_integrate(dt, NO_DAMPING, v, omega, ft, mass, moment, wall, energy)
    power = 0.0
    vnorm2 = 0.0
    fnorm2 = 0.0
    for i in range(v.shape[0]):
        if wall[i] < 0:
            power += ft[i, 0] * v[i, 0] + ft[i, 1] * v[i, 1] + ft[i, 2] * omega[i]
            vnorm2 += v[i, 0] ** 2 + v[i, 1] ** 2 + (omega[i] * rbar) ** 2
            fnorm2 += ft[i, 0] ** 2 + ft[i, 1] ** 2 + (ft[i, 2] / rbar) ** 2
    alpha = state[ALPHA]
    if power > 0.0:
        if fnorm2 > 0.0:
            scale = alpha * math.sqrt(vnorm2 / fnorm2)
            for i in range(v.shape[0]):
                if wall[i] < 0:
                    ke = _kinetic(i, v, omega, mass, moment)
                    v[i, 0] = (1.0 - alpha) * v[i, 0] + scale * ft[i, 0]
                    v[i, 1] = (1.0 - alpha) * v[i, 1] + scale * ft[i, 1]
                    omega[i] = (1.0 - alpha) * omega[i] + scale * ft[i, 2] / (rbar * rbar)
                    if energy is not None:
                        energy[i, DAMPING] += ke - _kinetic(i, v, omega, mass, moment)
        state[NPOS] += 1
        if state[NPOS] > n_delay:
            state[DT] = min(state[DT] * f_inc, dt_max)
            state[ALPHA] = alpha * f_alpha
    else:
        state[NPOS] = 0
        state[DT] = max(state[DT] * f_dec, dt_min)
        state[ALPHA] = alpha0
        for i in range(v.shape[0]):
            if wall[i] < 0:
                if energy is not None:
                    energy[i, DAMPING] += _kinetic(i, v, omega, mass, moment)
                v[i, 0] = 0.0
                v[i, 1] = 0.0
                omega[i] = 0.0
    return dt


@nb.njit(cache=True)
def run_fire(nsteps, resume_at_force, fire_state, params, half_skin_sq, rbar, particles, pairs,
             law, energy):
    """Up to ``nsteps`` FIRE steps. Returns (steps done, rebuild needed, time advanced)."""
    x, v, omega, ft = particles.x, particles.v, particles.omega, particles.force
    mass, moment, wall, x_build = (particles.mass, particles.moment, particles.wall,
                                   particles.x_build)
    rec = np.zeros((0, 3))
    dt_max, n_delay, f_inc, f_dec, alpha0, f_alpha, dt_min = (
        params[0], params[1], params[2], params[3], params[4], params[5], params[6])
    elapsed = 0.0
    for s in range(nsteps):
        dt = fire_state[DT]
        if not (s == 0 and resume_at_force):
            maxd2 = initial_integrate(dt, x, v, omega, ft, mass, moment, wall, x_build,
                                      energy)
            if maxd2 > half_skin_sq:
                return s, True, elapsed
        pair_forces(pairs, particles, law, dt, MODE_STEP, rec, ft, energy)
        elapsed += _fire_kick(dt, v, omega, ft, mass, moment, wall, rbar, fire_state, dt_max,
                              n_delay, f_inc, f_dec, alpha0, f_alpha, dt_min, energy)
    return nsteps, False, elapsed


def adaptive_timestep(sim, fraction: float, base_dt: float,
                      min_overlap: float = 1e-3) -> float:
    """``fraction`` of the shortest of the two-disk contact time and damping time
    (`timestep.contact_time`, `timestep.damping_time`) at the current largest overlap (at least
    ``min_overlap`` diameters, so that contacts forming in a loose packing stay resolved) and
    of the decay times m/gamma_v and I/gamma_r of the simulation's global damping (explicit
    too), never below ``base_dt``. A function of the state alone, so runs resume exactly."""
    m, r2_over_i, moment = sim.free_particle_extremes()
    worst = max(largest_overlap(sim.state), min_overlap)
    t = min(contact_time(sim.law, worst, m), damping_time(sim.law, worst, r2_over_i))
    d = sim.damping
    if d.viscous > 0:
        t = min(t, m / d.viscous)
    if d.viscous_rotation > 0:
        t = min(t, moment / d.viscous_rotation)
    return max(fraction * t, base_dt)


class Fire:
    """FIRE relaxation of a `Simulation`'s state (its contact law, skin and threads).

    Parameters follow Bitzek et al.: ``n_delay`` steps of positive power before the step
    grows by ``f_inc``, ``f_dec`` on a stop, mixing ``alpha0`` decaying by ``f_alpha``;
    ``dt_fraction`` sets the largest step as a fraction of the current contact time.
    """

    def __init__(self, sim, dt_fraction: float = 0.1, n_delay: int = 5, f_inc: float = 1.1,
                 f_dec: float = 0.5, alpha0: float = 0.1, f_alpha: float = 0.99):
        self.sim = sim
        self.dt_fraction = dt_fraction
        self.n_delay, self.f_inc, self.f_dec = n_delay, f_inc, f_dec
        self.alpha0, self.f_alpha = alpha0, f_alpha
        self.base_dt = sim.dt
        self.state = np.array([sim.dt, alpha0, 0.0])
        self.dt_max = sim.dt

    def restart(self) -> None:
        """A new relaxation (after a strain step): start from the base step and full mixing,
        with the largest step of the current overlaps."""
        self.state[:] = [self.base_dt, self.alpha0, 0.0]
        self.refresh()

    def refresh(self) -> None:
        """The largest step from the stiffest contact now (overlaps change during a
        relaxation); called by the relaxation's checks."""
        self.dt_max = adaptive_timestep(self.sim, self.dt_fraction, self.base_dt)

    def run(self, nsteps: int, refresh: bool = True) -> None:
        """``nsteps`` FIRE steps; ``refresh`` first updates the largest step from the current
        overlaps (a caller that refreshes at its own checks, as `relax` does, passes False)."""
        sim = self.sim
        if not sim._ready:
            sim.setup()
        sim.use_threads()
        s = sim.state
        if refresh:
            self.refresh()
        dt_max = self.dt_max
        self.state[DT] = min(self.state[DT], dt_max)
        params = np.array([dt_max, self.n_delay, self.f_inc, self.f_dec, self.alpha0,
                           self.f_alpha, 0.02 * sim.dt])
        free = s.wall < 0
        rbar = float(s.radius[free].mean())
        half_skin_sq = (0.5 * sim.skin) ** 2
        t0 = time.perf_counter()
        left, resume = int(nsteps), False
        law = sim.law.kernel()
        while left > 0:  # a rebuild may reorder the particles: bundles made per pass
            done, resume, elapsed = run_fire(
                left, resume, self.state, params, half_skin_sq, rbar, sim.kernel_particles(),
                sim.kernel_pairs(),
                law, sim.energy_tally())
            sim.force_evaluations += done
            s.step += done
            s.time += elapsed
            left -= done
            if resume:
                sim.rebuild()
        sim.dynamics_seconds += time.perf_counter() - t0
