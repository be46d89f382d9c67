"""numpy's pairwise summation replayed in compiled code, so that compiled measurements give
the numbers numpy would, to the bit."""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def _block_sum(a, lo, n):
    """numpy's sum of at most 128 values: 8 running sums, then the rest in order."""
    if n < 8:
        res = 0.0
        for k in range(lo, lo + n):
            res += a[k]
        return res
    r = a[lo:lo + 8].copy()
    k = 8
    while k < n - (n % 8):
        for m in range(8):
            r[m] += a[lo + k + m]
        k += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while k < n:
        res += a[lo + k]
        k += 1
    return res


@nb.njit(cache=True)
def pairwise_sum(a, lo, n):
    """``a[lo:lo + n].sum()`` in numpy's order (halves, cut at multiples of 8, down to
    blocks of 128: `_block_sum`), so that a compiled measurement gives numpy's result to the
    bit. The halving is walked with an explicit stack (numba's cache does not keep
    recursive functions)."""
    if n <= 128:
        return _block_sum(a, lo, n)
    start = np.empty(64, np.int64)
    size = np.empty(64, np.int64)
    left = np.empty(64)
    stage = np.zeros(64, np.int64)  # 0: left half not summed yet, 1: it is, in left[]
    start[0], size[0], top = lo, n, 1
    value = 0.0
    while True:
        f = top - 1
        if size[f] <= 128:
            value = _block_sum(a, start[f], size[f])
            top -= 1
            while top > 0:  # hand the value up to the frames waiting for it
                f = top - 1
                if stage[f] == 0:
                    left[f] = value
                    stage[f] = 1
                    h = size[f] // 2
                    h -= h % 8
                    start[top], size[top], stage[top] = start[f] + h, size[f] - h, 0
                    top += 1
                    break
                value = left[f] + value
                top -= 1
            if top == 0:
                return value
        else:
            h = size[f] // 2
            h -= h % 8
            start[top], size[top], stage[top] = start[f], h, 0
            top += 1
