"""Slip clusters of a step: the contacts that slipped, joined when they share a free particle."""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from granslip.engine.measure.contacts import branch_vector
from granslip.engine.state import SLIPPED


@dataclass
class SlipClusters:
    """Avalanches of one step: slipped contacts joined when they share a free particle.

    Wall particles do not join clusters (a wall would link every slip along it). Each
    cluster has its size (slipped contacts), its particles and its radius of gyration over
    the contact points. Pairs that slipped and then left the neighbor list are not in any
    cluster.
    """

    size: np.ndarray
    particles: np.ndarray
    rg: np.ndarray
    centre: np.ndarray  # (K, 2)

    def __len__(self) -> int:
        return len(self.size)


@nb.njit(cache=True)
def _root(parent, a):
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


@nb.njit(cache=True)
def _slip_clusters(x, radius, wall, pi, pj, shift, flags, lx, ly, px, py):
    n = x.shape[0]
    parent = np.arange(n)
    sel = np.flatnonzero((flags & SLIPPED) > 0)
    m = sel.shape[0]
    for q in range(m):
        p = sel[q]
        i = pi[p]
        j = pj[p]
        if wall[i] < 0 and wall[j] < 0:
            a = _root(parent, i)
            b = _root(parent, j)
            if a != b:
                parent[max(a, b)] = min(a, b)
    # components numbered in the order of their lowest particle (scipy's labels)
    label = np.empty(n, np.int64)
    of_root = np.full(n, -1, np.int64)
    nlab = 0
    for v in range(n):
        r = _root(parent, v)
        if of_root[r] < 0:
            of_root[r] = nlab
            nlab += 1
        label[v] = of_root[r]
    lab = np.empty(m, np.int64)
    px_ = np.empty(m)
    py_ = np.empty(m)
    first_at = np.full(nlab, -1, np.int64)
    for q in range(m):
        p = sel[q]
        i = pi[p]
        j = pj[p]
        lab[q] = label[i] if wall[i] < 0 else label[j]
        bx, by = branch_vector(x, shift, i, j, p)
        w = radius[i] / (radius[i] + radius[j])
        px_[q] = x[i, 0] - bx * w
        py_[q] = x[i, 1] - by * w
        if first_at[lab[q]] < 0:
            first_at[lab[q]] = q
    index = np.full(nlab, -1, np.int64)
    k = 0
    for lb in range(nlab):
        if first_at[lb] >= 0:
            index[lb] = k
            k += 1
    size = np.zeros(k, np.int64)
    sx = np.zeros(k)
    sy = np.zeros(k)
    rx = np.empty(m)
    ry = np.empty(m)
    for q in range(m):
        c = index[lab[q]]
        f = first_at[lab[q]]
        dx = px_[q] - px_[f]
        dy = py_[q] - py_[f]
        if px:
            dx -= lx * np.rint(dx / lx)
        if py:
            dy -= ly * np.rint(dy / ly)
        rx[q] = dx
        ry[q] = dy
        size[c] += 1
        sx[c] += dx
        sy[c] += dy
    mx = sx / size
    my = sy / size
    dev = np.zeros(k)
    for q in range(m):
        c = index[lab[q]]
        ex = rx[q] - mx[c]
        ey = ry[q] - my[c]
        dev[c] += ex * ex + ey * ey
    rg = np.sqrt(dev / size)
    seen = np.zeros(n, np.bool_)
    nparts = np.zeros(k, np.int64)
    for q in range(m):
        p = sel[q]
        for a in (pi[p], pj[p]):
            if wall[a] < 0 and not seen[a]:
                seen[a] = True
                nparts[index[label[a]]] += 1
    centre = np.empty((k, 2))
    for lb in range(nlab):
        c = index[lb]
        if c >= 0:
            centre[c, 0] = mx[c] + px_[first_at[lb]]
            centre[c, 1] = my[c] + py_[first_at[lb]]
    return size, nparts, rg, centre


def slip_clusters(state) -> SlipClusters:
    """The slip clusters of the current step (see `SlipClusters`), compiled: components of
    the free particles joined by slipped contacts (union-find), numbered by their lowest
    particle index."""
    c = state.pairs
    box = state.box
    size, nparts, rg, centre = _slip_clusters(
        state.x, state.radius, state.wall, c.i, c.j, c.shift, c.flags,
        float(box.length[0]), float(box.length[1]), bool(box.periodic[0]),
        bool(box.periodic[1]))
    return SlipClusters(size, nparts, rg, centre)
