r"""Event-driven quasistatic stepping: linear response between contact events, damped dynamics
only where the linear path cannot be followed (``protocol.stepper = "event"``).

Between two events a static frictional packing responds linearly to a small boundary strain
(McNamara & Herrmann's quasi-rigidity; the contact status, sticking or sliding, fixed by
Coulomb's law). For every decompression step (its size chosen by the step policy):

1. velocities are zeroed (the path is quasistatic); a tangent system (`TangentSolver`: the
   kernel linearized by `granslip.engine.tangent`, factorized by sparse LU) gives the
   response of the load-bearing disks (x, y, spin) to a unit displacement of the moving
   wall(s). Contacts are sticking or sliding (at the Coulomb limit, within
   ``mobilized_eps``, in the direction of their tangential force); sliding contacts the
   response unloads stick again, sticking ones at the cap it loads further slide, until the
   statuses are consistent. Rattlers are held by the system and follow their partners so
   that their contact forces stay as they are;
2. the next event along the linear path is predicted (`EventStepper._next_event`): a
   sticking contact reaching :math:`|F_t| = \mu F_n` (the Hertz factor cancels from the
   condition, which is linear along the path), and for Hooke contacts an opening or a gap
   closing. The packing is moved there (just past it), or to the end of the step, or by at
   most a quarter of the skin, with `Simulation.displace`, which loads the shear springs as
   the kernel integrates a motion and lets the kernel truncate the sliding ones, so their
   slips are counted exactly;
3. forces are continuous at an event (a contact reaches the cap, or opens or closes at zero
   force), so the event only changes the system: the contact's 6x6 block, a change of rank
   <= 2 that is carried as a Woodbury update of the LU instead of a new factorization;
4. Newton iterations remove what the linear path left (the Hertz stiffness changes with the
   overlap), on the statuses the kernel's cap gave the move and with rattlers pushed towards
   zero force; where they do not bring the residual below the relaxation tolerance (the
   relax stepper's for the same step: `steppers.step_tolerances` of the perturbation its
   strain would cause, `steppers.strain_perturbation`), once more with a fresh
   factorization, and then the ordinary damped relaxation resolves it (an
   avalanche, a mechanism), its slips counted as in the `relax` stepper.

The factorization is reused across events and steps until the rank of its updates reaches
MAX_RANK, a rattler gains a contact, or a corrector fails. Compression legs use the relax
stepper. Assumptions: small steps (linear within one), no dynamics between events
(velocities are dropped), no damping forces at rest.
"""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from granslip.engine import measure
from granslip.engine.neighbor import pair_keys
from granslip.engine.tangent import ContactRates, assemble, contact_jacobians, contact_rates
from granslip.protocol.packing import BOTTOM, TOP, Walls
from granslip.protocol.quasistatic import Relaxer, RelaxResult, diagnose, relax
from granslip.protocol.steppers.base import StepOutcome, step_tolerances, strain_perturbation
from granslip.protocol.steppers.relax import RelaxStepper

PAST = 1e-6  # move this fraction past a predicted event (and at least this fraction of the
# step), so that it has happened
REGULARIZATION = 1e-9  # of the mean diagonal stiffness, against exact singularity
NEWTON = 4  # corrector iterations before a fresh linearization (then a damped
# relaxation) takes over
NEWTON_MOVE = 0.02  # of the skin: a larger correction is not a correction
MAX_RANK = 96  # of the Woodbury correction carried before a new factorization
SPIN_ANCHOR = 1e-6  # torsional stiffness on every spin, of the mean k_t R^2
DIVERGING = 1.5  # a Newton step that raises the force residual this much ends the corrector
FLOPPY = 50.0  # a disk moving this much faster than the wall: a near-mechanism
MAX_MOVES = 400  # linear moves in one step; beyond, damped dynamics take the rest of it (a
# contact that opens and closes at zero force without end, a spin that keeps the moves tiny)


