"""Preparing packings: bidisperse disks placed at random, overlaps relaxed away.

Disks have diameters 1 and 1.4 (radii 0.5 and 0.7), half each, unit mass (the paper).
Random positions at a given packing fraction overlap heavily; they are separated by damped
dynamics of frictionless Hookean contacts (a bounded force, so arbitrarily large overlaps are
safe) until the largest overlap is below ``max_overlap``.
"""

from __future__ import annotations

import numpy as np

from granslip.engine.laws import ContactLaw
from granslip.engine.measure import pair_overlaps
from granslip.engine.simulation import Simulation
from granslip.engine.state import Box, State

SMALL_RADIUS = 0.5
LARGE_RADIUS = 0.7


def bidisperse_radii(n: int, rng: np.random.Generator) -> np.ndarray:
    r = np.full(n, SMALL_RADIUS)
    r[: n // 2] = LARGE_RADIUS
    rng.shuffle(r)
    return r


def relax_overlaps(state: State, max_overlap: float = 0.01, max_steps: int = 200_000,
                   threads: int = 1) -> int:
    """Push overlapping disks apart with frictionless damped Hooke dynamics (kn = 1, m = 1).

    Velocities and spins are zeroed afterwards. Returns the number of steps used; raises if
    the largest overlap does not fall below ``max_overlap`` (the packing fraction is above
    what frictionless disks can fill with such overlaps).
    """
    mass, moment = state.mass.copy(), state.moment.copy()
    state.mass[:] = 1.0
    state.moment[:] = 0.5 * state.radius**2
    law = ContactLaw("hooke", kn=1.0, kt=0.0, gamman=1.0, xmu=0.0, dampflag=0)
    sim = Simulation(state, law, dt=0.1, viscous=0.5, skin=0.4, threads=threads, energy=False)
    steps = 0
    try:
        while steps < max_steps:
            sim.run(500)
            steps += 500
            c = state.pairs
            ov = pair_overlaps(state)
            both_walls = (state.wall[c.i] >= 0) & (state.wall[c.j] >= 0)
            worst = float(ov[~both_walls].max(initial=0.0))
            if worst < max_overlap:
                return steps
        raise RuntimeError(f"could not separate the disks below an overlap of {max_overlap} "
                           f"in {max_steps} steps (largest overlap {worst:.3g}); lower the "
                           "packing fraction")
    finally:
        state.v[state.wall < 0] = 0.0
        state.omega[:] = 0.0
        state.force_torque[:] = 0.0
        state.pairs.shear[:] = 0.0
        state.pairs.flags[:] = 0
        state.pairs.onsets[:] = 0
        state.mass[:] = mass
        state.moment[:] = moment


def periodic_packing(n: int, phi: float, seed: int, max_overlap: float = 0.02,
                     aspect: float = 1.0) -> State:
    """N bidisperse disks at packing fraction ``phi`` in a doubly periodic box."""
    rng = np.random.default_rng(seed)
    radius = bidisperse_radii(n, rng)
    area = np.pi * np.sum(radius**2) / phi
    lx = np.sqrt(area / aspect)
    ly = area / lx
    box = Box([0.0, 0.0], [lx, ly], (True, True))
    x = rng.uniform(0.0, 1.0, (n, 2)) * box.length
    state = State(x, radius, box)
    relax_overlaps(state, max_overlap)
    return state


# Wall groups of a walled packing.
BOTTOM, TOP, LEFT, RIGHT = 0, 1, 2, 3


class Walls:
    """Geometry of a packing between particle walls; compression is along y.

    The bottom and top walls are rows of wall particles (radius ``rw``) at heights
    ``y_bottom`` and ``y_top``; the sides are columns of wall particles at x = 0 and x = W,
    or periodic. The measuring region, used for the packing fraction and the stress volume,
    is bounded by the walls' inner surfaces: x in [rw, W - rw] (or [0, W) periodic),
    y in [y_bottom + rw, y_top - rw].
    """

    def __init__(self, width, y_bottom, y_top, rw, periodic_sides):
        self.width = float(width)
        self.y_bottom = float(y_bottom)
        self.y_top = float(y_top)
        self.rw = float(rw)
        self.periodic_sides = bool(periodic_sides)

    @property
    def height(self) -> float:
        return self.y_top - self.y_bottom

    @property
    def region(self) -> tuple[float, float, float, float]:
        x0, x1 = (0.0, self.width) if self.periodic_sides else (self.rw, self.width - self.rw)
        return x0, x1, self.y_bottom + self.rw, self.y_top - self.rw

    @property
    def area(self) -> float:
        x0, x1, y0, y1 = self.region
        return (x1 - x0) * (y1 - y0)

    def to_array(self) -> np.ndarray:
        return np.array([self.width, self.y_bottom, self.y_top, self.rw,
                         float(self.periodic_sides)])

    @classmethod
    def from_array(cls, a) -> Walls:
        return cls(a[0], a[1], a[2], a[3], bool(a[4]))

    def assign(self, a) -> None:
        """Take the geometry of `to_array`'s ``a`` in place (undoing a step)."""
        self.__dict__.update(Walls.from_array(a).__dict__)


def _row(x0, x1, y, spacing, periodic):
    if periodic:
        count = max(int(round((x1 - x0) / spacing)), 1)
        xs = x0 + (x1 - x0) * np.arange(count) / count
    else:
        count = int(np.ceil((x1 - x0) / spacing)) + 1
        xs = np.linspace(x0, x1, count)
    return np.column_stack([xs, np.full(len(xs), y)])


def scaled_box(n: int, box=(57.0, 102.0)) -> tuple[float, float]:
    """The box (width, height) of N disks: ``box`` is N = 4000's (the paper's 57 x 102), both
    sides scaled by sqrt(N / 4000) so that every N starts at one packing fraction."""
    scale = np.sqrt(n / 4000.0)
    return box[0] * scale, box[1] * scale


def walled_packing(n: int, box=(57.0, 102.0), seed: int = 1, side_walls: str = "particles",
                   wall_diameter: float = 1.0, wall_spacing: float = 0.5,
                   inertia: float = 0.5, max_overlap: float = 0.02,
                   phi_init: float = 0.75, density: float | None = None
                   ) -> tuple[State, Walls]:
    """N bidisperse disks placed at random between particle walls.

    The box is ``box`` for N = 4000 (the paper's 57 x 102) with both sides scaled by
    sqrt(N / 4000). If that box would be denser than ``phi_init`` inside the walls (random
    disks cannot be separated there), its height is extended until the packing fraction is
    ``phi_init``; the first compression steps bring it back. Wall particles have diameter
    ``wall_diameter`` and centre spacing
    ``wall_spacing * wall_diameter``; at the default 0.5 neighbouring wall disks overlap, so
    the wall surface is bumpy on the scale of a grain (bumps of about 0.07 a): rough enough
    that tangential forces, and friction, act at the walls, yet without pockets in which a
    small disk could lock.
    """
    rng = np.random.default_rng(seed)
    radius = bidisperse_radii(n, rng)
    width, height = scaled_box(n, box)
    rw = 0.5 * wall_diameter
    inner_width = width if side_walls == "periodic" else width - 2 * rw
    disk_area = float(np.pi * np.sum(radius**2))
    height = max(height, disk_area / phi_init / inner_width + 2 * rw)
    spacing = wall_spacing * wall_diameter
    periodic = side_walls == "periodic"
    walls = Walls(width, 0.0, height, rw, periodic)
    rows = [_row(0.0, width, 0.0, spacing, periodic), _row(0.0, width, height, spacing,
                                                           periodic)]
    groups = [np.full(len(rows[0]), BOTTOM), np.full(len(rows[1]), TOP)]
    if not periodic:
        # side columns reach beyond the top wall: it slides along them when it moves
        col = _row(0.0, 1.2 * height, 0.0, spacing, False)[:, ::-1]
        col[:, 0] = 0.0
        rows += [col, col + [width, 0.0]]
        groups += [np.full(len(col), LEFT), np.full(len(col), RIGHT)]
    xw = np.concatenate(rows)
    x0, x1, y0, y1 = walls.region
    pad = radius[:, None] * [0.0 if periodic else 1.0, 1.0]  # keep disks inside the walls
    lo, hi = np.array([x0, y0]) + pad, np.array([x1, y1]) - pad
    xf = lo + rng.uniform(0.0, 1.0, (n, 2)) * (hi - lo)
    nw = len(xw)
    allx = np.concatenate([xf, xw])
    allr = np.concatenate([radius, np.full(nw, rw)])
    wall = np.concatenate([np.full(n, -1), np.concatenate(groups)]).astype(np.int32)
    ptype = np.where(wall < 0, np.where(allr > 0.6, 2, 1), 3 + np.maximum(wall, 0))
    sbox = Box([0.0, -2.0 * rw], [width, 1.2 * height + 2 * rw], (periodic, False))
    mass = None if density is None else density * np.pi * allr**2
    state = State(allx, allr, sbox, wall=wall, ptype=ptype, inertia=inertia, mass=mass)
    relax_overlaps(state, max_overlap)
    return state, walls
