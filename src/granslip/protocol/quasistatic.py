"""Quasistatic compression-decompression cycles with relaxation after every strain step.

One *quasistatic step*: reset the slip marks, strain the packing by a small step (the moving
wall(s), and with ``strain_mode = "affine"`` the free particles too), relax to static
equilibrium with damped dynamics, then measure. The slips of the step are the contacts the
force kernel truncated at any timestep of that relaxation: counted exactly, not sampled.

A *leg* is one compression (P from ~0 up to Pmax) or one decompression (Pmax down to
unjamming). Cycles alternate them; the first ``discard_cycles`` are conditioning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from granslip.engine import measure
from granslip.engine.fire import Fire, adaptive_timestep
from granslip.engine.integrate import NO_DAMPING
from granslip.engine.simulation import Simulation
from granslip.protocol.packing import TOP, Walls

CLUSTER_COLUMNS = ["seed", "cycle", "direction", "step", "pressure", "size", "particles", "rg",
                   "x", "y"]

COLUMNS = [
    "seed", "cycle", "measured", "direction", "step", "strain", "height", "phi", "pressure",
    "p_over_p0", "sxx", "syy", "sxy", "z", "z_all", "rattlers", "contacts", "mobilized",
    "slips_contacts", "slips_onsets", "clusters", "largest_cluster", "relax_steps",
    "converged", "unjammed", "ke",
    "force_residual", "torque_residual", "top_wall_force", "snapshot", "wall_time",
    "dynamics_time",
]
# wall-clock seconds of the step, and of them inside the compiled timestep loops
TIMING_COLUMNS = ("wall_time", "dynamics_time")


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


def apply_strain(state, walls: Walls, strain: float, mode: str, moving: str) -> None:
    """Change the wall separation by the factor (1 - strain): compressive strain > 0.

    ``moving = "top"`` keeps the bottom wall fixed, ``"both"`` keeps the centre fixed. In
    ``affine`` mode the free particles' heights are mapped affinely into the new gap, which
    spreads the step over all contacts instead of loading only the first layer.
    """
    h = walls.height
    dh = -strain * h
    if moving == "top":
        d_bottom, d_top = 0.0, dh
    else:
        d_bottom, d_top = -0.5 * dh, 0.5 * dh
    y0 = walls.y_bottom
    free = state.wall < 0
    if mode == "affine":
        y = state.x[free, 1]
        state.x[free, 1] = (y0 + d_bottom) + (y - y0) * ((h + dh) / h)
    state.x[state.wall == TOP, 1] += d_top
    state.x[state.wall == 0, 1] += d_bottom
    walls.y_bottom += d_bottom
    walls.y_top += d_top


def measure_packing(sim: Simulation, walls: Walls, cfg) -> dict:
    """Static measurements of the current state (see `granslip.engine.measure`)."""
    st = sim.state
    con, contact_ft = measure.contacts_and_forces(sim)
    sigma = measure.stress_tensor(con, walls.area)
    p = measure.pressure(sigma)
    coord = measure.coordination(st, con, cfg.slips.rattler_contacts)
    distinct, onsets = st.slip_counts()
    return {
        "phi": measure.packing_fraction(st, walls.area), "pressure": p,
        "p_over_p0": p / sim.law.p0, "sxx": sigma[0, 0], "syy": sigma[1, 1],
        "sxy": 0.5 * (sigma[0, 1] + sigma[1, 0]), "z": coord["z"], "z_all": coord["z_all"],
        "rattlers": coord["rattlers"], "contacts": len(con),
        "mobilized": int(np.count_nonzero(con.mobilized(cfg.slips.mobilized_eps)
                                          & ~con.wall_contact)),
        "slips_contacts": distinct, "slips_onsets": onsets,
        # the push of the packing on the top wall, outward (+y): positive when compressed
        "top_wall_force": float(measure.wall_forces(st, contact_ft)[TOP][1]),
    }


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
        if law.model == "hertz":
            k = float(np.mean(1.5 * law.kn * np.sqrt(0.3 * ov)))  # R_eff of the mixture
        else:
            k = law.kn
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
          relaxer: Relaxer | None = None, max_time: float | None = None) -> RelaxResult:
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
    """
    rc = cfg.relax
    st = sim.state
    t_end = st.time + max_time if max_time is not None else math.inf
    relaxer = relaxer or Relaxer(sim, cfg)
    relaxer.start(walls)
    steps = 0
    free = st.wall < 0
    nfree = int(free.sum())
    rmean = float(np.mean(st.radius[free]))
    ke = fres = tres = math.inf
    unit = _force_unit(sim, measure.contacts_and_forces(sim)[0])
    since_full = 0
    while steps < rc.max_steps:
        n = min(rc.check_every, rc.max_steps - steps)
        relaxer.run(n)
        steps += n
        since_full += n
        ke_q, fmax_q, tmax_q = measure.step_residuals(
            st.v, st.omega, st.force_torque, st.mass, st.moment, st.wall, relaxer.damping,
            sim.dt)
        quick = (ke_q / nfree / unit < rc.ke_tol and fmax_q / unit < rc.force_tol
                 and tmax_q / (unit * rmean) < rc.torque_tol)
        out_of_time = st.time >= t_end
        if not (quick or since_full >= rc.full_check_every or out_of_time
                or steps >= rc.max_steps):
            continue
        since_full = 0
        con, contact_ft = measure.contacts_and_forces(sim)
        ke_t, _ = measure.kinetic_energy(st)
        unit = _force_unit(sim, con)
        ke = ke_t / nfree / unit
        fres, tres = measure.residuals(st, contact_ft, con)
        if len(con) == 0:
            fres = tres = 0.0
        if ke < rc.ke_tol and fres < rc.force_tol and tres < rc.torque_tol:
            return RelaxResult(steps, True, False, ke, fres, tres)
        if p_unjam is not None:
            p = measure.pressure(measure.stress_tensor(con, walls.area))
            z = measure.coordination(st, con, cfg.slips.rattler_contacts)["z"]
            if p < p_unjam or z < cfg.protocol.z_floor:
                return RelaxResult(steps, False, True, ke, fres, tres)
        if out_of_time:
            break
        relaxer.refresh()
    return RelaxResult(steps, False, False, ke, fres, tres)


