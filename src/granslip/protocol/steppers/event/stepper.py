"""`EventStepper`: a decompression step along the linear response, event by event, with Newton
corrections, and damped dynamics where the linear path cannot be followed (see the package)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from granslip.engine import measure
from granslip.engine.tangent import ContactRates
from granslip.protocol.avalanche import nonaffine_displacement
from granslip.protocol.packing import BOTTOM, TOP, Walls
from granslip.protocol.relaxation import (
    Relaxer,
    RelaxResult,
    Tolerances,
    diagnose,
    make_relaxer,
    relax,
)
from granslip.protocol.steppers.base import StepOutcome, step_tolerances, strain_perturbation
from granslip.protocol.steppers.event.events import next_event
from granslip.protocol.steppers.event.lowrank import RefactorizationDue
from granslip.protocol.steppers.event.stability import instability, tangent_modes
from granslip.protocol.steppers.event.system import (
    NoLinearPath,
    TangentSolver,
    at_cap,
    largest_move,
)
from granslip.protocol.steppers.relax import RelaxStepper

PAST = 1e-6  # move this fraction past a predicted event (and at least this fraction of the
# step), so that it has happened
NEWTON = 4  # corrector iterations before a fresh linearization (then a damped
# relaxation) takes over
NEWTON_MOVE = 0.02  # of the skin: a larger correction is not a correction
BACKTRACKS = 3  # halvings of a Newton step that raises the force residual
CONSISTENCY = 5  # re-solves of a Newton step whose statuses it contradicts
FLOPPY = 50.0  # a disk moving this much faster than the wall: a near-mechanism
MAX_MOVES = 400  # linear moves in one step; beyond, damped dynamics take the rest of it (a
# contact that opens and closes at zero force without end, a spin that keeps the moves tiny)


@dataclass
class Prediction:
    """The motion per unit load (displacements (N, 2), turns (N,)) and the load to the next
    contact event along it, and the event (`events.next_event`)."""

    u: np.ndarray
    theta: np.ndarray
    load: float
    event: tuple | None

    def __iter__(self):
        return iter((self.u, self.theta, self.load, self.event))


@dataclass
class Correction:
    """How the Newton corrector ended: whether the residual reached the tolerance, and the
    last evaluation (touching contacts, per-particle contact force and torque)."""

    converged: bool
    contacts: object
    contact_ft: np.ndarray


class EventStepper:
    """See the module docstring. ``advance`` has the signature of `RelaxStepper.advance`."""

    def __init__(self, sim, walls: Walls, cfg, relaxer: Relaxer | None = None):
        self.sim, self.walls, self.cfg = sim, walls, cfg
        self.relaxer = relaxer or make_relaxer(sim, cfg)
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

    def _new_solver(self, con) -> TangentSolver:
        """A fresh linearization at the state now (`NoLinearPath` for a mechanism)."""
        self.solver = None
        solver = TangentSolver(self.sim, self.cfg, self.wall_motion(), con)
        self.factorizations += solver.factorizations
        self.solver = solver
        return solver

    def _current(self, con):
        """`TangentSolver.current` of the solver in hand, or of a new one where that is due
        (`NoLinearPath` for a mechanism)."""
        for _ in range(2):
            if self.solver is None:
                self._new_solver(con)
            try:
                return self.solver.current(self.sim, con)
            except RefactorizationDue:
                self.solver = None
        raise NoLinearPath("a fresh linearization could not take the contacts' changes",
                           "changes")

    def prediction(self, con) -> Prediction:
        """From the state now (its touching contacts ``con``): the motion per unit load and
        the next event along it, with statuses consistent with the response
        (`NoLinearPath` for a mechanism)."""
        for _ in range(2):
            now = self._current(con)
            try:
                rates = self._consistent(*now)
            except RefactorizationDue:
                self.solver = None
                continue
            u, theta = self.solver.motion(self.sim.state)
            return Prediction(u, theta, *next_event(self.sim, self.solver,
                                                    self.cfg.slips.mobilized_eps, *now[:2],
                                                    rates, u))
        raise NoLinearPath("no statuses consistent with the response", "statuses")

    def for_step(self, measured: bool, history) -> EventStepper | RelaxStepper:
        """The stepper of a leg's next decompression step after its ``history``
        (`step_policies.LegHistory`): this one, or its relax stepper on a conditioning leg
        (``measured`` false) where ``protocol.event_conditioning`` is false, and below
        P = ``protocol.event_down_to`` * Pmax."""
        pc = self.cfg.protocol
        if ((measured or pc.event_conditioning)
                and history.p_last >= pc.event_down_to * history.p_turn):
            return self
        self.solver = None  # the relax stepper moves the packing on: this linearization is stale
        return self.relax_stepper

    def advance(self, strain: float, unjamming, max_time=None,
                tolerances: Tolerances | None = None) -> StepOutcome:
        """`RelaxStepper.advance`'s contract: settled to ``tolerances`` where given."""
        if strain > 0:  # compression: the relax stepper's business
            self.solver = None
            return self.relax_stepper.advance(strain, unjamming, max_time, tolerances)
        # one BLAS thread: a threaded BLAS splits its sums by the thread count, so a step's
        # numbers would depend on the machine's cores (its matrices gain nothing from threads)
        with threadpool_limits(1, user_api="blas"):
            return self._decompress(strain, unjamming, tolerances)

    def _decompress(self, strain: float, unjamming,
                    tolerances: Tolerances | None = None) -> StepOutcome:
        sim, cfg, walls = self.sim, self.cfg, self.walls
        st = sim.state
        st.v[:] = 0.0
        st.omega[:] = 0.0
        # settled to the relax stepper's tolerances for the same step
        perturbation = (strain_perturbation(sim, walls, strain, cfg)
                        if cfg.relax.tolerance == "step" else 0.0)
        tol = tolerances or step_tolerances(cfg.relax, perturbation)
        target = -strain * walls.height  # the gap's increase over the step
        done = 0.0
        events = timesteps = moves = corrections = 0
        fallback = ""  # the first departure from the linear path, classified
        solves0 = self.factorizations
        con, contact_ft = measure.contacts_and_forces(sim)
        res = None  # the last relaxation, while it is the last thing that settled the step
        while done < target * (1.0 - 1e-12):
            moves += 1
            try:
                if moves > MAX_MOVES:
                    raise NoLinearPath(f"more than {MAX_MOVES} linear moves in one step",
                                       "moves")
                u, theta, lam_event, event = self.prediction(con)
                speed = largest_move(st, u, theta)  # of a disk's centre or rim
                linear = speed <= FLOPPY
                why = "floppy"
            except NoLinearPath as err:
                linear, why = False, err.kind
            if not linear:
                fallback = fallback or self.classify(why, con)
                # a mechanism or a near one (a disk nearly free to turn or move), or moves
                # without end: the linear path is no guide, damped dynamics take the rest,
                # settled as deep as the whole step would be (`relax.refinement_tolerance`)
                out = self.relax_stepper.advance(-(target - done) / walls.height, unjamming,
                                                 None, tol if cfg.relax.holds_planned else None)
                return StepOutcome(out.relax, strain, out.perturbation, out.tolerances,
                                   timesteps + out.timesteps, events + 1,
                                   self.factorizations - solves0, fallback, corrections)
            lam = min(target - done, max(lam_event * (1.0 + PAST), PAST * target),
                      0.25 * sim.skin / speed if speed > 0 else math.inf)
            sim.displace(u * lam, theta * lam)
            self._move_walls(lam)
            done += lam
            if lam >= lam_event and event is not None:
                events += 1
                if event[0] == "coulomb":
                    try:
                        self.solver.set_status(event[1], True, event[2])
                    except RefactorizationDue:
                        self.solver = None
                # an opening or closing is taken up by the next `TangentSolver.current`
            corrected = self.correct(tol)
            con, contact_ft = corrected.contacts, corrected.contact_ft
            if not corrected.converged:
                failed = st.copy()
                res = relax(sim, walls, cfg, unjamming, self.relaxer, tolerances=tol)
                timesteps += res.steps
                if self._rearranged(failed, res):
                    fallback = fallback or self._classified_at(failed, con)
                else:
                    corrections += 1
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
            res = self._static(tol, con, fres, tres)
        return StepOutcome(res, strain, perturbation, tol, timesteps, events,
                           self.factorizations - solves0, fallback, corrections)

    def classify(self, why: str, con) -> str:
        """Why the linear path was left (``why``: a `NoLinearPath` kind, "floppy" or
        "corrector") as "instability:KIND" (`stability.instability` of a fresh
        linearization here, or no consistent statuses) or "numerical:WHY"."""
        if why == "statuses":
            return "instability:statuses"
        try:
            solver = TangentSolver(self.sim, self.cfg, self.wall_motion(), con)
        except NoLinearPath:
            return "instability:vanishing"  # not even a fresh J has an inverse
        kind = instability(*tangent_modes(solver))
        return f"instability:{kind}" if kind else f"numerical:{why}"

    def _rearranged(self, failed, res: RelaxResult) -> bool:
        """Whether the damped dynamics that took over from a failed corrector at the state
        ``failed`` left the linear path: they unjammed, missed their budget, or moved a
        free disk beyond ``slips.avalanche_length`` (the walls stand still meanwhile).
        Dynamics that settle within it only did the corrector's work."""
        if res.unjammed or not res.converged:
            return True
        st = self.sim.state
        a, b = np.argsort(failed.tag), np.argsort(st.tag)
        gap = (self.walls.y_bottom, self.walls.height)
        moved = nonaffine_displacement(failed.unwrapped()[a], st.unwrapped()[b],
                                       st.wall[b] < 0, gap, gap)
        return bool(moved.max(initial=0.0) > self.cfg.slips.avalanche_length)

    def _classified_at(self, failed, con) -> str:
        """`classify` of a corrector's failure at the state ``failed`` it left (contacts
        ``con``), the state now kept."""
        st = self.sim.state
        now = st.copy()
        st.assign(failed)
        try:
            return self.classify("corrector", con)
        finally:
            st.assign(now)

    def _consistent(self, act, c: ContactRates, rates: dict) -> dict | None:
        """Make the statuses consistent with the response they give (sliding contacts it
        unloads stick again; sticking ones at the cap that it loads further slide), each
        contact switched at most once: where both statuses contradict the response (a
        neutral contact of a non-symmetric frictional system) the last one stays, and the
        kernel's cap decides on the move. Returns the rates of the response
        (`RefactorizationDue` where a new factorization is due)."""
        s = self.solver
        switched = np.zeros(len(act), bool)
        for _ in range(20):
            now = s.switch_contradicted(c, rates, act, ~switched)
            if not now.any():
                return rates
            switched |= now
            rates = s.rates(c, *s.motion(self.sim.state))
        raise RefactorizationDue("statuses still inconsistent after 20 switches")

    def _kernel_statuses(self, con, flipped: set, both_ways: bool) -> None:
        """Take the statuses the kernel's Coulomb cap gave the last move, so that Newton
        iterates on the branch of the piecewise-linear response the packing is on: a
        sticking contact the cap truncated slides (in the direction of F_t), and with
        ``both_ways`` (a fresh linearization) a sliding one that fell below the cap (beyond
        ``mobilized_eps``) sticks, each contact (its key in ``flipped``) at most once per
        corrector. Newton's own small corrections release contacts that the load then
        brings back to the cap; taking those releases every time would cycle (at low
        pressure a fifth of the contacts are such neutral ones), so a linearization in use
        takes slides only, and the next prediction's consistency check the releases
        (`RefactorizationDue` where a new factorization is due)."""
        s = self.solver
        act, c, _ = s.current(self.sim, con)
        free = ~np.isin(s.keys[act], list(flipped)) if flipped else np.ones(len(act), bool)
        slide = free & con.truncated[s.aligned] & ~s.sliding[act]
        stick = np.zeros(len(act), bool)
        if both_ways:
            stick = free & s.sliding[act] & ~at_cap(c, s.mu, self.cfg.slips.mobilized_eps)
        flipped.update(s.keys[act[slide | stick]].tolist())
        s.set_status(act[slide], True, np.sign(c.ft[slide]))
        s.set_status(act[stick], False, s.sigma[act[stick]])

    def correct(self, tol: Tolerances) -> Correction:
        """Newton iterations on the residual forces of the moving particles (each applied
        with `Simulation.displace`), rattlers pushed towards zero force alongside
        (`TangentSolver.rattler_moves`), on the statuses of `_kernel_statuses`. First with the
        factorization in hand (its stiffness may be some events old: the iteration then
        converges linearly, not quadratically); where that does not converge, once more
        from a fresh linearization. A step that raises the residual (Newton on a
        piecewise-linear response can: a stale stiffness, a contact crossing the cap) is
        halved up to `BACKTRACKS` times; where it still does not lower it, the stale
        factorization gives way to a fresh one from the best state so far, and a fresh one
        to damped relaxation from there (so that it starts near the path).

        Every iteration applies the corrections summed so far as one move from the state
        the corrector started from (the path's): the Coulomb cap, the shear history and the
        slip marks see the whole correction once, never an iterate on the way (an iterate
        that overshoots would mark contacts the path does not slide)."""
        sim = self.sim
        start = sim.state.copy()
        moved = np.zeros((int(start.tag.max()) + 1, 3))  # the summed correction, by tag
        fresh = retried = self.solver is None
        it = 0
        flipped: set = set()
        con, contact_ft = measure.contacts_and_forces(sim)
        last, tres = measure.residuals(sim.state, contact_ft, con)
        while True:
            if last <= tol.force and tres <= tol.torque:
                return Correction(True, con, contact_ft)
            du = None
            if self.solver is not None:
                try:
                    self._kernel_statuses(con, flipped, fresh)
                except RefactorizationDue:
                    self.solver = None
            if it < NEWTON and self.solver is not None:
                try:
                    du, dth = self._consistent_correction(con, contact_ft, flipped)
                except RefactorizationDue:
                    du, dth = self._refactorized_correction(contact_ft)
            if du is not None:
                if largest_move(sim.state, du, dth) > NEWTON_MOVE * sim.skin:
                    du = None  # a near-floppy mode amplifies the residual
                else:
                    du += self.solver.rattler_moves(sim, con, contact_ft)
            if du is not None:
                step = np.zeros_like(moved)
                tags = sim.state.tag
                step[tags, :2] = du
                step[tags, 2] = dth
                trial = self._line_search(start, moved, step, last)
                if trial is not None:
                    moved, (con, contact_ft, last, tres) = trial
                    it += 1
                    continue
                # back to the best state so far, evaluated again: re-applied as a move
                # (`Simulation.displace`), it is not bit for bit the state first evaluated
                self._apply(start, moved)
                con, contact_ft = measure.contacts_and_forces(sim)
            if retried:
                # the linear model does not describe the packing here: damped dynamics do
                return Correction(False, con, contact_ft)
            try:
                self._new_solver(con)
            except NoLinearPath:
                return Correction(False, con, contact_ft)
            it, retried, fresh = 0, True, True
            flipped.clear()

    def _consistent_correction(self, con, contact_ft, flipped: set):
        """The Newton step with statuses consistent with it: a sliding contact the step
        unloads sticks, a sticking one at the cap it loads beyond the cap slides, and the
        step is solved again (each contact switched at most once per corrector, its key in
        ``flipped``: neutral contacts would cycle)."""
        s, st = self.solver, self.sim.state
        du, dth = s.correction(st, contact_ft)
        act, c, _ = s.current(self.sim, con)
        for _ in range(CONSISTENCY):
            free = (~np.isin(s.keys[act], list(flipped)) if flipped
                    else np.ones(len(act), bool))
            now = s.switch_contradicted(c, s.rates(c, du, dth), act, free)
            if not now.any():
                break
            flipped.update(s.keys[act[now]].tolist())
            du, dth = s.correction(st, contact_ft)
        return du, dth

    def _refactorized_correction(self, contact_ft):
        """The Newton step on statuses whose switches passed the factorization's low-rank
        budget, from J factorized anew on them ((None, None) where that fails: no solver).
        Dropping the linearization instead would take the kernel's statuses again, which
        the step contradicts again, until the corrector gives up (most of its numerical
        fallbacks before)."""
        try:
            self.solver.factorize()
            self.factorizations += 1
            return self.solver.correction(self.sim.state, contact_ft)
        except RefactorizationDue:
            self.solver = None
            return None, None

    def _apply(self, start, moved: np.ndarray) -> None:
        """The state ``start`` moved by ``moved`` (by tag: displacement, turn) in one move."""
        sim = self.sim
        sim.state.assign(start)
        tags = sim.state.tag
        sim.displace(moved[tags, :2], moved[tags, 2])

    def _line_search(self, start, moved, step, residual: float):
        """``moved + a step`` for a = 1, 1/2, ... (`BACKTRACKS` halvings): the first that
        lowers the force residual below ``residual``, as (moved, (contacts, contact_ft,
        force and torque residuals)) in the state it leaves; None if none does."""
        a = 1.0
        for _ in range(BACKTRACKS + 1):
            trial = moved + a * step
            self._apply(start, trial)
            con, contact_ft = measure.contacts_and_forces(self.sim)
            fres, tres = measure.residuals(self.sim.state, contact_ft, con)
            if fres < residual:
                return trial, (con, contact_ft, fres, tres)
            a *= 0.5
        return None

    def _static(self, tol, con, fres, tres) -> RelaxResult:
        """The result of a step that needed no relaxation: static within tolerance."""
        unit = measure.mean_contact_force(con) or 1.0
        return RelaxResult(0, True, False, 0.0, fres, tres,
                           diagnose(self.sim, self.cfg, unit, tol))

    def _move_walls(self, lam: float) -> None:
        top, bottom = self._wall_shares()
        self.walls.y_top += top * lam
        self.walls.y_bottom += bottom * lam
