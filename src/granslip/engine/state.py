"""The explicit dynamical state of a 2D packing of disks.

Everything a run needs to continue bit-for-bit lives here, as flat numpy arrays (so a GPU
backend can hold the same arrays later): positions, velocities, spins, the forces and torques
of the last evaluation, and the per-contact shear history with its slip flags. Nothing is
hidden inside the integrator or the neighbor list (jax-md's rule).

Particle kinds: ``wall[i] == -1`` marks a free particle; ``wall[i] == k >= 0`` a particle of
wall group ``k``. A wall particle moves only with its prescribed velocity ``v[i]``, feels no
dynamics, never interacts with other wall particles, and the force its contacts exert on it is
recorded (the wall's reaction force).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba as nb
import numpy as np

from granslip.engine.sums import pairwise_sum

# Per-contact flag bits.
TOUCHING = np.uint8(1)  # the disks overlap at the last force evaluation
TRUNCATED = np.uint8(2)  # Coulomb-truncated (|F_t| capped at mu F_n) at the last evaluation
SLIPPED = np.uint8(4)  # truncated at least once since the last `State.reset_slip_marks()`
MOBILIZED0 = np.uint8(8)  # mobilized in the equilibrium the current step started from
TOUCHED = np.uint8(16)  # touching at some evaluation since the last reset
SLIPPED_BEFORE = np.uint8(32)  # slipped in the step before the current one

DISK_INERTIA = 0.5  # I = m r^2 / 2, a disk (LAMMPS `fix nve/sphere disc`)
SPHERE_INERTIA = 0.4  # I = 2/5 m r^2, LAMMPS' default even in 2D

# Columns of `State.energy`, per particle: the energy dissipated since the last reset by
# the contact dashpots, by the post-force damping and by sliding (Coulomb-truncated)
# contacts of the particle; then the force and torque (fx, fy, tau) of the last evaluation's
# post-force damping and of its truncated contacts, whose work the kicks that apply them
# book (`granslip.engine.integrate`).
DASHPOTS, DAMPING, TRUNCATIONS = 0, 1, 2
DAMPING_FORCE, FRICTION_FORCE = 3, 6
ENERGY_COLUMNS = 9


@dataclass
class Box:
    """Axis-aligned simulation box; each direction periodic or not.

    In a non-periodic direction the bounds only set the reference volume; particles may move
    anywhere (walls confine them).
    """

    lo: np.ndarray
    hi: np.ndarray
    periodic: tuple[bool, bool] = (True, True)

    def __post_init__(self) -> None:
        self.lo = np.asarray(self.lo, dtype=np.float64).copy()
        self.hi = np.asarray(self.hi, dtype=np.float64).copy()
        self.periodic = (bool(self.periodic[0]), bool(self.periodic[1]))
        if np.any(self.hi <= self.lo):
            raise ValueError(f"box: hi {self.hi} must exceed lo {self.lo} in both directions")

    @property
    def length(self) -> np.ndarray:
        return self.hi - self.lo

    @property
    def area(self) -> float:
        return float(np.prod(self.length))


@dataclass
class PairList:
    """Neighbor pairs (i < j) and their per-contact state.

    ``shift[p]`` is the periodic image offset: the branch vector is
    ``x[i] - (x[j] + shift[p])``. ``shear[p]`` is the elastic tangential displacement of i
    relative to j (LAMMPS' ``shear`` history), zero for a pair that is not touching.
    ``onsets[p]`` counts stick-to-slip transitions since the last reset; ``slip[p]`` is the
    plastic tangential slip since then (the length by which Coulomb truncations moved the
    shear spring, summed over timesteps) and ``work[p]`` the energy friction dissipated
    (mu |F_n| times that length). ``row_start`` is the CSR index of the pairs by ``i``.
    """

    i: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    j: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    shift: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    shear: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    flags: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint8))
    onsets: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    row_start: np.ndarray = field(default_factory=lambda: np.zeros(1, np.int64))
    slip: np.ndarray = field(default_factory=lambda: np.zeros(0))
    work: np.ndarray = field(default_factory=lambda: np.zeros(0))
    # where each row of cells begins in particle order (particles are sorted by cell at a
    # build): what the threaded kernel cuts into strips
    band_start: np.ndarray = field(default_factory=lambda: np.zeros(1, np.int64))

    def __len__(self) -> int:
        return len(self.i)


class State:
    """Particles, box and contact history of one packing.

    Parameters are per-particle arrays. ``mass`` defaults to 1 (the paper's unit mass);
    ``moment`` defaults to ``inertia * mass * radius**2`` with ``inertia`` 1/2 (disks).
    """

    ARRAYS = ("x", "v", "omega", "force_torque", "radius", "mass", "moment", "wall", "tag",
              "ptype", "image", "x_build", "energy")

    def __init__(self, x, radius, box: Box, *, v=None, omega=None, mass=None, moment=None,
                 inertia: float = DISK_INERTIA, wall=None, tag=None, ptype=None):
        x = np.ascontiguousarray(x, dtype=np.float64)
        n = len(x)
        if x.shape != (n, 2):
            raise ValueError(f"positions must have shape (N, 2), got {x.shape}")
        self.box = box
        self.x = x.copy()
        self.radius = _per_particle(radius, n, "radius")
        if np.any(self.radius <= 0):
            raise ValueError("radius: every radius must be positive")
        self.v = np.zeros((n, 2)) if v is None else np.array(v, dtype=np.float64).reshape(n, 2)
        self.omega = np.zeros(n) if omega is None else _per_particle(omega, n, "omega")
        self.mass = np.ones(n) if mass is None else _per_particle(mass, n, "mass")
        if np.any(self.mass <= 0):
            raise ValueError("mass: every mass must be positive")
        self.moment = (inertia * self.mass * self.radius**2 if moment is None
                       else _per_particle(moment, n, "moment"))
        self.wall = (np.full(n, -1, np.int32) if wall is None
                     else np.asarray(wall, dtype=np.int32).copy())
        self.tag = np.arange(1, n + 1, dtype=np.int64) if tag is None else np.asarray(
            tag, dtype=np.int64).copy()
        self.ptype = np.ones(n, np.int32) if ptype is None else np.asarray(
            ptype, dtype=np.int32).copy()
        self.force_torque = np.zeros((n, 3))  # fx, fy, torque_z of the last evaluation
        self.image = np.zeros((n, 2), np.int32)
        self.x_build = self.x.copy()
        # the energy bookkeeping (`DASHPOTS` ... columns), and the work of the imposed moves
        # (`Simulation.displace`, `Simulation.translate`) since the last reset
        self.energy = np.zeros((n, ENERGY_COLUMNS))
        self.imposed_work = 0.0
        self.pairs = PairList()
        self.step = 0
        self.time = 0.0
        # marks of pairs that touched and then left the neighbor list since the last reset
        # (`LostPairs`), and the onsets of every pair that left
        self.lost = LostPairs()
        self.lost_onsets = 0

    # -- views ------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return len(self.x)

    @property
    def force(self) -> np.ndarray:
        return self.force_torque[:, :2]

    @property
    def torque(self) -> np.ndarray:
        return self.force_torque[:, 2]

    @property
    def free(self) -> np.ndarray:
        return self.wall < 0

    def unwrapped(self) -> np.ndarray:
        return self.x + self.image * self.box.length

    # -- slip bookkeeping ---------------------------------------------------------------------
    def reset_slip_marks(self, mobilized_pairs: np.ndarray | None = None) -> None:
        """Start a new slip count and energy tally (at the start of a quasistatic step).
        ``mobilized_pairs``
        (indices into the pair list) are the contacts mobilized in the equilibrium the step
        starts from: a slip of one of them is not a new slip (`slip_counts`)."""
        c = self.pairs
        _reset_marks(c.flags, c.onsets, c.slip, c.work, self.energy,
                     _NO_PAIRS if mobilized_pairs is None else np.asarray(mobilized_pairs,
                                                                          np.int64))
        self.imposed_work = 0.0
        self.lost = LostPairs()
        self.lost_onsets = 0

    def slip_counts(self, moved_length: float = 0.0) -> dict:
        """The slips since the last reset, by every measure (see `granslip.config.Slips`):
        ``contacts`` (distinct contacts truncated at least once), ``onsets`` (stick-to-slip
        transitions), ``new`` (slipped contacts that were not mobilized when the step
        started), ``moved`` (contacts whose plastic slip exceeds ``moved_length``),
        ``slip_distance`` (total plastic slip) and ``friction_work`` (energy dissipated by
        friction); ``repeated``, the slipped contacts that had slipped in the previous step too
        (a contact that slides on from step to step is repeated in every one); and
        ``touched``, the distinct contacts that touched at some time (those that could slip).
        Pairs that left the neighbor list are included."""
        c, lost = self.pairs, self.lost
        touched, contacts, repeated, onsets, new, moved, slip, work = _slip_tallies(
            c.flags, c.onsets, c.slip, c.work, lost.slipped, lost.slip, lost.work,
            lost.mobilized, lost.before, float(moved_length))
        return {"touched": int(touched), "contacts": int(contacts), "repeated": int(repeated),
                "onsets": int(onsets) + self.lost_onsets, "new": int(new), "moved": int(moved),
                "slip_distance": float(slip), "friction_work": float(work)}

    # -- (de)serialisation for exact checkpoints ----------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        out = {name: getattr(self, name) for name in self.ARRAYS}
        c = self.pairs
        out.update(c_i=c.i, c_j=c.j, c_shift=c.shift, c_shear=c.shear, c_flags=c.flags,
                   c_onsets=c.onsets, c_row_start=c.row_start, c_slip=c.slip, c_work=c.work,
                   c_band_start=c.band_start,
                   box_lo=self.box.lo, box_hi=self.box.hi,
                   box_periodic=np.array(self.box.periodic),
                   lost_keys=self.lost.keys, lost_slipped=self.lost.slipped,
                   lost_slip=self.lost.slip, lost_work=self.lost.work,
                   lost_mobilized=self.lost.mobilized, lost_before=self.lost.before,
                   counters=np.array([self.step, self.lost_onsets], dtype=np.int64),
                   time=np.array([self.time]), imposed_work=np.array([self.imposed_work]))
        return out

    @classmethod
    def from_arrays(cls, a) -> State:
        box = Box(a["box_lo"], a["box_hi"], tuple(bool(p) for p in a["box_periodic"]))
        s = cls.__new__(cls)
        s.box = box
        for name in cls.ARRAYS:
            if name == "energy" and name not in a:  # a checkpoint of granslip <= 0.2
                s.energy = np.zeros((len(a["x"]), ENERGY_COLUMNS))
                continue
            setattr(s, name, np.array(a[name]))
        s.imposed_work = float(a["imposed_work"][0]) if "imposed_work" in a else 0.0
        npair = len(a["c_i"])
        s.pairs = PairList(np.array(a["c_i"]), np.array(a["c_j"]),
                           np.array(a["c_shift"]), np.array(a["c_shear"]),
                           np.array(a["c_flags"]), np.array(a["c_onsets"]),
                           np.array(a["c_row_start"]),
                           np.array(a.get("c_slip", np.zeros(npair))),
                           np.array(a.get("c_work", np.zeros(npair))),
                           np.array(a.get("c_band_start",
                                          np.array([0, len(a["x"])], np.int64))))
        s.step, s.lost_onsets = (int(c) for c in a["counters"])
        if "lost_keys" in a:
            s.lost = LostPairs(np.array(a["lost_keys"]), np.array(a["lost_slipped"]),
                               np.array(a["lost_slip"]), np.array(a["lost_work"]),
                               np.array(a["lost_mobilized"]), np.array(a["lost_before"]))
        else:  # a granslip 0.1 checkpoint: slipped pairs that left, no slip measures yet
            keys = np.array(a["lost_slipped_keys"])
            s.lost = LostPairs(keys, np.ones(len(keys), bool), np.zeros(len(keys)),
                               np.zeros(len(keys)), np.zeros(len(keys), bool),
                               np.zeros(len(keys), bool))
        s.time = float(a["time"][0])
        return s

    def copy(self) -> State:
        return State.from_arrays({k: np.copy(v) for k, v in self.to_arrays().items()})

    def assign(self, other: State) -> None:
        """Become a copy of ``other`` in place (objects holding this state keep holding it):
        how a step that has to be redone is undone."""
        twin = other.copy()
        self.__dict__.update(twin.__dict__)


_NO_PAIRS = np.zeros(0, np.int64)
_CLEAR_MARKS = np.uint8(~(SLIPPED | MOBILIZED0 | TOUCHED | SLIPPED_BEFORE) & 0xFF)


@nb.njit(cache=True)
def _reset_marks(flags, onsets, slip, work, energy, mobilized):
    """`State.reset_slip_marks` in one pass: a slip mark becomes SLIPPED_BEFORE, the other
    marks are cleared, touching pairs are marked TOUCHED and ``mobilized`` MOBILIZED0; the
    step's tallies are zeroed (the energy's forces of the last evaluation stay)."""
    for p in range(flags.shape[0]):
        f = flags[p]
        g = f & _CLEAR_MARKS
        if f & SLIPPED:
            g |= SLIPPED_BEFORE
        if g & TOUCHING:
            g |= TOUCHED
        flags[p] = g
        onsets[p] = 0
        slip[p] = 0.0
        work[p] = 0.0
    for k in range(mobilized.shape[0]):
        flags[mobilized[k]] |= MOBILIZED0
    for i in range(energy.shape[0]):
        for k in range(DAMPING_FORCE):
            energy[i, k] = 0.0


@nb.njit(cache=True)
def _slip_tallies(flags, onsets, slip, work, lost_slipped, lost_slip, lost_work,
                  lost_mobilized, lost_before, moved_length):
    """`State.slip_counts`' tallies over the listed and the lost pairs in one pass; the sums
    of slip and work in numpy's order (`pairwise_sum`), as ``c.slip.sum() +
    lost.slip.sum()``."""
    touched = lost_slipped.shape[0]
    contacts = repeated = new = moved = 0
    total_onsets = 0
    for p in range(flags.shape[0]):
        f = flags[p]
        if f & TOUCHED:
            touched += 1
        if f & SLIPPED:
            contacts += 1
            if f & SLIPPED_BEFORE:
                repeated += 1
            if not f & MOBILIZED0:
                new += 1
        if slip[p] > moved_length:
            moved += 1
        total_onsets += onsets[p]
    for k in range(lost_slipped.shape[0]):
        if lost_slipped[k]:
            contacts += 1
            if lost_before[k]:
                repeated += 1
            if not lost_mobilized[k]:
                new += 1
        if lost_slip[k] > moved_length:
            moved += 1
    slip_total = (pairwise_sum(slip, 0, slip.shape[0])
                  + pairwise_sum(lost_slip, 0, lost_slip.shape[0]))
    work_total = (pairwise_sum(work, 0, work.shape[0])
                  + pairwise_sum(lost_work, 0, lost_work.shape[0]))
    return touched, contacts, repeated, total_onsets, new, moved, slip_total, work_total


@dataclass
class LostPairs:
    """Pairs that touched since the last reset and then left the neighbor list: their keys
    (`neighbor.pair_keys` of their tags), whether they slipped, their plastic slip and
    friction work, whether they were mobilized when the step started and whether they had
    slipped in the step before. A pair that comes back takes its marks back."""

    keys: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    slipped: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    slip: np.ndarray = field(default_factory=lambda: np.zeros(0))
    work: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mobilized: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    before: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))

    def __len__(self) -> int:
        return len(self.keys)


def _per_particle(value, n: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected {n} values, got shape {arr.shape}")
    return arr.copy()
