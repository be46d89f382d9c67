r"""Event-driven quasistatic stepping: linear response between contact events, damped dynamics
only where the linear path cannot be followed (``protocol.stepper = "event"``).

Between two events a static frictional packing responds linearly to a small boundary strain
(McNamara & Herrmann's quasi-rigidity; the contact status, sticking or sliding, fixed by
Coulomb's law). For every decompression step (its size chosen by the step policy):

1. velocities are zeroed (the path is quasistatic) and the contacts classified: sliding when
   at the Coulomb limit (within ``mobilized_eps``), in the direction of their tangential
   force; rattlers (`measure.coordination`) are held, and a particle's spin is dropped as a
   degree of freedom when none of its contacts sticks (nothing resists or drives it);
2. the tangent stiffness (`granslip.engine.tangent`, the kernel linearized) of the free
   degrees of freedom is factorized (sparse LU) and the response to a unit displacement of
   the moving wall(s) solved; sliding contacts whose slip would reverse (they unload back to
   sticking) are switched and the system solved again until the statuses are consistent;
3. the next event along the linear path is predicted: a sticking contact reaching
   :math:`|F_t| = \mu F_n`, a contact opening, a gap closing. The packing is moved there
   (just past it), or to the end of the step, or by at most a quarter of the skin, with
   `Simulation.displace`, which loads the shear springs as the kernel integrates a motion and
   lets the kernel truncate the sliding ones, so their slips are counted exactly;
4. forces are continuous at an event (a contact reaches the cap, or opens or closes at zero
   force), so the statuses change in the next prediction. After every move, Newton
   iterations with the factorization in hand remove what the linear path left (the Hertz
   stiffness changes with the overlap); where they do not bring the residual below the
   relaxation tolerance (an event started an avalanche, which the linear path cannot
   follow), the ordinary damped relaxation resolves it, and its slips are counted as in the
   `relax` stepper.

The factorization is reused from step to step until an event, a relaxation or a corrector
that fails asks for a new one. Compression legs use the relax stepper. Assumptions: small
steps (linear within one), no dynamics between events (velocities are dropped), no damping
forces at rest. A tangent system singular beyond its regularization (a mechanism) hands the
rest of the step to a damped relaxation.
"""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from granslip.engine import measure
from granslip.engine.tangent import ContactRates, assemble, contact_rates
from granslip.protocol.packing import BOTTOM, TOP, Walls
from granslip.protocol.quasistatic import Relaxer, RelaxResult, Tolerances, diagnose, relax
from granslip.protocol.steppers import RelaxStepper, StepOutcome

PAST = 1e-6  # move this fraction past a predicted event (and at least this fraction of the
# step), so that it has happened
REGULARIZATION = 1e-9  # of the mean diagonal stiffness, against exact singularity
NEWTON = 4  # corrector iterations before a damped relaxation takes over
NEWTON_MOVE = 0.02  # of the skin: a larger correction is not a correction
TRUST = 0.05  # a predicted Coulomb event is trusted if the contact's overlap changes by less


