"""Is the tangent response stable? The modes of the tangent stiffness nearest zero, by which
the event stepper tells a physical instability of the quasistatic path from a numerical
fallback when it hands a step to damped dynamics.

K = -J is the stiffness of the moving particles (translations, and the spins a sticking
contact holds: a spin held by nothing is no mode of the path). Frictional contacts make it
non-symmetric. The path loses stability where a mode of K is *unstable* (an eigenvalue with a
negative real part: the packing buckles), *vanishing* (a zero eigenvalue: a mechanism), or
where a pair is complex (*flutter*: the non-symmetric tangent's oscillatory instability of
M d2u/dt2 = -K u)."""

from __future__ import annotations

import numpy as np
import scipy.sparse.linalg as spla

EIGEN_TOL = 1e-6  # of the mean diagonal stiffness: below it, a mode is zero
FLUTTER = 1e-3  # |Im| / |lambda| above which a pair is complex
DENSE = 300  # systems up to this size are solved densely


def tangent_modes(solver, k: int = 6) -> tuple[np.ndarray, float]:
    """The ``k`` eigenvalues of K nearest zero for the tangent system of ``solver`` (a
    `system.TangentSolver` at its linearization, statuses as factorized) and the mean
    diagonal stiffness, the scale they compare with."""
    jff = solver.sysm.jff.tocsr()
    m = jff.shape[0]
    held = np.zeros(len(solver.moving), bool)
    stick = ~solver.sliding & ~solver.open
    held[solver.lin.i[stick]] = True
    held[solver.lin.j[stick]] = True
    keep = np.ones(m, bool)
    spins = solver.sysm.dof[solver.moving] + 2
    keep[spins[~held[solver.moving]]] = False
    stiffness = -jff[keep][:, keep]
    n = stiffness.shape[0]
    if n == 0:
        return np.zeros(0), 1.0
    scale = float(np.abs(stiffness.diagonal()).mean()) or 1.0
    if n <= DENSE:
        vals = np.linalg.eigvals(stiffness.toarray())
        return vals[np.argsort(np.abs(vals))[:k]], scale
    vals = spla.eigs(stiffness.tocsc(), k=min(k, n - 2), sigma=-EIGEN_TOL * scale,
                     which="LM", return_eigenvectors=False, tol=1e-10)
    return vals[np.argsort(np.abs(vals))], scale


def instability(vals: np.ndarray, scale: float) -> str:
    """The kind of instability the modes ``vals`` show: "unstable", "vanishing", "flutter",
    or "" (stable: nothing physical stops the linear path)."""
    tol = EIGEN_TOL * scale
    if np.any(vals.real < -tol):
        return "unstable"
    if np.any(np.abs(vals) < tol):
        return "vanishing"
    if np.any((np.abs(vals.imag) > tol) & (np.abs(vals.imag) > FLUTTER * np.abs(vals))):
        return "flutter"
    return ""