class TangentSolver:
    """The factorized tangent system of the moving particles: their response to the wall load
    per unit displacement, and Newton corrections of residual forces.

    Every contact adds its 6x6 block (`tangent.contact_jacobians`) to J. An event changes
    one block by a matrix of rank <= 2 (a status change only alters the F_t row, which acts
    along one generalized direction: rank one; an opening removes, a closing adds a block),
    so events do not need a new factorization: the changes are carried as a Woodbury
    correction of the LU (one multi-right-hand-side triangular solve per batch of changes)
    until their rank reaches ``MAX_RANK``. The stiffness of the blocks stays that of the
    linearization point in between (Newton, on the kernel's forces, absorbs the drift). The
    system keeps its particles by tag, so a neighbor rebuild that reorders them does not
    invalidate it. Every spin is a degree of freedom, anchored by a tiny torsional stiffness;
    the turn of a particle with no sticking contact (nothing resists or drives it) is set to
    zero."""

    def __init__(self, sim, cfg, wall_motion: np.ndarray, con=None):
        st = sim.state
        con = measure.contacts(sim) if con is None else con
        coord = measure.coordination(st, con, cfg.slips.rattler_contacts)
        self.moving = (st.wall < 0) & ~coord["rattler"]
        self.rattler = coord["rattler"]
        self.wall = wall_motion
        self.tag = st.tag.copy()
        self.mu = sim.law.xmu
        bearing = coord["load_bearing"]
        # the contacts of rattlers: not in J; the rattlers follow their partners along them
        self.rattler_contacts = contact_rates(sim, _subset(con, ~bearing))
        self.rattler_keys = pair_keys(con.tag_i[~bearing], con.tag_j[~bearing])
        self.rattler_touching = np.ones(len(self.rattler_keys), bool)
        self.lin: ContactRates = contact_rates(sim, _subset(con, bearing))
        c = self.lin
        self.keys = pair_keys(st.tag[c.i], st.tag[c.j])
        self.open = np.zeros(len(c.i), bool)  # listed contacts that have opened since
        self.sigma = np.sign(c.ft)
        self.sliding = _at_cap(c, self.mu, cfg.slips.mobilized_eps)
        self.factorizations = 0
        self._seen = None  # the last `current`: (con, act, cur)
        self.ok = False
        for _ in range(20):  # statuses consistent with the response they give
            if not self._factorize():
                return
            unloading = self.unloading(c, self._rates(c, *self._motion_own()), slice(None))
            if not unloading.any():
                break
            self.sliding &= ~unloading
        self.ok = True

    # --- factorization and solves -------------------------------------------------------
    def _factorize(self) -> bool:
        c = self.lin
        self.sysm = assemble(c, self.sliding, self.sigma, self.mu, self.moving, self.wall)
        self.blocks = self.sysm.blocks
        jff = self.sysm.jff
        m = jff.shape[0]
        self.factorizations += 1
        # the Woodbury correction J = LU + U V^T: LU^-1 U, V^T and I + V^T LU^-1 U, in
        # buffers of MAX_RANK of which the first ``rank`` are in use
        self._zt = np.zeros((MAX_RANK, m))  # (LU^-1 U)^T, rows contiguous
        self._vt = np.zeros((MAX_RANK, m))
        self._cap = np.zeros((MAX_RANK, MAX_RANK))
        self.rank = 0
        self.lu = None
        if m:
            scale = float(np.abs(jff.diagonal()).mean()) or 1.0
            spins = np.zeros(m)
            spins[2::3] = SPIN_ANCHOR * float(
                np.mean(c.kt * (c.ri ** 2 + c.rj ** 2)) if len(c.i) else scale)
            jff = jff - sp.diags(REGULARIZATION * scale + spins, format="csc")
            try:
                self.lu = spla.splu(jff.tocsc())
            except RuntimeError:  # exactly singular
                return False
        self._load_changed()
        return bool(np.all(np.isfinite(self.v)))

    def _load_changed(self) -> None:
        self.y_load = self.lu.solve(-self.sysm.load) if self.lu is not None else None
        self._respond()

    def _respond(self) -> None:
        """The response to the wall load, from its solve with the LU (``y_load``)."""
        self._motion = None  # (the state's tag array, u, theta) of the last `motion`
        if self.y_load is None:
            self.v = np.zeros(len(self.sysm.load))
            return
        self.v = self.y_load.copy()
        if self.rank:
            self.v -= self._woodbury(self.y_load)

    def _woodbury(self, y: np.ndarray) -> np.ndarray:
        """The correction to LU^-1 rhs = ``y`` for the updates since the factorization."""
        r = self.rank
        return self._zt[:r].T @ np.linalg.solve(self._cap[:r, :r], self._vt[:r] @ y)

    def _solve(self, rhs: np.ndarray) -> np.ndarray:
        """J^-1 rhs on the free DOF, Woodbury-corrected."""
        if self.lu is None:
            return np.zeros(len(rhs))
        y = self.lu.solve(rhs)
        if self.rank:
            y -= self._woodbury(y)
        return y

    # --- changes of the contacts' blocks ------------------------------------------------
    def _blocks(self, ks, sliding, sigma) -> np.ndarray:
        return contact_jacobians(_subset(self.lin, ks), sliding, sigma, self.mu)

    def _update(self, ks: np.ndarray, new: np.ndarray) -> bool:
        """Replace the blocks of contacts ``ks`` by ``new`` (K, 6, 6): J, the wall load and
        the response change; False where the accumulated rank would pass MAX_RANK (a new
        factorization is due)."""
        c, dof = self.lin, self.sysm.dof
        m = len(self.sysm.load)
        delta = new - self.blocks[ks]
        self.blocks[ks] = new
        # (K, 6) the free DOF of each block's coordinates, or -1
        local = np.concatenate([np.where(self.moving[p, None], dof[p, None] + np.arange(3), -1)
                                for p in (c.i[ks], c.j[ks])], axis=1)
        free = local >= 0
        # the prescribed (wall) coordinates' columns times their motion: the load
        prescribed = np.zeros((len(ks), 6))
        prescribed[:, 0:2] = self.wall[c.i[ks]]
        prescribed[:, 3:5] = self.wall[c.j[ks]]
        prescribed[free] = 0.0
        dload = np.einsum("kab,kb->ka", delta, prescribed)
        load_changed = bool(np.any(dload[free]))
        np.add.at(self.sysm.load, local[free], dload[free])
        # the free-free part, factored (rank <= 2 per contact in practice)
        delta = delta * (free[:, :, None] & free[:, None, :])
        u_, s_, vt_ = np.linalg.svd(delta)
        keep = s_ > 1e-12 * np.maximum(s_[:, :1], 1e-300)
        kk, rr = np.nonzero(keep & (s_ > 0))
        if len(kk):
            if self.rank + len(kk) > MAX_RANK or self.lu is None:
                return False
            u_new = np.zeros((m, len(kk)))
            vt_new = np.zeros((len(kk), m))
            cols = np.arange(len(kk))
            for a in range(6):  # scatter each block coordinate a into its DOF
                on = free[kk, a]
                u_new[local[kk[on], a], cols[on]] = u_[kk[on], a, rr[on]] * s_[kk[on], rr[on]]
                vt_new[cols[on], local[kk[on], a]] = vt_[kk[on], rr[on], a]
            z_new = self.lu.solve(u_new)
            r, e = self.rank, self.rank + len(kk)
            self._cap[:r, r:e] = self._vt[:r] @ z_new
            self._cap[r:e, :r] = vt_new @ self._zt[:r].T
            self._cap[r:e, r:e] = np.eye(len(kk)) + vt_new @ z_new
            self._zt[r:e] = z_new.T
            self._vt[r:e] = vt_new
            self.rank = e
        if load_changed:
            self._load_changed()
        else:
            self._respond()
        return bool(np.all(np.isfinite(self.v)))

    def set_status(self, ks, sliding, sigma) -> bool:
        """Contacts ``ks`` (system indices) sticking or sliding in direction ``sigma``."""
        ks = np.atleast_1d(np.asarray(ks, np.int64))
        if not len(ks):
            return True
        sliding = np.broadcast_to(np.asarray(sliding, bool), ks.shape).copy()
        sigma = np.broadcast_to(np.asarray(sigma, float), ks.shape).copy()
        self.sliding[ks] = sliding
        self.sigma[ks] = sigma
        return self._update(ks, self._blocks(ks, sliding, sigma))

    def unloading(self, c: ContactRates, rates: dict, act) -> np.ndarray:
        """Of the contacts ``act`` (``c`` their state, ``rates`` their rates), the sliding ones
        whose slip the response reverses (back to sticking)."""
        elastic = -c.kt * (rates["xi"] - rates["psi"]) + c.ct * rates["delta"]
        return self.sliding[act] & (self.sigma[act] * elastic <= self.mu * c.dfn * rates["delta"])

    # --- motion, in the particle order of the state now ---------------------------------
    def _displacements(self, q, wall):
        n = len(self.moving)
        u = np.where(self.moving[:, None], 0.0, wall)
        theta = np.zeros(n)
        idx = self.sysm.dof[self.moving]
        u[self.moving, 0] = q[idx]
        u[self.moving, 1] = q[idx + 1]
        held = np.zeros(n, bool)  # spins some sticking contact holds
        stick = ~self.sliding & ~self.open
        held[self.lin.i[stick]] = True
        held[self.lin.j[stick]] = True
        theta[self.moving] = np.where(held[self.moving], q[idx + 2], 0.0)
        return u, theta

    def _motion_own(self):
        u, theta = self._displacements(self.v, self.wall)
        return self._follow(u), theta

    def _follow(self, u: np.ndarray) -> np.ndarray:
        """``u`` with each rattler moved so that its contacts' forces stay as they are
        (to first order, one pass: a rattler's rattler partners count as held): the linear
        model holds the rattlers, but the motion of their partners would load them."""
        c = _subset(self.rattler_contacts, self.rattler_touching)
        if not len(c.i):
            return u
        k, stiffness, sel = _rattler_stiffness(c, self.rattler)
        pull = np.zeros((len(self.moving), 2))
        for me, other in ((c.i, c.j), (c.j, c.i)):
            mine = self.rattler[me]
            np.add.at(pull, me[mine], np.einsum("cab,cb->ca", k[mine], u[other[mine]]))
        u = u.copy()
        u[sel] = np.linalg.solve(stiffness[sel], pull[sel, :, None])[:, :, 0]
        return u

    def _order(self, state) -> np.ndarray:
        """For each particle of ``state`` now, its index in this system."""
        return _positions(self.tag)[state.tag]

    def rattler_now(self, state) -> np.ndarray:
        return self.rattler[self._order(state)]

    def motion(self, state):
        """Displacement (N, 2) and turn (N,) of every particle of ``state`` per unit load."""
        if self._motion is None or self._motion[0] is not state.tag:
            u, theta = self._motion_own()
            order = self._order(state)
            self._motion = (state.tag, u[order], theta[order])
        return self._motion[1], self._motion[2]

    @staticmethod
    def _rates(c: ContactRates, u, theta) -> dict:
        du = u[c.i] - u[c.j]
        return {"delta": -np.einsum("ij,ij->i", c.n, du),
                "xi": np.einsum("ij,ij->i", c.t, du),
                "psi": c.ri * theta[c.i] + c.rj * theta[c.j]}

    def current(self, sim, con):
        """This system's touching contacts as they are in ``con`` (the state now): their
        system indices ``act``, their `ContactRates` and rates of overlap, tangential
        displacement and rolling term per unit load; ``aligned`` is left holding their
        indices in ``con``. Contacts that opened since are removed from J, new ones between
        moving particles or walls added (sticking, with their stiffness now), new ones of a
        rattler added to those it follows. None where a new factorization is due (the rank
        is spent)."""
        st = sim.state
        if self._seen is not None and self._seen[0] is con:  # asked again of the same state
            act, cur = self._seen[1:]
            return act, cur, self._rates(cur, *self.motion(st))
        keys = pair_keys(con.tag_i, con.tag_j)
        order = np.argsort(keys)
        sorted_keys = keys[order]
        pos = np.searchsorted(sorted_keys, self.keys)
        touching = (pos < len(keys)) & (sorted_keys[np.minimum(pos, len(keys) - 1)] == self.keys)
        opened = np.flatnonzero(~touching & ~self.open)
        if len(opened):
            self.open[opened] = True
            self.sliding[opened] = False
            if not self._update(opened, np.zeros((len(opened), 6, 6))):
                return None
        rattler_touching = _member(self.rattler_keys, sorted_keys)
        if not np.array_equal(rattler_touching, self.rattler_touching):
            self.rattler_touching = rattler_touching
            self._motion = None
        closing = order[~(_member(sorted_keys, np.sort(self.keys))
                          | _member(sorted_keys, np.sort(self.rattler_keys)))]
        reclosed = np.flatnonzero(touching & self.open)
        where = self._order(st)  # current -> system particle index
        of_rattler = self.rattler[where[con.i[closing]]] | self.rattler[where[con.j[closing]]]
        if of_rattler.any():  # a rattler touched: it follows along this contact too (and,
            # should it carry load now, relaxes by itself in the corrector)
            new = contact_rates(sim, _subset(con, closing[of_rattler]))
            new.i, new.j = where[new.i], where[new.j]
            self.rattler_contacts = _concat(self.rattler_contacts, new)
            self.rattler_keys = np.concatenate([self.rattler_keys, keys[closing[of_rattler]]])
            self.rattler_touching = np.concatenate(
                [self.rattler_touching, np.ones(int(of_rattler.sum()), bool)])
            self._motion = None
            closing = closing[~of_rattler]
        if len(closing) or len(reclosed):
            fresh = contact_rates(sim, _subset(con, np.concatenate(
                [order[pos[reclosed]], closing])))
            fresh.i, fresh.j = where[fresh.i], where[fresh.j]
            nre = len(reclosed)
            for f in fields(fresh):
                getattr(self.lin, f.name)[reclosed] = getattr(fresh, f.name)[:nre]
            self.lin = _concat(self.lin, _subset(fresh, slice(nre, None)))
            added = np.arange(len(self.keys), len(self.keys) + len(closing))
            self.keys = np.concatenate([self.keys, keys[closing]])
            self.open = np.concatenate([self.open, np.zeros(len(closing), bool)])
            self.open[reclosed] = False
            self.sliding = np.concatenate([self.sliding, np.zeros(len(closing), bool)])
            self.sigma = np.concatenate([self.sigma, np.zeros(len(closing))])
            self.blocks = np.concatenate([self.blocks, np.zeros((len(closing), 6, 6))])
            ks = np.concatenate([reclosed, added])
            self.sliding[ks] = False
            self.sigma[ks] = np.sign(self.lin.ft[ks])
            if not self._update(ks, self._blocks(ks, self.sliding[ks], self.sigma[ks])):
                return None
            pos = np.searchsorted(sorted_keys, self.keys)
        act = np.flatnonzero(~self.open)
        self.aligned = order[pos[act]]
        cur = contact_rates(sim, _subset(con, self.aligned))
        self._seen = (con, act, cur)
        return act, cur, self._rates(cur, *self.motion(st))

    def correction(self, state, contact_ft):
        """The Newton step dq = -J^-1 F on the moving particles' net forces and torques
        (``contact_ft`` and the result in the order of ``state``)."""
        dof, m = self.sysm.dof, self.moving
        own = contact_ft[_positions(state.tag)[self.tag]]
        rhs = np.zeros(self.sysm.jff.shape[0])
        for k in range(3):
            rhs[dof[m] + k] = -own[m, k]
        u, theta = self._displacements(self._solve(rhs), np.zeros_like(self.wall))
        order = self._order(state)
        return u[order], theta[order]


