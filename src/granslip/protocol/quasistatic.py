"""Relaxation to static equilibrium and the measurements of a quasistatic step.

One *quasistatic step* (`granslip.protocol.experiment`): reset the slip marks, choose the
step's strain (`granslip.protocol.steps`), apply it and settle (`granslip.protocol.steppers`:
damped relaxation, or the event-driven stepper), then measure (`measure_packing`). The slips
of the step are the contacts the force kernel truncated at any timestep of the step: counted
exactly, not sampled.

A *leg* is one compression (P from ~0 up to Pmax) or one decompression (Pmax down to
unjamming). Cycles alternate them; the first ``discard_cycles`` are conditioning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numba as nb
import numpy as np

from granslip.engine import measure
from granslip.engine.fire import Fire, adaptive_timestep
from granslip.engine.integrate import NO_DAMPING
from granslip.engine.simulation import Simulation
from granslip.engine.state import DAMPING, DASHPOTS, TRUNCATIONS
from granslip.protocol.packing import TOP, Walls
from granslip.protocol.record import TIMING_COLUMNS


def deterministic_rows(path) -> list[str]:
    """The lines of a step table without its timing columns: what two runs of the same
    config and seed must reproduce exactly."""
    lines = Path(path).read_text().splitlines()
    head = lines[0].split(",")
    drop = {head.index(c) for c in TIMING_COLUMNS if c in head}
    return [",".join(c for n, c in enumerate(line.split(",")) if n not in drop)
            for line in lines]


@dataclass
class RelaxResult:
    steps: int
    converged: bool
    unjammed: bool
    ke: float
    force_residual: float
    torque_residual: float
    diagnosis: Diagnosis | None = None


# why a relaxation did not settle, in the order `diagnose` tests them
# the mean effective radius R_i R_j / (R_i + R_j) of the 50:50 mixture of diameters 1 and 1.4
# (0.25, 0.29, 0.35 for its three kinds of pairs), for the stiffness of the slowest mode
MIXTURE_PAIR_RADIUS = 0.3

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
        sim, unit, tol.force, tol.torque, cfg.slips.rattler_contacts, contact_ft)
    ke, ke_rot = ke_t / nfree / unit, ke_r / nfree / unit
    if ke_rot > 10.0 * ke and ke_rot > tol.ke:
        cause = "spin"
    elif rattler:
        cause = "rattler"
    elif sliding:
        cause = "sliding"
    else:
        cause = "slow"
    fixed_dt = not cfg.relax.adaptive_dt and cfg.relax.method != "fire"
    return Diagnosis(ke, ke_rot, sliding, int(st.tag[worst]), rattler, ncon, cause, fixed_dt)


@dataclass(frozen=True)
class Tolerances:
    """Convergence criteria of a relaxation (see `relax`)."""

    ke: float
    force: float
    torque: float


@nb.njit(cache=True)
def _overlaps_now(sorted_keys, order, tag, x, radius, pi, pj, shift):
    """Per start contact (in the start's order) its overlap now, clipped at 0 (0: no longer
    a listed pair); overlaps as `measure.pair_overlaps` computes them."""
    now = np.zeros(sorted_keys.shape[0])
    for p in range(pi.shape[0]):
        i = pi[p]
        j = pj[p]
        a, b = tag[i], tag[j]
        key = (np.int64(min(a, b)) << 32) | np.int64(max(a, b))
        k = np.searchsorted(sorted_keys, key)
        if k < sorted_keys.shape[0] and sorted_keys[k] == key:
            bx, by = measure.branch_vector(x, shift, i, j, p)
            now[order[k]] = max((radius[i] + radius[j]) - np.hypot(bx, by), 0.0)
    return now


@dataclass(frozen=True)
class StepStart:
    """The load-bearing contacts of the equilibrium a step starts from (by pair key) and their
    overlaps, what the step's overlap change is measured on; its elastic and kinetic
    energy, the start of the step's energy balance; and what an avalanche is measured
    against (`protocol.avalanche`): the particles' tags and unwrapped positions in tag order,
    the walls' gap (bottom y, height) and the keys of the touching contacts."""

    keys: np.ndarray
    overlap: np.ndarray
    elastic: float = 0.0
    kinetic: float = 0.0
    tags: np.ndarray | None = None
    x: np.ndarray | None = None
    gap: tuple[float, float] | None = None
    contact_keys: np.ndarray | None = None

    def __post_init__(self) -> None:
        order = np.argsort(self.keys, kind="stable")
        object.__setattr__(self, "_order", order)
        object.__setattr__(self, "_sorted_keys", self.keys[order])
        object.__setattr__(self, "_total", float(self.overlap.sum()))

    def overlap_change(self, state) -> float:
        """The relative fall of these contacts' total overlap, sum(d0 - d1) / sum(d0), with
        d1 = 0 for a contact that opened. Measured on the same contacts, it does not jump
        when a contact opens or forms (a mean over the current contacts does)."""
        total = self._total
        if not total:
            return 0.0
        c = state.contacts
        now = _overlaps_now(self._sorted_keys, self._order, state.tag, state.x, state.radius,
                            c.i, c.j, c.shift)
        return (total - float(now.sum())) / total


