"""A sparse LU factorization carried through low-rank changes of its matrix (Woodbury).

For J = A + U V^T with A = LU factorized once, J^-1 y = A^-1 y - Z (I + V^T Z)^-1 V^T A^-1 y
with Z = A^-1 U: a change of rank k costs one k-column triangular solve instead of a new
factorization, until the accumulated rank reaches ``max_rank``. Nothing here knows about
contacts (`system.TangentSolver` does)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


class RefactorizationDue(Exception):
    """The factorization in hand cannot carry a change (its rank is spent, the matrix is
    singular, or the solution is not finite): factorize again."""


class LowRankLU:
    """LU of the sparse ``matrix`` (m, m) with the low-rank changes added since (`add`)."""

    def __init__(self, matrix: sp.spmatrix, max_rank: int):
        m = matrix.shape[0]
        self.size, self.max_rank = m, max_rank
        # buffers of max_rank rows of which the first ``rank`` are in use: Z^T (rows
        # contiguous), V^T and the capacitance I + V^T Z
        self._zt = np.zeros((max_rank, m))
        self._vt = np.zeros((max_rank, m))
        self._cap = np.zeros((max_rank, max_rank))
        self.rank = 0
        self.lu = None
        if m:
            try:
                self.lu = spla.splu(sp.csc_matrix(matrix))
            except RuntimeError as err:  # exactly singular
                raise RefactorizationDue("singular tangent matrix") from err

    def solve_unchanged(self, rhs: np.ndarray) -> np.ndarray:
        """A^-1 rhs, the matrix as factorized (zeros for an empty system)."""
        return self.lu.solve(rhs) if self.lu is not None else np.zeros(len(rhs))

    def corrected(self, y: np.ndarray) -> np.ndarray:
        """J^-1 rhs from ``y`` = A^-1 rhs: the Woodbury correction of the changes since."""
        if not self.rank:
            return y
        r = self.rank
        return y - self._zt[:r].T @ np.linalg.solve(self._cap[:r, :r], self._vt[:r] @ y)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """J^-1 rhs."""
        return self.corrected(self.solve_unchanged(rhs))

    def add(self, u: np.ndarray, vt: np.ndarray) -> None:
        """J += ``u`` (m, k) ``vt`` (k, m); `RefactorizationDue` where the rank would pass
        ``max_rank`` (J is then unchanged)."""
        k = u.shape[1]
        if not k:
            return
        if self.rank + k > self.max_rank or self.lu is None:
            raise RefactorizationDue(f"rank {self.rank} + {k} of the changes passes "
                                     f"{self.max_rank}")
        z = self.lu.solve(u)
        r, e = self.rank, self.rank + k
        self._cap[:r, r:e] = self._vt[:r] @ z
        self._cap[r:e, :r] = vt @ self._zt[:r].T
        self._cap[r:e, r:e] = np.eye(k) + vt @ z
        self._zt[r:e] = z.T
        self._vt[r:e] = vt
        self.rank = e