def _force_unit(sim: Simulation, con) -> float:
    """<F_c>, the unit of the residuals; a loose packing without contacts gets a tiny one."""
    fmean = measure.mean_contact_force(con)
    return fmean if fmean > 0 else sim.law.p0 * 1e-6


def check_overlaps(sim: Simulation, max_overlap: float) -> None:
    worst = float(measure.pair_overlaps(sim.state).max(initial=0.0))
    if worst > max_overlap:
        raise RuntimeError(
            f"an overlap of {worst:.3g} diameters exceeds integration.max_overlap = "
            f"{max_overlap:g}: the pressure is too high for this stiffness (lower "
            "protocol.p_max or raise contact.kn), or the strain step is too large")


class Leg:
    """Bookkeeping of one leg; `row()` turns a step's measurements into a table row."""

    def __init__(self, seed, cycle, measured, direction, h0):
        self.seed, self.cycle, self.measured, self.direction = seed, cycle, measured, direction
        self.h0 = h0

    def row(self, step, walls, meas, res: RelaxResult, snapshot, wall_time,
            dynamics_time) -> dict:
        row = {"seed": self.seed, "cycle": self.cycle, "measured": int(self.measured),
               "direction": self.direction, "step": step,
               "strain": 1.0 - walls.height / self.h0, "height": walls.height}
        row.update(meas)
        row.update({"relax_steps": res.steps, "converged": int(res.converged),
                    "unjammed": int(res.unjammed), "ke": res.ke,
                    "force_residual": res.force_residual,
                    "torque_residual": res.torque_residual, "snapshot": snapshot,
                    "wall_time": wall_time, "dynamics_time": dynamics_time})
        return row