def measure_packing(sim: Simulation, walls: Walls, cfg, start: StepStart | None = None) -> dict:
    """Static measurements of the current state (`measure.packing`), the slip measures of
    the step so far (`State.slip_counts`) and, given the step's start, its overlap
    change."""
    st = sim.state
    pk = measure.packing(sim, walls.area, cfg.slips.rattler_contacts,
                         cfg.slips.mobilized_eps, TOP)
    sigma, p = pk.sigma, pk.pressure
    slips = st.slip_counts(cfg.slips.moved_length)
    return {
        "phi": pk.phi, "pressure": p,
        "p_over_p0": p / sim.law.p0, "sxx": sigma[0, 0], "syy": sigma[1, 1],
        "sxy": 0.5 * (sigma[0, 1] + sigma[1, 0]), "z": pk.z, "z_all": pk.z_all,
        "rattlers": pk.rattlers, "contacts": pk.contacts,
        "mean_overlap": pk.mean_overlap,
        "overlap_change": start.overlap_change(st) if start is not None else 0.0,
        "mobilized": pk.mobilized,
        "slips_contacts": slips["contacts"], "slips_onsets": slips["onsets"],
        "slips_new": slips["new"], "slips_moved": slips["moved"],
        "slips_repeated": slips["repeated"],
        # over the contacts that touched at some time in the step (those that could slip)
        "slipped_fraction": slips["contacts"] / slips["touched"] if slips["touched"] else 0.0,
        "slip_distance": slips["slip_distance"], "friction_work": slips["friction_work"],
        # the push of the packing on the top wall, outward (+y): positive when compressed
        "top_wall_force": pk.wall_force_y,
        "sliding_end": pk.at_cap, "started_sliding": pk.started,
        "stopped_sliding": pk.stopped,
        **energy_balance(sim, start),
    }


def energy_balance(sim: Simulation, start: StepStart | None) -> dict:
    """The step's energy bookkeeping (`State.energy`): the elastic energy at its end (and of
    it the tangential springs'), the work of its imposed moves, the spring energy its
    Coulomb truncations removed, the energy damped (of it by the contact dashpots), and the
    balance's residual, imposed work - d(elastic) - d(kinetic) - truncated - damped."""
    st = sim.state
    normal, tangential = measure.elastic_energies(sim)
    elastic = normal + tangential
    kinetic = sum(measure.kinetic_energy(st))
    dashpots = float(st.energy[:, DASHPOTS].sum())
    damped = dashpots + float(st.energy[:, DAMPING].sum())
    truncated = float(st.energy[:, TRUNCATIONS].sum())
    residual = math.nan
    if start is not None:
        residual = (st.imposed_work - (elastic - start.elastic) - (kinetic - start.kinetic)
                    - truncated - damped)
    return {"elastic_energy": elastic, "elastic_tangential": tangential,
            "work_imposed": st.imposed_work, "energy_truncated": truncated,
            "energy_damped": damped, "energy_dashpots": dashpots,
            "energy_residual": residual}


def affine_overlap_rate(sim: Simulation, cfg) -> float:
    """The relative rate d ln(sum of overlaps)/d(strain) of the load-bearing contacts under an
    affine uniaxial strain along y (each overlap changes by strain * r_y^2 / r)."""
    con = measure.contacts(sim)
    bearing = measure.coordination(sim.state, con, cfg.slips.rattler_contacts)["load_bearing"]
    if not bearing.any():
        return 1.0
    branch = con.branch[bearing]
    r = np.linalg.norm(branch, axis=1)
    return float(np.sum(branch[:, 1] ** 2 / r) / np.sum(con.overlap[bearing]))