class TangentSolver:
    """A factorized tangent system of the moving particles: the response to the wall load
    per unit displacement, and Newton corrections of residual forces."""

    def __init__(self, sim, cfg, wall_motion: np.ndarray):
        st = sim.state
        con = measure.contacts(sim)
        coord = measure.coordination(st, con, cfg.slips.rattler_contacts)
        self.moving = (st.wall < 0) & ~coord["rattler"]
        self.wall = wall_motion
        self.contacts: ContactRates = contact_rates(sim, _subset(con, coord["load_bearing"]))
        c = self.contacts
        mu = sim.law.xmu
        self.sigma = np.sign(c.ft)
        self.sliding = np.abs(c.ft) >= mu * c.fn * (1.0 - cfg.slips.mobilized_eps)
        self.factorizations = 0
        self.travelled = 0.0  # load applied since the factorization
        self.ok = False
        for _ in range(20):  # statuses consistent with the response they give
            if not self._factorize(mu, st.n):
                return
            rates = self.rates()
            elastic = -c.kt * (rates["xi"] - rates["psi"]) + c.ct * rates["delta"]
            unloading = self.sliding & (self.sigma * elastic <= mu * c.dfn * rates["delta"])
            if not unloading.any():
                break
            self.sliding &= ~unloading
        self.ok = True

    def _factorize(self, mu, n) -> bool:
        c = self.contacts
        self.sysm = assemble(c, self.sliding, self.sigma, mu, self.moving, self.wall)
        held = np.zeros(n, bool)
        held[c.i[~self.sliding]] = True
        held[c.j[~self.sliding]] = True
        keep = np.ones(self.sysm.jff.shape[0], bool)
        keep[self.sysm.dof[self.moving & ~held] + 2] = False  # spins nothing holds
        self.idx = np.flatnonzero(keep)
        jff = self.sysm.jff[self.idx][:, self.idx]
        self.lu = None
        self.factorizations += 1
        if jff.shape[0]:
            scale = float(np.abs(jff.diagonal()).mean()) or 1.0
            jff = jff - REGULARIZATION * scale * sp.identity(jff.shape[0], format="csc")
            try:
                self.lu = spla.splu(jff.tocsc())
            except RuntimeError:  # exactly singular
                return False
        self.v = self._solve(-self.sysm.load)
        return bool(np.all(np.isfinite(self.v)))

    def _solve(self, rhs: np.ndarray) -> np.ndarray:
        out = np.zeros(len(rhs))
        if self.lu is not None:
            out[self.idx] = self.lu.solve(rhs[self.idx])
        return out

    def _displacements(self, q, wall):
        n = len(self.moving)
        u = np.where(self.moving[:, None], 0.0, wall)
        theta = np.zeros(n)
        idx = self.sysm.dof[self.moving]
        u[self.moving, 0] = q[idx]
        u[self.moving, 1] = q[idx + 1]
        theta[self.moving] = q[idx + 2]
        return u, theta

    def motion(self):
        """Displacement (N, 2) and turn (N,) of every particle per unit load."""
        return self._displacements(self.v, self.wall)

    def rates(self) -> dict:
        """Per contact, the rates of overlap, tangential displacement and rolling term per
        unit load."""
        c = self.contacts
        u, theta = self.motion()
        du = u[c.i] - u[c.j]
        return {"delta": -np.einsum("ij,ij->i", c.n, du),
                "xi": np.einsum("ij,ij->i", c.t, du),
                "psi": c.ri * theta[c.i] + c.rj * theta[c.j]}

    def correction(self, contact_ft):
        """The Newton step dq = -J^-1 F on the moving particles' net forces and torques."""
        dof, m = self.sysm.dof, self.moving
        rhs = np.zeros(self.sysm.jff.shape[0])
        for k in range(3):
            rhs[dof[m] + k] = -contact_ft[m, k]
        return self._displacements(self._solve(rhs), np.zeros_like(self.wall))