class EventStepper:
    """See the module docstring. ``advance`` has the signature of `RelaxStepper.advance`."""

    def __init__(self, sim, walls: Walls, cfg, relaxer: Relaxer | None = None):
        self.sim, self.walls, self.cfg = sim, walls, cfg
        self.relaxer = relaxer or Relaxer(sim, cfg)
        self.relax_stepper = RelaxStepper(sim, walls, cfg, self.relaxer)
        self.solver: TangentSolver | None = None
        self.factorizations = 0  # over the stepper's life

    def _wall_shares(self) -> tuple[float, float]:
        """How far the top and the bottom wall move per unit increase of the wall gap."""
        return (1.0, 0.0) if self.cfg.protocol.moving_walls == "top" else (0.5, -0.5)

    def wall_motion(self) -> np.ndarray:
        """Displacement of every particle per unit increase of the wall gap."""
        st = self.sim.state
        top, bottom = self._wall_shares()
        motion = np.zeros((st.n, 2))
        motion[st.wall == TOP, 1] = top
        motion[st.wall == BOTTOM, 1] = bottom
        return motion

    def _new_solver(self, con) -> TangentSolver | None:
        solver = TangentSolver(self.sim, self.cfg, self.wall_motion(), con)
        self.factorizations += solver.factorizations
        self.solver = solver if solver.ok else None
        return self.solver

    def _current(self, con):
        """`TangentSolver.current` of the solver in hand, or of a new one where that is due;
        None for a mechanism."""
        for _ in range(2):
            if self.solver is None and self._new_solver(con) is None:
                return None
            now = self.solver.current(self.sim, con)
            if now is not None:
                return now
            self.solver = None
        return None

    def prediction(self, con):
        """From the state now (its touching contacts ``con``): the motion per unit load
        (displacements, turns), the load to the next event and the event (`_next_event`),
        with statuses consistent with the response; None for a mechanism."""
        for _ in range(2):
            now = self._current(con)
            if now is None:
                return None
            rates = self._consistent(*now)
            if rates is not None:
                u, theta = self.solver.motion(self.sim.state)
                return (u, theta, *self._next_event(now[0], now[1], rates, u))
            self.solver = None
        return None

    def advance(self, strain: float, p_unjam, max_time=None) -> StepOutcome:
        if strain > 0:  # compression: the relax stepper's business
            self.solver = None
            return self.relax_stepper.advance(strain, p_unjam, max_time)
        sim, cfg, walls = self.sim, self.cfg, self.walls
        st = sim.state
        st.v[:] = 0.0
        st.omega[:] = 0.0
        # settled to the relax stepper's tolerances for the same step
        perturbation = (strain_perturbation(sim, walls, strain, cfg)
                        if cfg.relax.tolerance == "step" else 0.0)
        tol = step_tolerances(cfg.relax, perturbation)
        target = -strain * walls.height  # the gap's increase over the step
        done = 0.0
        events = timesteps = moves = 0
        solves0 = self.factorizations
        con, contact_ft = measure.contacts_and_forces(sim)
        res = None  # the last relaxation, while it is the last thing that settled the step
        while done < target * (1.0 - 1e-12):
            moves += 1
            prediction = None if moves > MAX_MOVES else self.prediction(con)
            if prediction is not None:
                u, theta, lam_event, event = prediction
                speed = _largest_move(st, u, theta)  # of a disk's centre or rim
            if prediction is None or speed > FLOPPY:
                # a mechanism or a near one (a disk nearly free to turn or move), or moves
                # without end: the linear path is no guide, damped dynamics take the rest
                out = self.relax_stepper.advance(-(target - done) / walls.height, p_unjam)
                return StepOutcome(out.relax, strain, out.perturbation, tol.force,
                                   timesteps + out.timesteps, events + 1,
                                   self.factorizations - solves0)
            lam = min(target - done, max(lam_event * (1.0 + PAST), PAST * target),
                      0.25 * sim.skin / speed if speed > 0 else math.inf)
            sim.displace(u * lam, theta * lam)
            self._move_walls(lam)
            done += lam
            if lam >= lam_event and event is not None:
                events += 1
                if event[0] == "coulomb" and not self.solver.set_status(event[1], True,
                                                                        event[2]):
                    self.solver = None
                # an opening or closing is taken up by the next `TangentSolver.current`
            ok, con, contact_ft, fres, tres = self._correct(tol)
            if not ok:
                res = relax(sim, walls, cfg, p_unjam, self.relaxer, tolerances=tol)
                timesteps += res.steps
                st.v[:] = 0.0
                st.omega[:] = 0.0
                self.solver = None
                if res.unjammed:
                    break
                con, contact_ft = measure.contacts_and_forces(sim)
                continue
            res = None
        if res is None:
            fres, tres = measure.residuals(st, contact_ft, con)
            res = self._static(tol, con, contact_ft, fres, tres)
        return StepOutcome(res, strain, perturbation, tol.force, timesteps, events,
                           self.factorizations - solves0)

    def _consistent(self, act, c: ContactRates, rates: dict) -> dict | None:
        """Make the statuses consistent with the response they give (sliding contacts it
        unloads stick again; sticking ones at the cap that it loads further slide), each
        contact switched at most once: where both statuses contradict the response (a
        neutral contact of a non-symmetric frictional system) the last one stays, and the
        kernel's cap decides on the move. Returns the rates of the response, or None where
        a new factorization is due."""
        s = self.solver
        switched = np.zeros(len(act), bool)
        for _ in range(20):
            back = s.unloading(c, rates, act) & ~switched
            fwd = self._overloading(act, c, rates) & ~switched
            if not back.any() and not fwd.any():
                return rates
            if not (s.set_status(act[back], False, s.sigma[act[back]])
                    and s.set_status(act[fwd], True, np.sign(c.ft[fwd]))):
                return None
            switched |= back | fwd
            rates = s._rates(c, *s.motion(self.sim.state))
        return None

    def _overloading(self, act, c, rates) -> np.ndarray:
        """Of the contacts ``act``, the sticking ones at the cap the response loads beyond it."""
        mu = self.sim.law.xmu
        ft_rate = -c.kt * (rates["xi"] - rates["psi"]) + c.ct * rates["delta"]
        return (~self.solver.sliding[act] & _at_cap(c, mu, self.cfg.slips.mobilized_eps)
                & (np.sign(c.ft) * ft_rate > mu * c.dfn * rates["delta"]))

    def _kernel_statuses(self, con, flipped: set, both_ways: bool) -> bool:
        """Take the statuses the kernel's Coulomb cap gave the last move, so that Newton
        iterates on the branch of the piecewise-linear response the packing is on: a
        sticking contact the cap truncated slides (in the direction of F_t), and with
        ``both_ways`` (a fresh linearization) a sliding one that fell below the cap (beyond
        ``mobilized_eps``) sticks, each contact (its key in ``flipped``) at most once per
        corrector. Newton's own small corrections release contacts that the load then
        brings back to the cap; taking those releases every time would cycle (at low
        pressure a fifth of the contacts are such neutral ones), so a linearization in use
        takes slides only, and the next prediction's consistency check the releases. False
        where a new factorization is due."""
        s = self.solver
        now = s.current(self.sim, con)
        if now is None:
            return False
        act, c, _ = now
        free = ~np.isin(s.keys[act], list(flipped)) if flipped else np.ones(len(act), bool)
        slide = free & con.truncated[s.aligned] & ~s.sliding[act]
        stick = np.zeros(len(act), bool)
        if both_ways:
            stick = free & s.sliding[act] & ~_at_cap(c, s.mu, self.cfg.slips.mobilized_eps)
        flipped.update(s.keys[act[slide | stick]].tolist())
        return (s.set_status(act[slide], True, np.sign(c.ft[slide]))
                and s.set_status(act[stick], False, s.sigma[act[stick]]))

    def _correct(self, tol):
        """Newton iterations on the residual forces of the moving particles (each applied
        with `Simulation.displace`), rattlers pushed towards zero force alongside
        (`_rattler_moves`), on the statuses of `_kernel_statuses`. First with the
        factorization in hand (its stiffness may be some events old: the iteration then
        converges linearly, not quadratically); where that does not converge, once more
        from a fresh linearization. A step that raises the residual (Newton on a
        piecewise-linear response can) ends it at once, so that the damped relaxation that
        then takes over starts near the path. Returns whether the residual reached the
        tolerance, and the last evaluation."""
        sim = self.sim
        fresh = retried = self.solver is None
        it = 0
        flipped: set = set()
        last = math.inf
        while True:
            con, contact_ft = measure.contacts_and_forces(sim)
            fres, tres = measure.residuals(sim.state, contact_ft, con)
            if fres <= tol.force and tres <= tol.torque:
                return True, con, contact_ft, fres, tres
            if fres > DIVERGING * last:
                return False, con, contact_ft, fres, tres
            last = fres
            du = None
            if self.solver is not None and not self._kernel_statuses(con, flipped, fresh):
                self.solver = None
            if it < NEWTON and self.solver is not None:
                du, dth = self.solver.correction(sim.state, contact_ft)
                if _largest_move(sim.state, du, dth) > NEWTON_MOVE * sim.skin:
                    du = None  # a near-floppy mode amplifies the residual
                else:
                    du += self._rattler_moves(con, contact_ft)
            if du is None:
                if retried or self._new_solver(con) is None:
                    # the linear model does not describe the packing here: damped dynamics do
                    return False, con, contact_ft, fres, tres
                it, retried, fresh, last = 0, True, True, math.inf
                flipped.clear()
                continue
            sim.displace(du, dth)
            it += 1

    def _rattler_moves(self, con, contact_ft) -> np.ndarray:
        """Displacements (N, 2) that take the rattlers' contacts towards zero force: the
        linear model holds them (they carry no load and their stiffness is singular), but a
        neighbor's motion loads them; a Newton step on each rattler alone, with its contacts'
        normal and tangential stiffness (for Hertz the overlap falls by 2/3 per step, so a
        contact that should open approaches zero force without overshooting)."""
        st = self.sim.state
        du = np.zeros((st.n, 2))
        rattler = self.solver.rattler_now(st)
        touch = rattler[con.i] | rattler[con.j]
        if not touch.any():
            return du
        _, stiffness, sel = _rattler_stiffness(contact_rates(self.sim, _subset(con, touch)),
                                               rattler)
        du[sel] = np.linalg.solve(stiffness[sel], contact_ft[sel, :2, None])[:, :, 0]
        return du

    def _static(self, tol, con, contact_ft, fres, tres) -> RelaxResult:
        """The result of a step that needed no relaxation: static within tolerance."""
        unit = measure.mean_contact_force(con) or 1.0
        return RelaxResult(0, True, False, 0.0, fres, tres,
                           diagnose(self.sim, self.cfg, unit, tol))

    def _move_walls(self, lam: float) -> None:
        top, bottom = self._wall_shares()
        self.walls.y_top += top * lam
        self.walls.y_bottom += bottom * lam

    def _next_event(self, act, c: ContactRates, rates: dict, u) -> tuple[float, tuple | None]:
        """The load (wall displacement) from the state now to the next contact event along
        the linear path, and the event: ``("coulomb", k, sign)`` (sticking contact k, a
        system index, reaching F_t = sign mu F_n) or ``("contact",)`` (a Hooke contact
        opening or a gap closing); (inf, None) where none comes.

        Both laws scale the normal and the tangential force of a contact by the same factor
        p (Hertz: sqrt(R delta), Hooke: 1): F_n = k_n p delta, F_t = -k_t p s, with s the
        shear spring. So p cancels from the Coulomb condition |k_t s| = mu k_n delta, which is
        linear in the spring and the overlap, and these are linear along the path: the
        predicted event is exact to second order in the motion, however far it is (the
        forces themselves are not linear in the load for Hertz). A Hertz contact's force and
        stiffness vanish continuously at zero overlap, so its openings and closings are not
        events: the system drops or adds its block at the next prediction. A Hooke contact's
        stiffness jumps there, so the linear path stops at them."""
        mu = self.sim.law.xmu
        ft_rate = -c.kt * (rates["xi"] - rates["psi"])  # at fixed p
        with np.errstate(divide="ignore", invalid="ignore"):
            limit_rate = mu * c.fn * rates["delta"] / c.overlap  # mu k_n p d(delta)
        # a contact already at the cap cannot reach it: one set sticking there is neutral
        # (sliding would unload it, sticking would load it), and the kernel's cap decides
        stick = ~self.solver.sliding[act] & ~_at_cap(c, mu, self.cfg.slips.mobilized_eps)
        best: tuple[float, tuple | None] = (math.inf, None)
        for sign in (1.0, -1.0):  # F_t + F_t' l = sign mu F_n (1 + delta' l / delta)
            den = ft_rate - sign * limit_rate
            num = sign * mu * c.fn - c.ft
            with np.errstate(divide="ignore", invalid="ignore"):
                load = num / den
            hit = np.flatnonzero(stick & (sign * den > 0) & (load >= 0))
            if len(hit):
                k = int(hit[np.argmin(load[hit])])
                if load[k] < best[0]:
                    best = (float(load[k]), ("coulomb", int(act[k]), sign))
        if self.sim.law.contact_model.loaded_when_opening:
            opening = rates["delta"] < 0
            first = min(float((-c.overlap[opening] / rates["delta"][opening]).min(
                initial=math.inf)), self._gap_closing(u))
            if first < best[0]:
                best = (first, ("contact",))
        return best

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


