"""A `Simulation` binds a `State` to the operations that advance it.

HOOMD-blue's split: the state holds data, the simulation holds the contact law, timestep,
skin, damping and thread count, and advances the state; measurements (`granslip.engine.measure`)
read the state without changing it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time

import numba
import numpy as np

from granslip.engine import integrate, measure, neighbor
from granslip.engine.contact import (
    EMPTY_REC,
    MODE_MEASURE,
    MODE_SETUP,
    Pairs,
    Particles,
    load_springs,
    pair_constants,
    pair_forces,
)
from granslip.engine.damping import Damping, post_force
from granslip.engine.integrate import Tasks, final_integrate, initial_integrate, run_verlet
from granslip.engine.laws import ContactLaw
from granslip.engine.state import FRICTION_FORCE, State

_NO_TOL = np.zeros(6)
_NO_QUICK = np.zeros((0, 3))


def _numba_threads() -> int:
    """numba's thread count of the calling thread without the process lock that
    `numba.get_num_threads` takes at every call (≈ 30 µs in a run): the threading layer's
    own getter once the layer is started, else the public function."""
    layer = numba.np.ufunc.parallel
    get = getattr(layer, "_get_num_threads", None)
    if callable(get) and getattr(layer, "_is_initialized", False):
        return get()
    return numba.get_num_threads()


class ThreadChooser:
    """Which thread count the next run uses: the faster per timestep, lately, of one thread
    and ``threads`` (exponential averages of the measured time per timestep), with the
    other count tried again after ``probe_every`` runs, so that a core that another process
    took, or gave back, is noticed. A probe that loses doubles the wait before the next
    (up to ``max_probe_every`` runs): on a busy machine a run at the slower count can cost
    tens of runs at the faster one; a probe's time replaces its count's average, which is
    stale by then. Results are the same for every count."""

    def __init__(self, threads: int, probe_every: int = 20, max_probe_every: int = 1280,
                 weight: float = 0.3):
        self.counts = (1, threads) if threads > 1 else (1,)
        self.seconds = {}
        self.probe_every = probe_every
        self.max_probe_every = max_probe_every
        self.interval = probe_every
        self.since_probe = 0
        self.probing = None
        self.weight = weight

    def best(self) -> int:
        return min(self.counts, key=self.seconds.__getitem__)

    def choose(self) -> int:
        if len(self.counts) == 1:
            return 1
        unknown = [n for n in self.counts if n not in self.seconds]
        if unknown:
            return unknown[-1]
        self.since_probe += 1
        if self.since_probe >= self.interval:
            self.since_probe = 0
            self.probing = next(n for n in self.counts if n != self.best())
            return self.probing
        return self.best()

    def record(self, threads: int, seconds_per_step: float) -> None:
        old = self.seconds.get(threads)
        # a probe's time replaces the stale average of its count
        self.seconds[threads] = seconds_per_step if old is None or threads == self.probing \
            else (1 - self.weight) * old + self.weight * seconds_per_step
        if threads == self.probing:
            self.probing = None
            won = self.best() == threads
            self.interval = self.probe_every if won else min(2 * self.interval,
                                                             self.max_probe_every)


class ProbeTooFar(ValueError):
    """A probed move (`Simulation.probe_move`) that would need a neighbor rebuild."""


class Simulation:
    """Damped (or undamped) velocity-Verlet dynamics of a 2D frictional packing.

    Parameters
    ----------
    state : the packing; it is advanced in place.
    law : the contact law (`ContactLaw`).
    dt : timestep.
    skin : Verlet skin; the list is rebuilt when a particle moved more than ``skin / 2``.
    viscous : global viscous damping coefficient gamma_v (``fix viscous``): F -= gamma_v v.
    damping : all post-force damping (`Damping`: viscous, rotational, Cundall); ``viscous``
        is a shortcut for ``Damping(viscous=...)``.
    threads : threads of the timestep loop, at most (results are bit-identical for any
        count). With more than one, each `run` is timed and the next one uses the count
        that has been faster lately, one thread or all (`ThreadChooser`): on a machine where
        another process holds a core, more threads are slower than one. ``adaptive_threads``
        False always uses ``threads`` (benchmarks).
    energy : keep the energy bookkeeping (`State.energy`: what the dashpots, the damping and
        the sliding contacts dissipate, and the work of `displace` and `translate`); it costs
        the timestep loop about 20 % (`benchmarks/engine.py`), so plain dynamics
        (``granslip md``) go without: the loops are then compiled without it.
    wall_takes_free_mass : the effective mass of a contact with a wall particle is the free
        particle's mass (LAMMPS' rule for a ``fix freeze`` group; the default, as walls are
        immovable); False uses both masses, as LAMMPS does for a group that is only left out
        of the integrator.
    """

    def __init__(self, state: State, law: ContactLaw, dt: float, *, skin: float = 0.3,
                 viscous: float = 0.0, damping: Damping | None = None, threads: int = 1,
                 wall_takes_free_mass: bool = True, adaptive_threads: bool = True,
                 energy: bool = True):
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt: the timestep must be a positive number, got {dt}")
        if skin <= 0:
            raise ValueError(f"skin: must be positive, got {skin}")
        if damping is not None and viscous:
            raise ValueError("give the viscous coefficient inside damping, not both")
        self.state = state
        self.law = law
        self.dt = float(dt)
        self.skin = float(skin)
        self.damping = damping if damping is not None else Damping(viscous=float(viscous))
        self.threads = max(1, int(threads))
        self.chooser = ThreadChooser(self.threads)
        self.adaptive_threads = bool(adaptive_threads)
        self.wall_takes_free_mass = bool(wall_takes_free_mass)
        self.books_energy = bool(energy)
        self.force_evaluations = 0  # inside timesteps
        self.single_evaluations = 0  # outside them: setup, `displace`, read-only measurements
        self.dynamics_seconds = 0.0  # wall time inside the compiled timestep loops
        self.neighbor_builds = 0
        self._ready = False
        self._strips_of = None  # the contact list `strips` was cut for, and its cut
        self._strips = None
        self._constants_of = None  # the contact list `pair_constants` were computed for
        self._constants = None
        self._extremes_of = None
        self._extremes = None
        self._buffers = {}
        self._sync = np.zeros(2, np.int64)  # the barrier's (count, generation)
        self._threads_set = None

    # -- set-up -----------------------------------------------------------------------------
    def rebuild(self) -> None:
        neighbor.rebuild(self.state, self.skin)
        self.neighbor_builds += 1

    def setup(self) -> None:
        """Build the neighbor list and evaluate forces without advancing the history.

        This is LAMMPS' setup (``update->setupflag``): the shear history is neither
        incremented nor rotated, Coulomb truncation still applies.
        """
        self.rebuild()
        self._evaluate(MODE_SETUP, EMPTY_REC, self.state.force_torque)
        s = self.state
        post_force(self.damping.array(), s.v, s.omega, s.force_torque, s.wall,
                   self.energy_tally())  # LAMMPS' setup
        self._ready = True

    def resume(self) -> None:
        """Continue a state that already holds its neighbor list and the forces of its last
        step (a checkpoint): nothing is re-evaluated, so the run continues bit for bit."""
        s = self.state
        if len(s.pairs.row_start) != s.n + 1:
            raise ValueError("resume: the state has no neighbor list; call setup() instead")
        self._ready = True

    def energy_tally(self) -> np.ndarray:
        """The array the compiled loops book energy into: the state's, or None without the
        bookkeeping (the loops are then compiled without it)."""
        return self.state.energy if self.books_energy else None

    def use_threads(self, threads: int | None = None) -> int:
        """Set numba's thread count for the kernels (default: ``threads``) and return it.
        This also starts numba's threading layer, which compiled code loaded from the cache
        needs before its first call (the timestep loop is a parallel region, even when it
        runs on one thread). The region needs as many threads running at once as it is
        given, so never more than numba has."""
        threads = min(threads or self.threads, numba.config.NUMBA_NUM_THREADS)
        if threads != self._threads_set or _numba_threads() != threads:
            numba.set_num_threads(threads)
            self._threads_set = threads
        return threads

    @property
    def viscous(self) -> float:
        return self.damping.viscous

    @viscous.setter
    def viscous(self, value: float) -> None:
        self.damping = dataclasses.replace(self.damping, viscous=float(value))

    # -- dynamics ---------------------------------------------------------------------------
    def run(self, nsteps: int) -> None:
        """Advance ``nsteps`` timesteps (`integrate.run_verlet`: one parallel region of
        ``threads`` for all of them, left only for a neighbor rebuild)."""
        if nsteps <= 0:
            return  # no half kick without a step to close
        self._advance(int(nsteps), 0, None)
        s = self.state
        final_integrate(self.dt, self.damping.array(), s.v, s.omega, s.force_torque, s.mass,
                        s.moment, s.wall, self.energy_tally())
        s.time += nsteps * self.dt

    def run_checked(self, chunks: int, chunk: int, tol: np.ndarray) -> tuple[int, bool]:
        """Up to ``chunks`` runs of ``chunk`` timesteps, each followed by the quick
        convergence test on the forces it leaves (`measure.step_residuals` against ``tol`` =
        (free particles, <F_c>, <R>, ke, force and torque tolerances)), stopping after the
        first that passes: the numbers of as many `run` calls with the test between them,
        in one compiled loop. Returns (runs done, whether the last passed)."""
        if chunks <= 0:
            return 0, False
        done, settled = self._advance(chunks * chunk, chunk, np.asarray(tol, np.float64))
        runs = done // chunk
        s = self.state
        for _ in range(runs):  # the clock of `runs` separate calls, to the bit
            s.time += chunk * self.dt
        return runs, settled

    def _advance(self, nsteps: int, chunk: int, tol) -> tuple[int, bool]:
        if not self._ready:
            self.setup()
        s = self.state
        threads = self.use_threads(self.chooser.choose() if self.adaptive_threads else None)
        half_skin_sq = (0.5 * self.skin) ** 2
        damping = self.damping.array()
        law = self.law.kernel()
        if chunk:
            quick = self._buffer("quick", (s.n, 3))
        else:
            tol, quick = _NO_TOL, _NO_QUICK
        left = nsteps
        done = 0
        t0 = time.perf_counter()
        if initial_integrate(self.dt, s.x, s.v, s.omega, s.force_torque, s.mass,
                             s.moment, s.wall, s.x_build, self.energy_tally()) > half_skin_sq:
            self.rebuild()
        result = np.zeros(3, np.int64)
        while left > 0:
            strips, wrap_start = self.strips()
            s.force_torque[:] = 0.0
            energy = self.energy_tally()
            if energy is not None:  # the friction forces are added to, as force_torque
                energy[:, FRICTION_FORCE:FRICTION_FORCE + 3] = 0.0
            tasks = Tasks(strips, wrap_start, self._sync, np.zeros(3, np.int64),
                          self._buffer("strip_d2", (len(strips),)))
            # a rebuild may reorder the particles into new arrays: the bundles are made here
            run_verlet(threads, left, self.dt, damping, half_skin_sq, self.kernel_particles(),
                       self.kernel_pairs(), law, tasks, result, chunk, done, tol, quick, energy)
            step = int(result[0])
            self.force_evaluations += step
            s.step += step
            left -= step
            done += step
            if result[2]:
                break
            if result[1]:  # the next step has drifted; rebuild before its force evaluation
                self.rebuild()
        elapsed = time.perf_counter() - t0
        self.chooser.record(threads, elapsed / done)
        self.dynamics_seconds += elapsed
        return done, bool(result[2])

    def _buffer(self, name: str, shape: tuple) -> np.ndarray:
        """A scratch array of the compiled loops, kept between calls."""
        buf = self._buffers.get(name)
        if buf is None or buf.shape != shape:
            buf = self._buffers[name] = np.zeros(shape)
        return buf

    def strips(self) -> tuple[np.ndarray, int]:
        """The threaded kernel's decomposition of the current neighbor list: strips of whole
        rows of cells, as particle index ranges (S, 2), and where the pairs across a periodic
        y boundary begin (the last strip's first particle; -1 without). A strip's pairs
        reach only the next row of cells, so their count is even where y is periodic (the
        wrap pairs go with the last, odd, strip); a packing of fewer than 4 rows is one
        strip."""
        c = self.state.pairs
        if self._strips_of is c:
            return self._strips
        periodic = self.state.box.periodic[1]
        edges = np.asarray(c.band_start, np.int64)
        if len(edges) - 1 < 4:
            edges = np.array([0, self.state.n], np.int64)
        elif periodic and (len(edges) - 1) % 2:
            edges = np.delete(edges, -2)  # the last two rows become one strip
        strips = np.ascontiguousarray(np.column_stack([edges[:-1], edges[1:]]))
        wrap = int(strips[-1, 0]) if periodic and len(strips) > 1 else -1
        self._strips_of, self._strips = c, (strips, wrap)
        return self._strips

    def displace(self, du: np.ndarray, dtheta: np.ndarray | None = None) -> None:
        """Move every particle by ``du`` (N, 2; walls too) and turn it by ``dtheta`` (N,), as
        if the motion had been integrated: each touching contact's shear spring is loaded by
        the relative tangential displacement (`contact.load_springs`), then the forces are
        evaluated with the Coulomb cap committed (LAMMPS' setup evaluation, plus the
        post-force damping), so the truncations of the move set the slip marks and measures
        like those of a timestep. How quasistatic steps are applied without teleporting the
        particles past their springs."""
        if not self._ready:
            self.setup()
        s = self.state
        c = s.pairs
        dtheta = np.zeros(s.n) if dtheta is None else np.asarray(dtheta, dtype=np.float64)
        du = np.ascontiguousarray(du, dtype=np.float64)
        # the work of the move: the energy it stores in the springs, before the truncations
        # of the evaluation below dissipate some of it (`State.energy`)
        with self._imposed_work():
            load_springs(c.i, c.j, c.shift, c.shear, c.flags, s.x, du, dtheta, s.radius)
            s.x += du
            if self._past_half_skin():
                self.rebuild()
        self._evaluate(MODE_SETUP, EMPTY_REC, s.force_torque)
        post_force(self.damping.array(), s.v, s.omega, s.force_torque, s.wall,
                   self.energy_tally())

    def translate(self, du: np.ndarray) -> None:
        """Move every particle by ``du`` (N, 2) without touching the springs or the forces
        (LAMMPS ``fix deform ... remap x``); its work, the change of the elastic energy, is
        booked as `displace`'s."""
        with self._imposed_work():
            self.state.x += du

    @contextlib.contextmanager
    def _imposed_work(self):
        """Book the change of the springs' energy over the block as the work of an imposed
        move (`State.imposed_work`), where the bookkeeping is on."""
        if not self.books_energy:
            yield
            return
        before = measure.elastic_energy(self)
        yield
        self.state.imposed_work += measure.elastic_energy(self) - before

    def pair_constants(self) -> np.ndarray:
        """Effective mass, effective radius and contact distance of each listed pair
        (`contact.pair_constants`), computed once per neighbor list: masses and radii are
        taken as they were at the last rebuild (call `rebuild` after changing them)."""
        s = self.state
        c = s.pairs
        if self._constants_of is not c:
            self._constants = pair_constants(c.i, c.j, s.radius, s.mass, s.wall,
                                             self.wall_takes_free_mass)
            self._constants_of = c
        return self._constants

    def free_particle_extremes(self) -> tuple[float, float, float]:
        """(smallest mass, largest m R^2 / I, smallest moment of inertia) of the free
        particles: what the fastest modes depend on (`fire.adaptive_timestep`). Computed
        once per neighbor list, like `pair_constants` (extremes do not depend on the order
        a rebuild sorts the particles in)."""
        s = self.state
        if self._extremes_of is not s.pairs:
            free = s.wall < 0
            self._extremes = (float(s.mass[free].min()),
                              float(np.max(s.mass[free] * s.radius[free] ** 2 / s.moment[free])),
                              float(s.moment[free].min()))
            self._extremes_of = s.pairs
        return self._extremes

    def kernel_pairs(self) -> Pairs:
        """The pairs within the skin as the compiled kernels take them."""
        c = self.state.pairs
        return Pairs(c.row_start, c.j, c.shift, c.shear, c.flags, c.onsets, c.slip, c.work,
                     self.pair_constants())

    def kernel_particles(self) -> Particles:
        """The particles as the compiled kernels take them."""
        s = self.state
        return Particles(s.x, s.v, s.omega, s.force_torque, s.radius, s.mass, s.moment,
                         s.wall, s.x_build)

    def _evaluate(self, mode: int, rec: np.ndarray, out: np.ndarray) -> None:
        # serial: no thread count to set (setting one here, and the timestep loop's back,
        # cost ≈ 10 µs at each of a step's ≈ 7 evaluations)
        self.single_evaluations += 1
        pair_forces(self.kernel_pairs(), self.kernel_particles(), self.law.kernel(), self.dt,
                    mode, rec, out, self.energy_tally())

    def _past_half_skin(self, du: np.ndarray | None = None) -> bool:
        """Whether some particle, moved by ``du`` if given, has drifted from where the
        neighbor list was built by more than half the skin (the list may then miss a pair)."""
        return integrate.max_drift_sq(self.state.x, du, self.state.x_build) > (
            0.5 * self.skin) ** 2

    @contextlib.contextmanager
    def probe_move(self, du: np.ndarray):
        """The state moved by ``du`` (N, 2) with its shear springs loaded as `displace` would
        load them, for read-only evaluations inside (`contact_forces`), and restored on exit:
        a probe of a move, which commits nothing (no Coulomb truncation, no slip marks). A
        move that would need a neighbor rebuild (past half the skin) is refused
        (`ProbeTooFar`)."""
        if not self._ready:
            self.setup()
        s = self.state
        c = s.pairs
        du = np.ascontiguousarray(du, dtype=np.float64)
        if self._past_half_skin(du):
            raise ProbeTooFar("Simulation.probe_move: the move passes half the skin (it would "
                              "need a neighbor rebuild); probe a smaller one")
        x0, shear0 = s.x.copy(), c.shear.copy()
        load_springs(c.i, c.j, c.shift, c.shear, c.flags, s.x, du, np.zeros(s.n), s.radius)
        s.x += du
        try:
            yield self
        finally:
            s.x[:] = x0
            c.shear[:] = shear0

    def contact_forces(self) -> tuple[np.ndarray, np.ndarray]:
        """Per pair (signed normal force, tangential force vector) and per particle contact
        force/torque, evaluated read-only at the current state (no viscous term)."""
        if not self._ready:
            self.setup()
        rec = np.zeros((len(self.state.pairs), 3))
        out = np.zeros((self.state.n, 3))
        self._evaluate(MODE_MEASURE, rec, out)
        return rec, out