class EventStepper:
    """See the module docstring. ``advance`` has the signature of `RelaxStepper.advance`."""

    def __init__(self, sim, walls: Walls, cfg, relaxer: Relaxer | None = None):
        self.sim, self.walls, self.cfg = sim, walls, cfg
        self.relaxer = relaxer or Relaxer(sim, cfg)
        self.relax_stepper = RelaxStepper(sim, walls, cfg, self.relaxer)
        self.solver: TangentSolver | None = None

    def wall_motion(self) -> np.ndarray:
        """Displacement of every particle per unit increase of the wall gap."""
        st = self.sim.state
        top, bottom = (1.0, 0.0) if self.cfg.protocol.moving_walls == "top" else (0.5, -0.5)
        motion = np.zeros((st.n, 2))
        motion[st.wall == TOP, 1] = top
        motion[st.wall == BOTTOM, 1] = bottom
        return motion

    def advance(self, strain: float, p_unjam, max_time=None) -> StepOutcome:
        if strain > 0:  # compression: the relax stepper's business
            self.solver = None
            return self.relax_stepper.advance(strain, p_unjam, max_time)
        sim, cfg, walls = self.sim, self.cfg, self.walls
        st = sim.state
        rc = cfg.relax
        tol = Tolerances(rc.ke_tol, rc.force_tol, rc.torque_tol)
        target = -strain * walls.height  # the gap's increase over the step
        done = 0.0
        events = timesteps = solves = 0
        st.v[:] = 0.0
        st.omega[:] = 0.0
        res = None
        while done < target * (1.0 - 1e-12):
            if self.solver is None:
                self.solver = TangentSolver(sim, cfg, self.wall_motion())
                solves += self.solver.factorizations
                if not self.solver.ok:  # a mechanism: damped dynamics take the rest
                    self.solver = None
                    out = self.relax_stepper.advance(-(target - done) / walls.height, p_unjam)
                    return StepOutcome(out.relax, strain, out.perturbation, tol.force,
                                       timesteps + out.timesteps, events + 1, solves)
            u, theta = self.solver.motion()
            speed = float(np.max(np.hypot(u[:, 0], u[:, 1]), initial=0.0))
            lam_event, trusted = self._next_event(u)
            lam = min(target - done, max(lam_event * (1.0 + PAST), PAST * target),
                      0.25 * sim.skin / speed if speed > 0 else math.inf)
            sim.displace(u * lam, theta * lam)
            self._move_walls(lam)
            self.solver.travelled += lam
            done += lam
            if lam >= lam_event:  # an event, or the edge of the trust region: re-linearize
                events += int(trusted)
                self.solver = None
            ok, con, contact_ft, fres, tres = self._correct(tol)
            res = self._static(tol, con, contact_ft, fres, tres)
            if not ok:
                res = relax(sim, walls, cfg, p_unjam, self.relaxer, tolerances=tol)
                timesteps += res.steps
                st.v[:] = 0.0
                st.omega[:] = 0.0
                self.solver = None
                if res.unjammed:
                    break
        return StepOutcome(res, strain, 0.0, tol.force, timesteps, events, solves)

    def _correct(self, tol):
        """Newton iterations on the residual forces of the moving particles (each applied
        with `Simulation.displace`), with the last factorization in hand (so its stiffness
        may be a step old: the iteration then converges linearly, not quadratically).
        Returns whether the residual reached the tolerance, and the last evaluation."""
        sim = self.sim
        solver = self.solver
        for it in range(NEWTON + 1):
            con, contact_ft = measure.contacts_and_forces(sim)
            fres, tres = measure.residuals(sim.state, contact_ft, con)
            ok = fres <= tol.force and tres <= tol.torque
            if ok or it == NEWTON:
                return ok, con, contact_ft, fres, tres
            if solver is None:
                solver = self.solver = TangentSolver(sim, self.cfg, self.wall_motion())
                if not solver.ok:
                    self.solver = None
                    return False, con, contact_ft, fres, tres
            du, dth = solver.correction(contact_ft)
            if np.max(np.abs(du), initial=0.0) > NEWTON_MOVE * sim.skin:
                # a near-floppy mode amplifies the residual: the linear model does not
                # describe the packing there, damped dynamics do
                return False, con, contact_ft, fres, tres
            sim.displace(du, dth)
        raise AssertionError("unreachable")

    def _static(self, tol, con, contact_ft, fres, tres) -> RelaxResult:
        """The result of a step that needed no relaxation: static within tolerance."""
        unit = measure.mean_contact_force(con) or 1.0
        return RelaxResult(0, True, False, 0.0, fres, tres,
                           diagnose(self.sim, con, contact_ft, self.cfg, unit, tol))

    def _move_walls(self, lam: float) -> None:
        if self.cfg.protocol.moving_walls == "top":
            self.walls.y_top += lam
        else:
            self.walls.y_top += 0.5 * lam
            self.walls.y_bottom -= 0.5 * lam

    def _next_event(self, u) -> tuple[float, bool]:
        """The load (wall displacement) at which the next contact event happens (a sticking
        contact reaching the Coulomb limit, a contact opening, a gap closing), and whether
        the linear prediction of it can be trusted. Forces and overlaps are those of the
        factorized state. The mobilization of a contact is a nonlinear function of the load
        (its overlap enters as a power), so a Coulomb event is trusted only within the load
        over which the contact's overlap changes by less than TRUST; beyond it, the returned
        load is that edge, where the packing is re-linearized and the event predicted again
        (so the approach to each event converges)."""
        s = self.solver
        c, rates = s.contacts, s.rates()
        mu = self.sim.law.xmu
        fn_rate = c.dfn * rates["delta"]
        ft_rate = -c.kt * (rates["xi"] - rates["psi"]) + c.ct * rates["delta"]
        lam = [math.inf]
        # a contact already at the cap cannot reach it: one the status iteration set
        # sticking there is neutral (sliding would unload it, sticking would load it), and
        # the kernel's cap decides during the move
        stick = ~s.sliding & (np.abs(c.ft) < mu * c.fn * (1.0 - self.cfg.slips.mobilized_eps))
        with np.errstate(divide="ignore", invalid="ignore"):
            trust = TRUST * c.overlap / np.abs(rates["delta"])
        edges = [math.inf]
        for sign in (1.0, -1.0):  # F_t + F_t' l = sign mu (F_n + F_n' l)
            den = ft_rate - sign * mu * fn_rate
            num = sign * mu * c.fn - c.ft
            with np.errstate(divide="ignore", invalid="ignore"):
                l_ = num / den
            hit = stick & (sign * den > 0) & (l_ >= 0)
            near = hit & (l_ <= trust)
            lam.append(float(l_[near].min(initial=math.inf)))
            edges.append(float(trust[hit & ~near].min(initial=math.inf)))
        opening = rates["delta"] < 0
        lam.append(float((-c.overlap[opening] / rates["delta"][opening]).min(initial=math.inf)))
        lam.append(self._gap_closing(u) + s.travelled)
        # measured from the factorized state, along which the load has travelled already
        event, edge = min(lam) - s.travelled, min(edges) - s.travelled
        return (max(event, 0.0), True) if event <= edge else (max(edge, 0.0), False)

    def _gap_closing(self, u) -> float:
        """Load at which the first open neighbor pair closes (moving as ``u`` per unit)."""
        st = self.sim.state
        cts = st.contacts
        gap = -measure.pair_overlaps(st)
        d = st.x[cts.i] - (st.x[cts.j] + cts.shift)
        n = d / np.linalg.norm(d, axis=1)[:, None]
        rate = np.einsum("ij,ij->i", n, u[cts.i] - u[cts.j])
        closing = (gap > 0) & (rate < 0)
        return float((gap[closing] / -rate[closing]).min(initial=math.inf))


def _subset(con, mask):
    return type(con)(**{f.name: getattr(con, f.name)[mask] for f in fields(con)})
