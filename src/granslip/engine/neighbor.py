"""Cell list + Verlet list with a skin, and exact transfer of the contact history.

A rebuild (when any particle has moved more than half the skin since the last one):

1. wrap positions into periodic directions (image counters keep the unwrapped trajectory);
2. sort particles by cell, so that neighbors sit close in memory (the force loop then streams
   through nearly contiguous data);
3. list every pair (i < j) with ``|r_ij| < R_i + R_j + skin`` from a 3x3 cell stencil;
4. carry each old pair's shear history, slip flags and onset count to the new list. A contact
   that persists keeps its history to the bit (with the sign flipped if the sorting reversed
   i and j); a pair that left the list had stopped touching, so only its slip marks survive,
   in the state's ``lost_*`` counters.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from granslip.engine.state import (
    MOBILIZED0,
    SLIPPED,
    SLIPPED_BEFORE,
    TOUCHED,
    TOUCHING,
    LostPairs,
    PairList,
    State,
)


class NeighborError(RuntimeError):
    pass


@nb.njit(cache=True)
def _cell_index(x, lo, cell, ncx, ncy):
    n = x.shape[0]
    out = np.empty(n, np.int64)
    for i in range(n):
        cx = int(np.floor((x[i, 0] - lo[0]) / cell[0]))
        cy = int(np.floor((x[i, 1] - lo[1]) / cell[1]))
        cx = min(max(cx, 0), ncx - 1)
        cy = min(max(cy, 0), ncy - 1)
        out[i] = cy * ncx + cx
    return out


@nb.njit(cache=True, inline="always")
def _neighbor_cell(c, nc, periodic, length):
    """Cell index along one axis with its periodic image shift; -1 outside a wall."""
    if c < 0:
        return (c + nc, -length) if periodic else (-1, 0.0)
    if c >= nc:
        return (c - nc, length) if periodic else (-1, 0.0)
    return c, 0.0


@nb.njit(cache=True)
def _list_pairs(x, radius, wall, cellid, ncx, ncy, px, py, lx, ly, skin, fill,
                row_start, pi, pj, shift):
    """Two-pass pair search over a 3x3 stencil; particles must be sorted by cell.

    With ``fill`` False it only counts pairs per particle into ``row_start``.
    """
    n = x.shape[0]
    ncell = ncx * ncy
    cstart = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        cstart[cellid[i] + 1] += 1
    for c in range(ncell):
        cstart[c + 1] += cstart[c]
    for i in range(n):
        cnt = 0
        k = row_start[i]
        c = cellid[i]
        cx = c % ncx
        cy = c // ncx
        for dy in range(-1, 2):
            ny, sy = _neighbor_cell(cy + dy, ncy, py, ly)
            if ny < 0:
                continue
            for dx in range(-1, 2):
                nx, sx = _neighbor_cell(cx + dx, ncx, px, lx)
                if nx < 0:
                    continue
                nc = ny * ncx + nx
                for j in range(cstart[nc], cstart[nc + 1]):
                    if j <= i or (wall[i] >= 0 and wall[j] >= 0):
                        continue
                    ddx = x[i, 0] - (x[j, 0] + sx)
                    ddy = x[i, 1] - (x[j, 1] + sy)
                    rc = radius[i] + radius[j] + skin
                    if ddx * ddx + ddy * ddy < rc * rc:
                        if fill:
                            pi[k] = i
                            pj[k] = j
                            shift[k, 0] = sx
                            shift[k, 1] = sy
                            k += 1
                        else:
                            cnt += 1
        if not fill:
            row_start[i + 1] = cnt
    if not fill:
        for i in range(n):
            row_start[i + 1] += row_start[i]


@nb.njit(cache=True)
def _transfer_history(oi, oj, oshear, oflags, oonsets, oslip, owork, inv, row_start, nj, nshear,
                      nflags, nonsets, nslip, nwork):
    """Copy per-pair state from the old list to the new one; returns what was dropped."""
    lost_onsets = 0
    lost_touching = 0
    dropped = np.zeros(oi.shape[0], np.bool_)
    for p in range(oi.shape[0]):
        if oflags[p] == 0 and oonsets[p] == 0:
            continue
        a = inv[oi[p]]
        b = inv[oj[p]]
        sign = 1.0
        if a > b:
            a, b = b, a
            sign = -1.0
        found = -1
        for k in range(row_start[a], row_start[a + 1]):
            if nj[k] == b:
                found = k
                break
        if found >= 0:
            nshear[found, 0] = sign * oshear[p, 0]
            nshear[found, 1] = sign * oshear[p, 1]
            nflags[found] = oflags[p]
            nonsets[found] = oonsets[p]
            nslip[found] = oslip[p]
            nwork[found] = owork[p]
        else:
            if oflags[p] & TOUCHING:
                lost_touching += 1
            if oflags[p] & TOUCHED:
                dropped[p] = True
            lost_onsets += oonsets[p]
    return dropped, lost_onsets, lost_touching


def rebuild(state: State, skin: float) -> None:
    """Rebuild the neighbor list of ``state`` in place (see module docstring)."""
    box = state.box
    length = box.length
    # 1. wrap periodic directions
    for d in range(2):
        if box.periodic[d]:
            shift = np.floor((state.x[:, d] - box.lo[d]) / length[d]).astype(np.int32)
            if np.any(shift):
                state.x[:, d] -= shift * length[d]
                state.image[:, d] += shift
    if not np.all(np.isfinite(state.x)):
        raise NeighborError("non-finite particle positions: the run has blown up "
                            "(reduce the timestep or check the contact parameters)")
    # 2. cell grid: cells at least one cutoff wide
    cutoff = 2.0 * float(state.radius.max()) + skin
    lo = np.where(box.periodic, box.lo, state.x.min(axis=0) - 1e-9)
    hi = np.where(box.periodic, box.hi, state.x.max(axis=0) + 1e-9)
    span = hi - lo
    ncell = np.maximum(np.floor(span / cutoff).astype(np.int64), 1)
    for d in range(2):
        if box.periodic[d] and ncell[d] < 3:
            raise NeighborError(
                f"periodic box length {length[d]:.4g} along {'xy'[d]} is shorter than 3 "
                f"neighbor cutoffs ({3 * cutoff:.4g}); use a larger box or a smaller skin")
    cell = span / ncell
    ncx, ncy = int(ncell[0]), int(ncell[1])
    cellid = _cell_index(state.x, lo, cell, ncx, ncy)
    n = state.n
    old_tag = state.tag
    order = np.argsort(cellid, kind="stable")
    inv = np.empty(n, np.int64)
    inv[order] = np.arange(n)
    if np.any(order != np.arange(n)):
        _permute(state, order)
        cellid = cellid[order]
    # 3. list pairs
    row_start = np.zeros(n + 1, np.int64)
    dummy_i = np.zeros(0, np.int32)
    dummy_s = np.zeros((0, 2))
    px, py = box.periodic
    args = (state.x, state.radius, state.wall, cellid, ncx, ncy, px, py,
            float(length[0]), float(length[1]), float(skin))
    _list_pairs(*args, False, row_start, dummy_i, dummy_i, dummy_s)
    npairs = int(row_start[-1])
    pi = np.empty(npairs, np.int32)
    pj = np.empty(npairs, np.int32)
    pshift = np.empty((npairs, 2))
    _list_pairs(*args, True, row_start, pi, pj, pshift)
    # 4. carry the history over
    old = state.pairs
    band_start = np.searchsorted(cellid, np.arange(ncy + 1) * ncx).astype(np.int64)
    new = PairList(pi, pj, pshift, np.zeros((npairs, 2)), np.zeros(npairs, np.uint8),
                   np.zeros(npairs, np.int32), row_start, np.zeros(npairs), np.zeros(npairs),
                   band_start)
    dropped, lost_onsets, lost_touching = _transfer_history(
        old.i, old.j, old.shear, old.flags, old.onsets, old.slip, old.work, inv, row_start,
        pj, new.shear, new.flags, new.onsets, new.slip, new.work)
    if lost_touching:
        raise NeighborError(f"{lost_touching} touching contacts vanished from the neighbor "
                            "list: particles moved more than the skin between checks")
    state.lost_onsets += int(lost_onsets)
    # A pair that touched, left the list and comes back is still the same contact for the
    # slip counts of this step: remember it by its particle tags, with its marks.
    lost = state.lost
    if dropped.any():
        lost = LostPairs(
            np.concatenate([lost.keys, pair_keys(old_tag[old.i[dropped]],
                                                 old_tag[old.j[dropped]])]),
            np.concatenate([lost.slipped, (old.flags[dropped] & SLIPPED) > 0]),
            np.concatenate([lost.slip, old.slip[dropped]]),
            np.concatenate([lost.work, old.work[dropped]]),
            np.concatenate([lost.mobilized, (old.flags[dropped] & MOBILIZED0) > 0]),
            np.concatenate([lost.before, (old.flags[dropped] & SLIPPED_BEFORE) > 0]))
    if len(lost):
        keys = pair_keys(state.tag[pi], state.tag[pj])
        back = np.flatnonzero(np.isin(keys, lost.keys))
        if len(back):
            where = {int(k): n for n, k in enumerate(lost.keys)}
            src = np.array([where[int(k)] for k in keys[back]])
            new.flags[back] |= (TOUCHED | np.where(lost.slipped[src], SLIPPED, 0)
                                | np.where(lost.mobilized[src], MOBILIZED0, 0)
                                | np.where(lost.before[src], SLIPPED_BEFORE, 0)).astype(np.uint8)
            new.slip[back] += lost.slip[src]
            new.work[back] += lost.work[src]
            keep = np.ones(len(lost), bool)
            keep[src] = False
            lost = LostPairs(lost.keys[keep], lost.slipped[keep], lost.slip[keep],
                             lost.work[keep], lost.mobilized[keep], lost.before[keep])
    state.lost = lost
    state.pairs = new
    state.x_build[:] = state.x


def pair_keys(tag_i: np.ndarray, tag_j: np.ndarray) -> np.ndarray:
    """An order-independent int64 key of a particle pair from its tags."""
    lo = np.minimum(tag_i, tag_j).astype(np.int64)
    hi = np.maximum(tag_i, tag_j).astype(np.int64)
    return (lo << 32) | hi


def _permute(state: State, order: np.ndarray) -> None:
    for name in State.ARRAYS:  # every per-particle array
        setattr(state, name, np.ascontiguousarray(getattr(state, name)[order]))
