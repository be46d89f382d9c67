r"""Avalanches of the quasistatic path: the steps where it jumps, and what rearranged.

On the quasistatic path a decompression step of a small relative size η changes the packing
by an amount of order η: the overlaps fall by η, the grains follow the affine strain up to a
non-affine part of the same order, and the contacts that slide go on sliding. An *avalanche*
is where the path cannot follow: the packing rearranges by a finite amount at an
infinitesimal strain. With the ``overlap`` and ``pressure`` step policies such a step is the
one whose measured change stays beyond the band (1 + ``step_fraction_band``) η after
``jump_refinements`` halvings of its strain (the ``jump`` column): the discontinuity does not
shrink with the step.

For each such step `avalanche_record` measures, against the state the step started from
(`StepStart`): the energy it released (the elastic energy lost beyond the work of its strain,
from the energy bookkeeping) and how it was dissipated; the contacts that changed status
(started and stopped sliding, opened and closed); the grains whose non-affine displacement (the
displacement less the affine map of the walls' gap) exceeds ``slips.avalanche_length``; their
radius of gyration and the largest cluster of them connected by contacts; the
participation number of the non-affine field, (sum |d|^2)^2 / sum |d|^4, the number of disks
it effectively moves; and its extent, the radius of gyration of the disks weighted by
|d|^4. A local rearrangement strains its surroundings elastically, with a field that decays
only as 1/r in 2D, so the disks beyond a fixed length can fill the box while the
participation number and the |d|^4-weighted extent measure the rearranging core (the far
field adds to them only logarithmically in the box size: sum |d|^4 r^2 ~ ln L, where a
|d|^2 weight would give ~ L^2).

A step can hold more than one rearrangement: at a fixed η, two distant instabilities in one
step become likelier as N grows. `nonaffine_cores` splits the step into its *cores*, the
connected sets of disks whose local non-affinity (Falk and Langer's D2min) is a good share of
the step's largest (``slips.core_threshold``). Each core is one avalanche of ``cores.csv``:
its disks are those connected to its strongest whose D2min passes the same share of its own
largest, a measure that neither a weaker core's share of the box's far field nor the
background of the step's smooth response inflates (as they would a participation number of
the field around a weak core).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from granslip.engine import measure


def jump_size(meas: dict, p_start: float, pc) -> float:
    """The step's measured change over the policy's target η: the overlap change for the
    ``overlap`` policy, the relative pressure drop for ``pressure`` (NaN for the others)."""
    if pc.decompress_step == "overlap":
        return meas["overlap_change"] / pc.step_fraction
    if pc.decompress_step == "pressure" and p_start > 0:
        return (p_start - meas["pressure"]) / p_start / pc.step_fraction
    return float("nan")


def nonaffine_vectors(x0: np.ndarray, x1: np.ndarray, free: np.ndarray,
                      gap0: tuple[float, float], gap1: tuple[float, float]) -> np.ndarray:
    """x1 - x0 - affine part of each particle (N, 2; 0 for wall particles): the affine part
    maps the walls' gap (bottom y, height) ``gap0`` onto ``gap1`` along y."""
    (b0, h0), (b1, h1) = gap0, gap1
    affine_y = b1 + (x0[:, 1] - b0) * (h1 / h0)
    d = x1 - x0
    d[:, 1] -= affine_y - x0[:, 1]
    d[~free] = 0.0
    return d


def nonaffine_displacement(x0: np.ndarray, x1: np.ndarray, free: np.ndarray,
                           gap0: tuple[float, float], gap1: tuple[float, float]) -> np.ndarray:
    """|x1 - x0 - affine part| of each particle (`nonaffine_vectors`)."""
    d = nonaffine_vectors(x0, x1, free, gap0, gap1)
    return np.hypot(d[:, 0], d[:, 1])


def participation(d: np.ndarray) -> float:
    """(sum d^2)^2 / sum d^4 of the displacements ``d``: how many disks share the motion
    (N for a uniform field, 1 for one disk; 0 without motion)."""
    d2 = d * d
    quartic = float(np.sum(d2 * d2))
    return float(np.sum(d2)) ** 2 / quartic if quartic > 0 else 0.0