def _subset(con, select):
    return type(con)(**{f.name: getattr(con, f.name)[select] for f in fields(con)})


def _concat(a: ContactRates, b: ContactRates) -> ContactRates:
    return ContactRates(**{f.name: np.concatenate([getattr(a, f.name), getattr(b, f.name)])
                           for f in fields(a)})


def _at_cap(c: ContactRates, mu: float, eps: float) -> np.ndarray:
    """Contacts at the Coulomb limit: mobilized within ``eps`` (``slips.mobilized_eps``)."""
    return np.abs(c.ft) >= mu * c.fn * (1.0 - eps)


def _rattler_stiffness(c: ContactRates, rattler: np.ndarray):
    """The translational stiffness (normal and tangential springs) of each contact of ``c``
    (C, 2, 2), its sum over the contacts of each ``rattler`` particle (N, 2, 2), and the
    rattlers that have some."""
    k = (c.dfn[:, None, None] * np.einsum("ci,cj->cij", c.n, c.n)
         + c.kt[:, None, None] * np.einsum("ci,cj->cij", c.t, c.t))
    stiffness = np.zeros((len(rattler), 2, 2))
    for me in (c.i, c.j):
        mine = rattler[me]
        np.add.at(stiffness, me[mine], k[mine])
    return k, stiffness, np.flatnonzero(rattler & (np.trace(stiffness, axis1=1, axis2=2) > 0))


def _largest_move(state, u: np.ndarray, theta: np.ndarray) -> float:
    """The largest displacement of a disk's centre or of its rim (turn times radius): a
    nearly free spin (a disk held by one weak sticking contact) can turn far under a small
    load, and its sliding contacts slide by as much."""
    centre = np.hypot(u[:, 0], u[:, 1]).max(initial=0.0)
    return float(max(centre, np.abs(theta * state.radius).max(initial=0.0)))


def _member(keys: np.ndarray, sorted_set: np.ndarray) -> np.ndarray:
    """Whether each of ``keys`` is in ``sorted_set``."""
    if not len(sorted_set):
        return np.zeros(len(keys), bool)
    pos = np.minimum(np.searchsorted(sorted_set, keys), len(sorted_set) - 1)
    return sorted_set[pos] == keys


def _positions(tags: np.ndarray) -> np.ndarray:
    """Indexed by tag, the position of each tag in ``tags``."""
    where = np.full(int(tags.max()) + 1, -1, np.int64)
    where[tags] = np.arange(len(tags))
    return where
