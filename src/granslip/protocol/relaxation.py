"""Relaxation to static equilibrium after a strain step: the strategies (damped MD, FIRE), the
convergence checks (`relax`), and what a relaxation that missed its budget tells the user
(`Diagnosis`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from granslip.engine import measure
from granslip.engine.damping import NO_DAMPING
from granslip.engine.fire import Fire, adaptive_timestep
from granslip.engine.simulation import Simulation
from granslip.protocol.packing import Walls

# the mean effective radius R_i R_j / (R_i + R_j) of the 50:50 mixture of diameters 1 and 1.4
# (0.25, 0.29, 0.35 for its three kinds of pairs), for the stiffness of the slowest mode
MIXTURE_PAIR_RADIUS = 0.3

@dataclass
class RelaxResult:
    steps: int
    converged: bool
    unjammed: bool
    ke: float
    force_residual: float
    torque_residual: float
    diagnosis: Diagnosis | None = None
    # the read-only evaluation (per pair, per particle forces) of the state it ended in
    evaluation: tuple[np.ndarray, np.ndarray] | None = None


# why a relaxation did not settle, in the order `diagnose` tests them
MISS_CAUSES = {
    "spin": "the rotational kinetic energy dominates: spin is undamped (contacts without "
            "tangential damping leave only friction to remove it); set relax.viscous_rotation",
    "rattler": "the largest residual is on a rattler, which carries no load but rubs its "
               "neighbours; damp its spin (relax.viscous_rotation) or loosen torque_tol",
    "sliding": "contacts still slide at the Coulomb limit (a stick-slip limit cycle of the "
               "damped oscillation); lower relax.dt_fraction or raise the contact damping",
    "slow": "translational modes are still moving: raise relax.max_steps, or change "
            "relax.viscous towards critical damping (viscous_schedule = 'critical')",
}
# the advice that differs where the timestep does not follow the contacts (adaptive_dt off)
MISS_CAUSES_FIXED_DT = {
    "sliding": "contacts still slide at the Coulomb limit (a stick-slip limit cycle of the "
               "damped oscillation); lower integration.dt (relax.adaptive_dt is off, so "
               "relax.dt_fraction does not set the timestep) or raise the contact damping",
}


@dataclass
class Diagnosis:
    """The state a relaxation ended in, read at its last full check: enough to say why it
    did not settle. Energies are per free particle in units of <F_c> a."""

    ke: float
    ke_rot: float
    sliding: int  # contacts Coulomb-truncated at the last timestep
    worst_tag: int  # free particle with the largest residual relative to its tolerance
    worst_rattler: bool
    worst_contacts: int
    cause: str  # a key of MISS_CAUSES
    fixed_dt: bool = False  # the relaxation's timestep did not follow the contacts

    def sentence(self) -> str:
        where = (f"particle {self.worst_tag} ({self.worst_contacts} contacts"
                 f"{', a rattler' if self.worst_rattler else ''})")
        advice = MISS_CAUSES_FIXED_DT.get(self.cause) if self.fixed_dt else None
        return (f"{self.cause}: translational KE {self.ke:.2g}, rotational KE "
                f"{self.ke_rot:.2g} per particle, {self.sliding} contacts sliding, largest "
                f"residual on {where}; {advice or MISS_CAUSES[self.cause]}")


def diagnose(sim: Simulation, cfg, unit: float, tol, contact_ft=None) -> Diagnosis:
    """Why a relaxation stands where it does (``contact_ft``: the per-particle contact forces
    of a read-only evaluation of the current state, if one is at hand)."""
    st = sim.state
    nfree = max(int(np.count_nonzero(st.wall < 0)), 1)
    ke_t, ke_r, worst, ncon, rattler, sliding = measure.worst_particle(
        sim, unit, tol.force, tol.torque, cfg.rattler_contacts, contact_ft)
    ke, ke_rot = ke_t / nfree / unit, ke_r / nfree / unit
    if ke_rot > 10.0 * ke and ke_rot > tol.ke:
        cause = "spin"
    elif rattler:
        cause = "rattler"
    elif sliding and sim.law.xmu > 0:  # at mu = 0 every moving contact is "truncated"
        cause = "sliding"
    else:
        cause = "slow"
    fixed_dt = not cfg.relax.adaptive_dt and cfg.relax.method != "fire"
    return Diagnosis(ke, ke_rot, sliding, int(st.tag[worst]), rattler, ncon, cause, fixed_dt)


@dataclass(frozen=True)
class Unjamming:
    """When a relaxation may stop as unjammed (`relax`): at a full check that finds P below
    ``p_floor``, or the non-rattler Z below ``z_floor`` while P is below ``p_settling``. A
    packing that still carries more is jammed and settling: the rattler removal of a state in
    motion can strip its whole network (at mu = 0 with 3-contact rattlers, Z = 0 at P near
    Pmax), and stopping there would leave it unrelaxed."""

    p_floor: float
    z_floor: float
    p_settling: float

    @classmethod
    def of_leg(cls, protocol, p_scale: float) -> Unjamming:
        """The test of a leg whose pressure scale is ``p_scale`` (p_max compressing, P_turn
        decompressing)."""
        return cls(protocol.p_floor * p_scale, protocol.z_floor,
                   protocol.settling_pressure * p_scale)

    def unjammed(self, pressure: float, z: float) -> bool:
        return pressure < self.p_floor or (z < self.z_floor and pressure < self.p_settling)


@dataclass(frozen=True)
class Tolerances:
    """Convergence criteria of a relaxation (see `relax`)."""

    ke: float
    force: float
    torque: float


class DampedRelaxation:
    """Damped MD (``relax.method`` = "damped" or "cundall"): the simulation's own damping,
    with the timestep of the current stiffest contact (``relax.adaptive_dt``) and the
    viscous damping of ``relax.viscous_schedule``; its quick checks run inside the compiled
    timestep loop (`Simulation.run_checked`)."""

    compiled_checks = True

    def __init__(self, sim: Simulation, cfg):
        self.sim = sim
        self.cfg = cfg
        self.base_dt = sim.dt

    def start(self, walls: Walls) -> None:
        if self.cfg.relax.adaptive_dt:
            self.adapt_timestep()
        if self.cfg.relax.method == "damped" and self.cfg.relax.viscous_schedule == "critical":
            self.sim.viscous = self.critical_damping(walls)

    def critical_damping(self, walls: Walls) -> float:
        """critical_fraction * 2 m omega_min of the slowest mode (see the config field)."""
        st = self.sim.state
        ov = measure.pair_overlaps(st)
        ov = ov[ov > 0]
        m = float(st.mass[st.wall < 0].mean())
        if len(ov) == 0:
            return self.cfg.relax.viscous
        law = self.sim.law
        k = float(np.mean(law.contact_model.normal_stiffness(law.kn, ov,
                                                              MIXTURE_PAIR_RADIUS)))
        omega_min = math.pi * math.sqrt(k / m) / walls.height
        return self.cfg.relax.critical_fraction * 2.0 * m * omega_min

    def adapt_timestep(self) -> None:
        """Damped dynamics with the timestep of the current stiffest contact."""
        self.sim.dt = adaptive_timestep(self.sim, self.cfg.relax.dt_fraction, self.base_dt)

    def refresh(self) -> None:
        """Follow the overlaps, which change during a relaxation: the timestep from the
        current stiffest contact."""
        if self.cfg.relax.adaptive_dt:
            self.adapt_timestep()

    @property
    def damping(self) -> np.ndarray:
        """The post-force damping inside the forces a timestep leaves."""
        return self.sim.damping.array()

    def run(self, nsteps: int) -> None:
        self.sim.run(nsteps)


class FireRelaxation:
    """FIRE (``relax.method = "fire"``, `granslip.engine.fire`): no damping force; its
    largest step follows the current stiffest contact; quick checks between runs."""

    compiled_checks = False
    damping = NO_DAMPING

    def __init__(self, sim: Simulation, cfg):
        rc = cfg.relax
        self.sim = sim
        self.fire = Fire(sim, rc.dt_fraction, rc.fire_n_delay, rc.fire_f_inc, rc.fire_f_dec,
                         rc.fire_alpha0, rc.fire_f_alpha)

    def start(self, walls: Walls) -> None:
        self.fire.restart()

    def refresh(self) -> None:
        self.fire.refresh()

    def run(self, nsteps: int) -> None:
        self.fire.run(nsteps, refresh=False)


Relaxer = DampedRelaxation | FireRelaxation


def make_relaxer(sim: Simulation, cfg) -> Relaxer:
    """The relaxation strategy of ``relax.method``."""
    return FireRelaxation(sim, cfg) if cfg.relax.method == "fire" else DampedRelaxation(sim, cfg)


def relax(sim: Simulation, walls: Walls, cfg, unjamming: Unjamming | None,
          relaxer: Relaxer | None = None, max_time: float | None = None,
          tolerances: Tolerances | None = None,
          start: measure.Equilibrium | None = None) -> RelaxResult:
    """Relax (``relaxer``, the strategy of ``relax.method``) until static equilibrium (or
    the budget, or unjamming).

    Converged when, at a check, the translational kinetic energy per free particle is below
    ``ke_tol <F_c> a`` and the largest net force and torque ratios are below their
    tolerances. Rattlers keep spinning without contacts, so the rotational energy is not part
    of the criterion. With ``unjamming`` set, a full check that finds the packing unjammed
    (`Unjamming`) ends the relaxation as unjammed. ``max_time`` also ends it
    after that much simulated time (a budget in time, not timesteps, so that it means the
    same for every timestep and method).

    Two levels of checks, so that a relaxation stops within ``check_every`` timesteps of
    meeting the criterion without paying a force evaluation each time: every
    ``check_every`` timesteps a quick test on the forces the last timestep left
    (`measure.step_residuals`, with <F_c> from the last full check); when it passes, or
    ``full_check_every`` timesteps after the last full check, a full check on a read-only
    evaluation decides (and tests unjamming, and refreshes the adaptive timestep).
    ``tolerances`` replaces the config's (`RelaxStepper.tolerances`); ``start``, the
    `measure.Equilibrium` of the state it starts from, saves evaluating it again.
    """
    rc = cfg.relax
    tol = tolerances or Tolerances(rc.ke_tol, rc.force_tol, rc.torque_tol)
    st = sim.state
    t_end = st.time + max_time if max_time is not None else math.inf
    relaxer = relaxer or make_relaxer(sim, cfg)
    relaxer.start(walls)
    steps = 0
    free = st.wall < 0
    nfree = int(free.sum())
    rmean = float(np.mean(st.radius[free]))
    area = walls.area if unjamming is not None else None
    ke = fres = tres = math.inf
    unit = _force_unit(sim, (start or measure.equilibrium(sim)).mean_force)
    since_full = 0
    while steps < rc.max_steps:
        n = min(rc.check_every, rc.max_steps - steps)
        if relaxer.compiled_checks and n == rc.check_every:
            # the quick checks until a full one is due, inside the compiled loop
            chunks = _chunks_before_full_check(sim, rc, steps, since_full, t_end)
            runs, quick = sim.run_checked(chunks, n, np.array(
                [nfree, unit, rmean, tol.ke, tol.force, tol.torque], np.float64))
            steps += runs * n
            since_full += runs * n
        else:
            relaxer.run(n)
            steps += n
            since_full += n
            ke_q, fmax_q, tmax_q = measure.step_residuals(
                st.v, st.omega, st.force_torque, st.mass, st.moment, st.wall,
                relaxer.damping, sim.dt)
            quick = (ke_q / nfree / unit < tol.ke and fmax_q / unit < tol.force
                     and tmax_q / (unit * rmean) < tol.torque)
        out_of_time = st.time >= t_end
        if not (quick or since_full >= rc.full_check_every or out_of_time
                or steps >= rc.max_steps):
            continue
        since_full = 0
        eq = measure.equilibrium(sim, area, cfg.rattler_contacts)
        unit = _force_unit(sim, eq.mean_force)
        ke = eq.ke / nfree / unit
        fres, tres = eq.force_residual, eq.torque_residual
        converged = ke < tol.ke and fres < tol.force and tres < tol.torque
        unjammed = (not converged and unjamming is not None
                    and unjamming.unjammed(eq.pressure, eq.z))
        if converged or unjammed or out_of_time or steps >= rc.max_steps:
            return RelaxResult(steps, converged, unjammed, ke, fres, tres,
                               diagnose(sim, cfg, unit, tol, eq.contact_ft), eq.evaluation)
        relaxer.refresh()
    raise AssertionError("unreachable: the last check always returns")


def _chunks_before_full_check(sim: Simulation, rc, steps: int, since_full: int,
                              t_end: float) -> int:
    """How many runs of ``check_every`` timesteps reach the first that ends in a full
    check whatever the quick test says: ``full_check_every`` since the last, the budget
    ``max_steps``, or the time budget (the clock advanced as the runs advance it)."""
    n = rc.check_every
    chunks = max(-(-(rc.full_check_every - since_full) // n), 1)
    chunks = min(chunks, max((rc.max_steps - steps) // n, 1))
    if math.isfinite(t_end):
        t = sim.state.time
        for k in range(1, chunks + 1):
            t += n * sim.dt
            if t >= t_end:
                return k
    return chunks


def _force_unit(sim: Simulation, mean_force: float) -> float:
    """<F_c>, the unit of the residuals; a loose packing without contacts gets a tiny one."""
    return mean_force if mean_force > 0 else sim.law.p0 * 1e-6
