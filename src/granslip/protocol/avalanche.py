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
"""

from __future__ import annotations

from dataclasses import dataclass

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


def extent(pos: np.ndarray, d: np.ndarray) -> float:
    """sqrt(sum w |r - r_c|^2 / sum w), w = |d|^4 and r_c the w-weighted centre: the radius
    of gyration of the positions ``pos`` (N, 2) weighted as the participation number weighs
    the displacements ``d`` (N,) (0 without motion)."""
    w = (d * d) ** 2
    total = float(np.sum(w))
    if total <= 0:
        return 0.0
    centre = (w @ pos) / total
    return float(np.sqrt(np.sum(w * np.sum((pos - centre) ** 2, axis=1)) / total))


@dataclass
class Avalanche:
    """An avalanche: its row of ``avalanches.csv`` and the non-affine displacement of every
    particle (N, 2), in the state's particle order (what its snapshot shows)."""

    row: dict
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
        pos = start.x[moved]
        cx, cy = pos.mean(axis=0)
        rg = float(np.sqrt(np.mean(np.sum((pos - [cx, cy]) ** 2, axis=1))))
        largest = _largest_cluster(sim, order, moved)
    field = np.empty_like(vec)
    field[order] = vec
    return Avalanche({
        "p_start": p_start, "jump_size": jump_size(meas, p_start, cfg.protocol),
        "energy_released": meas["work_imposed"] - (meas["elastic_energy"] - start.elastic),
        "energy_truncated": meas["energy_truncated"], "energy_damped": meas["energy_damped"],
        "started_sliding": meas["started_sliding"], "stopped_sliding": meas["stopped_sliding"],
        "opened": opened, "closed": closed, "grains": int(moved.sum()), "rg": rg,
        "largest_cluster": int(largest), "max_nonaffine": float(dna.max(initial=0.0)),
        "participation": participation(dna), "extent": extent(start.x, dna),
        "x": float(cx), "y": float(cy),
    }, field)


def _largest_cluster(sim, order: np.ndarray, moved_by_tag: np.ndarray) -> int:
    """Disks in the largest set of moved disks connected by touching contacts."""
    from scipy.sparse import coo_matrix  # not at import: a run's start-up
    from scipy.sparse.csgraph import connected_components

    st = sim.state
    moved = np.zeros(st.n, bool)
    moved[order[moved_by_tag]] = True
    con = measure.contacts(sim)
    both = moved[con.i] & moved[con.j]
    idx = np.flatnonzero(moved)
    if not len(idx):
        return 0
    local = -np.ones(st.n, np.int64)
    local[idx] = np.arange(len(idx))
    graph = coo_matrix((np.ones(both.sum()), (local[con.i[both]], local[con.j[both]])),
                       shape=(len(idx), len(idx)))
    _, labels = connected_components(graph, directed=False)
    return int(np.bincount(labels).max())