def _centred(pos: np.ndarray, w: np.ndarray | None,
             width: float | None) -> tuple[np.ndarray, np.ndarray]:
    """The ``w``-weighted centre of ``pos`` (N, 2) (None: the mean) and the positions
    relative to it; with a periodic x of length ``width``, the centre is the weighted
    circular mean of x and the separations are minimum images (a cluster across the seam
    stays compact)."""
    if width is None:
        centre = pos.mean(axis=0) if w is None else (w @ pos) / float(np.sum(w))
        return centre, pos - centre
    if w is None:
        w = np.ones(len(pos))
    total = float(np.sum(w))
    angle = 2 * np.pi * pos[:, 0] / width
    cx = (np.arctan2(-(w @ np.sin(angle)), -(w @ np.cos(angle))) + np.pi) * width / (2 * np.pi)
    centre = np.array([cx, (w @ pos[:, 1]) / total])
    rel = pos - centre
    rel[:, 0] -= width * np.round(rel[:, 0] / width)
    return centre, rel


def extent(pos: np.ndarray, d: np.ndarray, width: float | None = None) -> float:
    """sqrt(sum w |r - r_c|^2 / sum w), w = |d|^4 and r_c the w-weighted centre: the radius
    of gyration of the positions ``pos`` (N, 2) weighted as the participation number weighs
    the displacements ``d`` (N,) (0 without motion); ``width``: the length of a periodic x."""
    w = (d * d) ** 2
    total = float(np.sum(w))
    if total <= 0:
        return 0.0
    _, rel = _centred(pos, w, width)
    return float(np.sqrt(np.sum(w * np.sum(rel ** 2, axis=1)) / total))


# the first shell of a disk: its neighbours closer than this, surface to surface (in
# diameters), its contacts and near contacts
NEIGHBOUR_GAP = 0.25


