"""Post-force damping of free particles, as LAMMPS' damping fixes (`Damping`): the law once
(`damped`), its inverse beside it (`undamped`, what a measurement of the contact forces needs
from the forces a timestep leaves), and the step that applies it (`post_force`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from granslip.engine.state import DAMPING_FORCE

# layout of the damping array the compiled loops take
VISCOUS, VISCOUS_ROTATION, CUNDALL_LINEAR, CUNDALL_ANGULAR = 0, 1, 2, 3


@dataclass(frozen=True)
class Damping:
    """Post-force damping of free particles, each term as the LAMMPS fix of the same effect:

    * ``viscous`` gamma_v: ``F -= gamma_v v`` (``fix viscous``);
    * ``viscous_rotation`` gamma_r: ``tau -= gamma_r omega`` (``fix viscous/sphere``): without
      it nothing but friction removes spin, and spinning rattlers keep rubbing their
      neighbours;
    * ``cundall_linear``, ``cundall_angular`` gamma_l, gamma_a: Cundall's local non-viscous
      damping, per component ``F_k *= 1 - gamma_l sign(F_k v_k)`` and
      ``tau *= 1 - gamma_a sign(tau omega)`` with sign(0) = +1 (``fix damping/cundall``,
      YADE's ``NewtonIntegrator(damping=...)``): it removes a fixed fraction of the force's
      work whatever the velocity, so it does not slow the slow modes more than the fast ones.
    """

    viscous: float = 0.0
    viscous_rotation: float = 0.0
    cundall_linear: float = 0.0
    cundall_angular: float = 0.0

    def __post_init__(self) -> None:
        for name in ("viscous", "viscous_rotation"):
            val = getattr(self, name)
            if not (math.isfinite(val) and val >= 0):
                raise ValueError(f"{name}: the damping coefficient must be a finite number "
                                 f">= 0, got {val}")
        for name in ("cundall_linear", "cundall_angular"):
            val = getattr(self, name)
            if not (0.0 <= val < 1.0):
                raise ValueError(f"{name}: Cundall's damping is a fraction in [0, 1), got "
                                 f"{val}")

    @property
    def active(self) -> bool:
        return any(self.array())

    def array(self) -> np.ndarray:
        return np.array([self.viscous, self.viscous_rotation, self.cundall_linear,
                         self.cundall_angular])

NO_DAMPING = np.zeros(4)


@nb.njit(cache=True, inline="always")
def _cundall_factor(f, w, gamma):
    return 1.0 - gamma if f * w >= 0.0 else 1.0 + gamma


@nb.njit(cache=True, inline="always")
def damped(fx, fy, t, vx, vy, w, damping):
    """The post-force damping of one free particle (`Damping`), in LAMMPS' order: the force
    and torque ``fx, fy, t`` at velocity ``vx, vy`` and spin ``w`` after ``fix viscous``,
    ``fix viscous/sphere`` and ``fix damping/cundall``."""
    gl = damping[CUNDALL_LINEAR]
    ga = damping[CUNDALL_ANGULAR]
    fx = fx - damping[VISCOUS] * vx
    fy = fy - damping[VISCOUS] * vy
    t = t - damping[VISCOUS_ROTATION] * w
    if gl > 0.0:
        fx *= _cundall_factor(fx, vx, gl)
        fy *= _cundall_factor(fy, vy, gl)
    if ga > 0.0:
        t *= _cundall_factor(t, w, ga)
    return fx, fy, t


@nb.njit(cache=True, inline="always")
def undamped(fx, fy, t, vx, vy, w, damping):
    """`damped` inverted: the contact force and torque from the damped ones (a Cundall factor
    1 -+ gamma keeps the sign of F v, so the sign is read off the damped force)."""
    gl = damping[CUNDALL_LINEAR]
    ga = damping[CUNDALL_ANGULAR]
    if gl > 0.0:
        fx /= (1.0 - gl) if fx * vx >= 0.0 else (1.0 + gl)
        fy /= (1.0 - gl) if fy * vy >= 0.0 else (1.0 + gl)
    if ga > 0.0:
        t /= (1.0 - ga) if t * w >= 0.0 else (1.0 + ga)
    return (fx + damping[VISCOUS] * vx, fy + damping[VISCOUS] * vy,
            t + damping[VISCOUS_ROTATION] * w)


@nb.njit(cache=True, inline="always")
def keep_damping_force(energy, i, fx, fy, t, f0, f1, f2):
    """The post-force damping's force and torque on particle i: the damped ``fx, fy, t``
    less the contact's ``f0, f1, f2``."""
    energy[i, DAMPING_FORCE] = fx - f0
    energy[i, DAMPING_FORCE + 1] = fy - f1
    energy[i, DAMPING_FORCE + 2] = t - f2


@nb.njit(cache=True)
def post_force(damping, v, omega, ft, wall, energy):
    """Step 4 on the forces and torques in ``ft`` (see `Damping`)."""
    if damping[VISCOUS] == 0.0 and damping[VISCOUS_ROTATION] == 0.0 and \
            damping[CUNDALL_LINEAR] == 0.0 and damping[CUNDALL_ANGULAR] == 0.0:
        if energy is not None:
            energy[:, DAMPING_FORCE:DAMPING_FORCE + 3] = 0.0
        return
    for i in range(v.shape[0]):
        if wall[i] < 0:
            f0, f1, f2 = ft[i, 0], ft[i, 1], ft[i, 2]
            ft[i, 0], ft[i, 1], ft[i, 2] = damped(f0, f1, f2, v[i, 0], v[i, 1], omega[i],
                                                  damping)
            if energy is not None:
                keep_damping_force(energy, i, ft[i, 0], ft[i, 1], ft[i, 2], f0, f1, f2)
