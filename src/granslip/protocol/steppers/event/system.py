"""The tangent system of the event stepper, kept through contact events: which contacts it
holds (by particle tag, across neighbor rebuilds), their statuses (sticking or sliding), the
rattlers and how they follow, and the response per unit wall load (see the package)."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import scipy.sparse as sp

from granslip.engine import measure
from granslip.engine.neighbor import pair_keys
from granslip.engine.tangent import ContactRates, assemble, contact_jacobians, contact_rates
from granslip.protocol.steppers.event.lowrank import LowRankLU, RefactorizationDue

REGULARIZATION = 1e-9  # of the mean diagonal stiffness, against exact singularity
MAX_RANK = 96  # of the Woodbury correction carried before a new factorization
SPIN_ANCHOR = 1e-6  # torsional stiffness on every spin, of the mean k_t R^2


class NoLinearPath(Exception):
    """Not even a fresh linearization gives a response: damped dynamics must take the step.
    ``kind`` says why: "singular" (the tangent stiffness has no inverse: a mechanism),
    "statuses" (no set of contact statuses is consistent with the response it gives),
    "changes" (the contacts' changes could not be carried), "moves" (too many moves)."""

    def __init__(self, message: str, kind: str):
        super().__init__(message)
        self.kind = kind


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
        coord = measure.coordination(st, con, cfg.rattler_contacts)
        self.moving = (st.wall < 0) & ~coord["rattler"]
        self.rattler = coord["rattler"]
        self.wall = wall_motion
        self.tag = st.tag.copy()
        self.mu = sim.law.xmu
        self.eps = cfg.slips.mobilized_eps
        bearing = coord["load_bearing"]
        # the contacts of rattlers: not in J; the rattlers follow their partners along them
        self.rattler_contacts = contact_rates(sim, subset(con, ~bearing))
        self.rattler_keys = pair_keys(con.tag_i[~bearing], con.tag_j[~bearing])
        self.rattler_touching = np.ones(len(self.rattler_keys), bool)
        self.lin: ContactRates = contact_rates(sim, subset(con, bearing))
        c = self.lin
        self.keys = pair_keys(st.tag[c.i], st.tag[c.j])
        self.open = np.zeros(len(c.i), bool)  # listed contacts that have opened since
        self.sigma = np.sign(c.ft)
        self.sliding = at_cap(c, self.mu, self.eps)
        self.factorizations = 0
        self._seen = None  # the last `current`: (con, act, cur)
        for _ in range(20):  # statuses consistent with the response they give
            try:
                self.factorize()
            except RefactorizationDue as err:
                raise NoLinearPath(str(err), "singular") from err
            unloading = self.unloading(c, self.rates(c, *self._motion_own()), slice(None))
            if not unloading.any():
                break
            self.sliding &= ~unloading

    # --- factorization and solves -------------------------------------------------------
    @property
    def rank(self) -> int:
        """Rank of the changes carried since the last factorization."""
        return self.lu.rank

    def factorize(self) -> None:
        """Assemble J of the contacts' statuses now and factorize it (`RefactorizationDue`
        where J is singular or its response not finite)."""
        c = self.lin
        self.sysm = assemble(c, self.sliding, self.sigma, self.mu, self.moving, self.wall)
        self.blocks = self.sysm.blocks
        jff = self.sysm.jff
        m = jff.shape[0]
        self.factorizations += 1
        if m:
            scale = float(np.abs(jff.diagonal()).mean()) or 1.0
            spins = np.zeros(m)
            spins[2::3] = SPIN_ANCHOR * float(
                np.mean(c.kt * (c.ri ** 2 + c.rj ** 2)) if len(c.i) else scale)
            jff = jff - sp.diags(REGULARIZATION * scale + spins, format="csc")
        self.lu = LowRankLU(jff, MAX_RANK)
        self._load_changed()

    def _load_changed(self) -> None:
        self.y_load = self.lu.solve_unchanged(-self.sysm.load)
        self._respond()

    def _respond(self) -> None:
        """The response to the wall load, from its solve with the LU (``y_load``)."""
        self._motion = None  # (the state's tag array, u, theta) of the last `motion`
        self.v = self.lu.corrected(self.y_load.copy())
        if not np.all(np.isfinite(self.v)):
            raise RefactorizationDue("the response is not finite")

    # --- changes of the contacts' blocks ------------------------------------------------
    def _blocks(self, ks, sliding, sigma) -> np.ndarray:
        return contact_jacobians(subset(self.lin, ks), sliding, sigma, self.mu)

    def _update(self, ks: np.ndarray, new: np.ndarray) -> None:
        """Replace the blocks of contacts ``ks`` by ``new`` (K, 6, 6): J, the wall load and
        the response change (`RefactorizationDue` where the accumulated rank would pass
        MAX_RANK)."""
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
            u_new = np.zeros((m, len(kk)))
            vt_new = np.zeros((len(kk), m))
            cols = np.arange(len(kk))
            for a in range(6):  # scatter each block coordinate a into its DOF
                on = free[kk, a]
                u_new[local[kk[on], a], cols[on]] = u_[kk[on], a, rr[on]] * s_[kk[on], rr[on]]
                vt_new[cols[on], local[kk[on], a]] = vt_[kk[on], rr[on], a]
            self.lu.add(u_new, vt_new)
        if load_changed:
            self._load_changed()
        else:
            self._respond()

    def set_status(self, ks, sliding, sigma) -> None:
        """Contacts ``ks`` (system indices) sticking or sliding in direction ``sigma``."""
        ks = np.atleast_1d(np.asarray(ks, np.int64))
        if not len(ks):
            return
        sliding = np.broadcast_to(np.asarray(sliding, bool), ks.shape).copy()
        sigma = np.broadcast_to(np.asarray(sigma, float), ks.shape).copy()
        self.sliding[ks] = sliding
        self.sigma[ks] = sigma
        self._update(ks, self._blocks(ks, sliding, sigma))

    def unloading(self, c: ContactRates, rates: dict, act) -> np.ndarray:
        """Of the contacts ``act`` (``c`` their state, ``rates`` their rates), the sliding ones
        whose slip the response reverses (back to sticking)."""
        elastic = -c.kt * (rates["xi"] - rates["psi"]) + c.ct * rates["delta"]
        return self.sliding[act] & (self.sigma[act] * elastic <= self.mu * c.dfn * rates["delta"])

    def overloading(self, c: ContactRates, rates: dict, act) -> np.ndarray:
        """Of the contacts ``act``, the sticking ones at the cap the response loads beyond it."""
        ft_rate = -c.kt * (rates["xi"] - rates["psi"]) + c.ct * rates["delta"]
        return (~self.sliding[act] & at_cap(c, self.mu, self.eps)
                & (np.sign(c.ft) * ft_rate > self.mu * c.dfn * rates["delta"]))

    def switch_contradicted(self, c: ContactRates, rates: dict, act, allowed) -> np.ndarray:
        """One round of making the statuses of the contacts ``act`` (those ``allowed`` to
        switch) consistent with the response ``rates``: the sliding ones it unloads stick,
        the sticking ones at the cap it overloads slide. Returns which switched
        (`RefactorizationDue` where a new factorization is due)."""
        back = self.unloading(c, rates, act) & allowed
        fwd = self.overloading(c, rates, act) & allowed
        self.set_status(act[back], False, self.sigma[act[back]])
        self.set_status(act[fwd], True, np.sign(c.ft[fwd]))
        return back | fwd

    def rattler_moves(self, sim, con, contact_ft) -> np.ndarray:
        """Displacements (N, 2) that take the rattlers' contacts towards zero force: the
        linear model holds them (they carry no load and their stiffness is singular), but a
        neighbor's motion loads them; a Newton step on each rattler alone, with its contacts'
        normal and tangential stiffness (for Hertz the overlap falls by 2/3 per step, so a
        contact that should open approaches zero force without overshooting)."""
        st = sim.state
        du = np.zeros((st.n, 2))
        rattler = self.rattler_now(st)
        touch = rattler[con.i] | rattler[con.j]
        if not touch.any():
            return du
        _, stiffness, sel = rattler_stiffness(contact_rates(sim, subset(con, touch)), rattler)
        du[sel] = np.linalg.solve(stiffness[sel], contact_ft[sel, :2, None])[:, :, 0]
        return du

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
        c = subset(self.rattler_contacts, self.rattler_touching)
        if not len(c.i):
            return u
        k, stiffness, sel = rattler_stiffness(c, self.rattler)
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
    def rates(c: ContactRates, u, theta) -> dict:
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
        rattler added to those it follows (`RefactorizationDue` where the rank is
        spent)."""
        st = sim.state
        if self._seen is not None and self._seen[0] is con:  # asked again of the same state
            act, cur = self._seen[1:]
            return act, cur, self.rates(cur, *self.motion(st))
        keys = pair_keys(con.tag_i, con.tag_j)
        order = np.argsort(keys)
        sorted_keys = keys[order]
        pos = np.searchsorted(sorted_keys, self.keys)
        touching = (pos < len(keys)) & (sorted_keys[np.minimum(pos, len(keys) - 1)] == self.keys)
        opened = np.flatnonzero(~touching & ~self.open)
        if len(opened):
            self.open[opened] = True
            self.sliding[opened] = False
            self._update(opened, np.zeros((len(opened), 6, 6)))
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
            new = contact_rates(sim, subset(con, closing[of_rattler]))
            new.i, new.j = where[new.i], where[new.j]
            self.rattler_contacts = _concat(self.rattler_contacts, new)
            self.rattler_keys = np.concatenate([self.rattler_keys, keys[closing[of_rattler]]])
            self.rattler_touching = np.concatenate(
                [self.rattler_touching, np.ones(int(of_rattler.sum()), bool)])
            self._motion = None
            closing = closing[~of_rattler]
        if len(closing) or len(reclosed):
            fresh = contact_rates(sim, subset(con, np.concatenate(
                [order[pos[reclosed]], closing])))
            fresh.i, fresh.j = where[fresh.i], where[fresh.j]
            nre = len(reclosed)
            for f in fields(fresh):
                getattr(self.lin, f.name)[reclosed] = getattr(fresh, f.name)[:nre]
            self.lin = _concat(self.lin, subset(fresh, slice(nre, None)))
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
            self._update(ks, self._blocks(ks, self.sliding[ks], self.sigma[ks]))
            pos = np.searchsorted(sorted_keys, self.keys)
        act = np.flatnonzero(~self.open)
        self.aligned = order[pos[act]]
        cur = contact_rates(sim, subset(con, self.aligned))
        self._seen = (con, act, cur)
        return act, cur, self.rates(cur, *self.motion(st))

    def correction(self, state, contact_ft):
        """The Newton step dq = -J^-1 F on the moving particles' net forces and torques
        (``contact_ft`` and the result in the order of ``state``)."""
        dof, m = self.sysm.dof, self.moving
        own = contact_ft[_positions(state.tag)[self.tag]]
        rhs = np.zeros(self.sysm.jff.shape[0])
        for k in range(3):
            rhs[dof[m] + k] = -own[m, k]
        u, theta = self._displacements(self.lu.solve(rhs), np.zeros_like(self.wall))
        order = self._order(state)
        return u[order], theta[order]


def subset(con, select):
    return type(con)(**{f.name: getattr(con, f.name)[select] for f in fields(con)})


def _concat(a: ContactRates, b: ContactRates) -> ContactRates:
    return ContactRates(**{f.name: np.concatenate([getattr(a, f.name), getattr(b, f.name)])
                           for f in fields(a)})


def at_cap(c: ContactRates, mu: float, eps: float) -> np.ndarray:
    """Contacts at the Coulomb limit: mobilized within ``eps`` (``slips.mobilized_eps``)."""
    return np.abs(c.ft) >= mu * c.fn * (1.0 - eps)


def rattler_stiffness(c: ContactRates, rattler: np.ndarray):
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


def largest_move(state, u: np.ndarray, theta: np.ndarray) -> float:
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