def neighbour_pairs(pos: np.ndarray, radius: np.ndarray,
                    width: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The index pairs (M, 2), i < j, of the disks whose surfaces are closer than
    `NEIGHBOUR_GAP`, and their separations r_j - r_i (M, 2; minimum images along a periodic
    x of length ``width``; y is never periodic here)."""
    from scipy.spatial import cKDTree  # not at import: a run's start-up

    if len(pos) < 2:
        return np.zeros((0, 2), np.int64), np.zeros((0, 2))
    p = np.array(pos, float)
    p[:, 1] -= p[:, 1].min()
    reach = 2 * float(radius.max()) + NEIGHBOUR_GAP
    box = None
    if width is not None:
        p[:, 0] = np.mod(p[:, 0], width)
        box = [width, 2 * float(p[:, 1].max()) + 2 * reach]  # no wrap in y
    pairs = cKDTree(p, boxsize=box).query_pairs(reach, output_type="ndarray").astype(np.int64)
    sep = p[pairs[:, 1]] - p[pairs[:, 0]]
    if width is not None:
        sep[:, 0] -= width * np.round(sep[:, 0] / width)
    gap = np.hypot(sep[:, 0], sep[:, 1]) - radius[pairs[:, 0]] - radius[pairs[:, 1]]
    keep = gap < NEIGHBOUR_GAP
    return pairs[keep], sep[keep]


@nb.njit(cache=True)
def _d2min(n, pairs, sep, disp):
    # the pair (i, j) adds the same outer products to i and to j: (-du) (-r) = du r
    x = np.zeros((n, 2, 2))
    y = np.zeros((n, 2, 2))
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        for a in range(2):
            du = disp[j, a] - disp[i, a]
            for b in range(2):
                x[i, a, b] += du * sep[k, b]
                x[j, a, b] += du * sep[k, b]
                y[i, a, b] += sep[k, a] * sep[k, b]
                y[j, a, b] += sep[k, a] * sep[k, b]
    jac = np.zeros((n, 2, 2))
    ok = np.zeros(n, np.bool_)
    for i in range(n):
        det = y[i, 0, 0] * y[i, 1, 1] - y[i, 0, 1] * y[i, 1, 0]
        if det > 1e-12:  # fewer than two independent neighbours: a rattler, D2min = 0
            ok[i] = True
            for a in range(2):
                jac[i, a, 0] = (x[i, a, 0] * y[i, 1, 1] - x[i, a, 1] * y[i, 1, 0]) / det
                jac[i, a, 1] = (x[i, a, 1] * y[i, 0, 0] - x[i, a, 0] * y[i, 0, 1]) / det
    out = np.zeros(n)
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        for m in (i, j):
            if ok[m]:
                for a in range(2):
                    e = disp[j, a] - disp[i, a] - jac[m, a, 0] * sep[k, 0] \
                        - jac[m, a, 1] * sep[k, 1]
                    out[m] += e * e
    return out


def d2min(disp: np.ndarray, pairs: np.ndarray, sep: np.ndarray) -> np.ndarray:
    """Falk and Langer's D2min of each disk (Phys. Rev. E 57, 7192 (1998)): the residual
    sum_j |u_j - u_i - J r_ij|^2 of the best local affine map J of the displacements
    ``disp`` (N, 2) over its first shell (`neighbour_pairs`). It vanishes for any affine
    field and, around a local rearrangement, decays much faster than the displacement's
    1/r elastic far field, so it marks the rearranging cores (0 for a disk with fewer than
    two independent neighbours)."""
    return _d2min(len(disp), np.ascontiguousarray(pairs, np.int64),
                  np.ascontiguousarray(sep, float), np.ascontiguousarray(disp, float))


def _hot_components(n: int, i: np.ndarray, j: np.ndarray, hot: np.ndarray) -> np.ndarray:
    """Each of ``n`` disks' label of its connected set among the ``hot`` ones, linked by the
    pairs (i, j) with both ends hot (a disk not hot is a set of its own)."""
    from scipy.sparse import coo_matrix  # not at import: a run's start-up
    from scipy.sparse.csgraph import connected_components

    both = hot[i] & hot[j]
    graph = coo_matrix((np.ones(int(both.sum())), (i[both], j[both])), shape=(n, n))
    return connected_components(graph, directed=False)[1]


@dataclass
class Cores:
    """The rearranging cores of a step (`nonaffine_cores`), the one of the largest D2min
    first: per core its disks, their radius of gyration and centre, its largest D2min and
    the largest non-affine displacement among its disks; ``core`` gives each disk's core
    (-1 where there is none)."""

    disks: np.ndarray
    rg: np.ndarray
    centre: np.ndarray
    d2min: np.ndarray
    peak: np.ndarray
    core: np.ndarray

    def __len__(self) -> int:
        return len(self.disks)

    def columns(self, p_start: float, jump_size: float) -> dict:
        """The cores' columns of ``cores.csv`` but the step's keys (seed, cycle, step,
        pressure), for a step that started at ``p_start`` and jumped by ``jump_size``."""
        n = len(self)
        return {"core": np.arange(n), "disks": self.disks, "rg": self.rg, "d2min": self.d2min,
                "max_nonaffine": self.peak, "x": self.centre[:, 0], "y": self.centre[:, 1],
                "p_start": np.full(n, p_start), "jump_size": np.full(n, jump_size)}


def nonaffine_cores(pos: np.ndarray, radius: np.ndarray, disp: np.ndarray, threshold: float,
                    min_disks: int, width: float | None = None,
                    free: np.ndarray | None = None) -> Cores:
    """The cores of the non-affine displacements ``disp`` (N, 2) of the disks at ``pos``
    (radii ``radius``; ``width``: the length of a periodic x; ``free``: the disks that may
    belong to a core, the others, wall particles, only their neighbours' first shells, as
    the displacement a disk slides past). A core is found as a set of
    at least ``min_disks`` disks connected through their first shells whose `d2min` is at
    least ``threshold`` times the step's largest; it holds the connected disks whose D2min
    is at least ``threshold`` times its own largest, so that a weak core is measured as a
    strong one is (the strongest first: a weaker one whose disks reach a stronger core is
    one rearrangement with it, not a core of its own)."""
    n = len(pos)
    pairs, sep = neighbour_pairs(pos, radius, width)
    q = d2min(disp, pairs, sep)
    if free is not None:
        q[~free] = 0.0
    core = -np.ones(n, np.int64)

    def clusters(level):
        hot = q >= level
        return hot, _hot_components(n, pairs[:, 0], pairs[:, 1], hot)

    top = float(q.max(initial=0.0))
    found = []
    if top > 0:
        hot, label = clusters(threshold * top)
        sizes = np.bincount(label[hot], minlength=n)
        for c in np.flatnonzero(sizes >= min_disks):
            members = np.flatnonzero(hot & (label == c))
            found.append(members[np.argmax(q[members])])  # the core's strongest disk
    found.sort(key=lambda i: -q[i])
    d = np.hypot(disp[:, 0], disp[:, 1])
    rows = []
    for seed in found:
        if core[seed] >= 0:
            continue  # inside a stronger core
        hot, label = clusters(threshold * q[seed])
        mine = hot & (label == label[seed])
        if np.any(core[mine] >= 0):
            continue  # it reaches a stronger core: one rearrangement with it
        core[mine] = len(rows)
        centre, rel = _centred(pos[mine], None, width)
        rows.append((int(mine.sum()), float(np.sqrt(np.mean(np.sum(rel ** 2, axis=1)))),
                     centre, float(q[seed]), float(d[mine].max())))
    return Cores(np.array([r[0] for r in rows], np.int64), np.array([r[1] for r in rows]),
                 np.array([r[2] for r in rows]).reshape(-1, 2), np.array([r[3] for r in rows]),
                 np.array([r[4] for r in rows]), core)


@dataclass
class Avalanche:
    """An avalanche: its row of ``avalanches.csv``, its cores' rows of ``cores.csv`` (as
    columns) and the non-affine displacement of every particle (N, 2), in the state's
    particle order (what its snapshot shows)."""

    row: dict
    cores: dict
    nonaffine: np.ndarray


def avalanche_record(sim, walls, start, end, cfg, p_start: float) -> Avalanche:
    """The avalanche of the step just settled (see the module docstring), from its
    start (`measurements.StepStart`, taken with the walls), its end
    (`measurements.StepEnd`, of the current state) and the pressure it started from."""
    meas = end.measurements
    st = sim.state
    order = np.argsort(st.tag, kind="stable")
    if start.tags is None or not np.array_equal(st.tag[order], start.tags):
        raise ValueError("avalanche_record: the step's start holds no positions of these "
                         "particles (take it with start_step(sim, cfg, walls))")
    width = float(st.box.length[0]) if st.box.periodic[0] else None
    x1 = st.unwrapped()[order]
    free = st.wall[order] < 0
    gap1 = (walls.y_bottom, walls.height)
    vec = nonaffine_vectors(start.x, x1, free, start.gap, gap1)
    dna = np.hypot(vec[:, 0], vec[:, 1])
    moved = dna > cfg.slips.avalanche_length
    keys = end.packing.keys
    opened = int(np.count_nonzero(~np.isin(start.contact_keys, keys)))
    closed = int(np.count_nonzero(~np.isin(keys, start.contact_keys)))
    rg, cx, cy, largest = 0.0, np.nan, np.nan, 0
    if moved.any():
        (cx, cy), rel = _centred(start.x[moved], None, width)
        rg = float(np.sqrt(np.mean(np.sum(rel ** 2, axis=1))))
        largest = _largest_cluster(sim, order, moved)
    sc = cfg.slips
    # at the step's end, what its snapshot shows: the snapshot alone gives the same cores
    cores = nonaffine_cores(x1, st.radius[order], vec, sc.core_threshold, sc.core_disks,
                            width, free)
    field = np.empty_like(vec)
    field[order] = vec
    jump = jump_size(meas, p_start, cfg.protocol)
    return Avalanche({
        "p_start": p_start, "jump_size": jump,
        "energy_released": meas["work_imposed"] - (meas["elastic_energy"] - start.elastic),
        "energy_truncated": meas["energy_truncated"], "energy_damped": meas["energy_damped"],
        "started_sliding": meas["started_sliding"], "stopped_sliding": meas["stopped_sliding"],
        "opened": opened, "closed": closed, "grains": int(moved.sum()), "rg": rg,
        "largest_cluster": int(largest), "max_nonaffine": float(dna.max(initial=0.0)),
        "participation": participation(dna), "extent": extent(start.x, dna, width),
        "cores": len(cores), "x": float(cx), "y": float(cy),
    }, cores.columns(p_start, jump), field)


def _largest_cluster(sim, order: np.ndarray, moved_by_tag: np.ndarray) -> int:
    """Disks in the largest set of moved disks connected by touching contacts."""
    st = sim.state
    moved = np.zeros(st.n, bool)
    moved[order[moved_by_tag]] = True
    if not moved.any():
        return 0
    con = measure.contacts(sim)
    return int(np.bincount(_hot_components(st.n, con.i, con.j, moved)[moved]).max())