def start_step(sim: Simulation, cfg, walls: Walls | None = None) -> StepStart:
    """Reset the slip marks for a new step, remembering which contacts are mobilized in the
    equilibrium it starts from (so that `slips_new` counts only contacts the step brought to
    the Coulomb limit), and return the step's start (`StepStart`; with ``walls``, what an
    avalanche is measured against too)."""
    st = sim.state
    pk = measure.packing(sim, 1.0, cfg.slips.rattler_contacts, cfg.slips.mobilized_eps)
    st.reset_slip_marks(pk.pair[pk.mobilized_mask])
    extra = {}
    if walls is not None:
        order = np.argsort(st.tag, kind="stable")
        extra = {"tags": st.tag[order], "x": st.unwrapped()[order],
                 "gap": (walls.y_bottom, walls.height), "contact_keys": pk.keys}
    return StepStart(pk.keys[pk.load_bearing], pk.overlap[pk.load_bearing],
                     measure.elastic_energy(sim), sum(measure.kinetic_energy(st)), **extra)


class Relaxer:
    """The dynamics that relax a strain step: damped MD or FIRE (``relax.method``)."""

    def __init__(self, sim: Simulation, cfg):
        self.sim = sim
        self.cfg = cfg
        self.base_dt = sim.dt
        rc = cfg.relax
        self.fire = None
        if rc.method == "fire":
            self.fire = Fire(sim, rc.dt_fraction, rc.fire_n_delay, rc.fire_f_inc,
                             rc.fire_f_dec, rc.fire_alpha0, rc.fire_f_alpha)

    def start(self, walls: Walls) -> None:
        if self.fire is not None:
            self.fire.restart()
            return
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
        """Follow the overlaps, which change during a relaxation: the damped timestep, or
        FIRE's largest one, from the current stiffest contact."""
        if self.fire is not None:
            self.fire.refresh()
        elif self.cfg.relax.adaptive_dt:
            self.adapt_timestep()

    @property
    def damping(self) -> np.ndarray:
        """The post-force damping inside the forces a timestep leaves (FIRE has none)."""
        return NO_DAMPING if self.fire is not None else self.sim.damping.array()

    def run(self, nsteps: int) -> None:
        if self.fire is not None:
            self.fire.run(nsteps, refresh=False)
        else:
            self.sim.run(nsteps)


def relax(sim: Simulation, walls: Walls, cfg, p_unjam: float | None,
          relaxer: Relaxer | None = None, max_time: float | None = None,
          tolerances: Tolerances | None = None,
          start: measure.Equilibrium | None = None) -> RelaxResult:
    """Damped dynamics until static equilibrium (or the budget, or unjamming).

    Converged when, at a check, the translational kinetic energy per free particle is below
    ``ke_tol <F_c> a`` and the largest net force and torque ratios are below their
    tolerances. Rattlers keep spinning without contacts, so the rotational energy is not part
    of the criterion. With ``p_unjam`` set, a check that finds P below it or the
    non-rattler Z below ``z_floor`` ends the relaxation as unjammed. ``max_time`` also ends it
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
    relaxer = relaxer or Relaxer(sim, cfg)
    relaxer.start(walls)
    steps = 0
    free = st.wall < 0
    nfree = int(free.sum())
    rmean = float(np.mean(st.radius[free]))
    area = walls.area if p_unjam is not None else None
    ke = fres = tres = math.inf
    unit = _force_unit(sim, (start or measure.equilibrium(sim)).mean_force)
    since_full = 0
    while steps < rc.max_steps:
        n = min(rc.check_every, rc.max_steps - steps)
        if relaxer.fire is None and n == rc.check_every:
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
        eq = measure.equilibrium(sim, area, cfg.slips.rattler_contacts)
        unit = _force_unit(sim, eq.mean_force)
        ke = eq.ke / nfree / unit
        fres, tres = eq.force_residual, eq.torque_residual
        if ke < tol.ke and fres < tol.force and tres < tol.torque:
            return RelaxResult(steps, True, False, ke, fres, tres,
                               diagnose(sim, cfg, unit, tol, eq.contact_ft))
        if p_unjam is not None and (eq.pressure < p_unjam or eq.z < cfg.protocol.z_floor):
            return RelaxResult(steps, False, True, ke, fres, tres,
                               diagnose(sim, cfg, unit, tol, eq.contact_ft))
        if out_of_time or steps >= rc.max_steps:
            return RelaxResult(steps, False, False, ke, fres, tres,
                               diagnose(sim, cfg, unit, tol, eq.contact_ft))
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


def check_overlaps(sim: Simulation, max_overlap: float) -> None:
    worst = measure.largest_overlap(sim.state)
    if worst > max_overlap:
        raise RuntimeError(
            f"an overlap of {worst:.3g} diameters exceeds integration.max_overlap = "
            f"{max_overlap:g}: the pressure is too high for this stiffness (lower "
            "protocol.p_max or raise contact.kn), or the strain step is too large")
