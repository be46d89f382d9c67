r"""Contact laws of LAMMPS ``pair gran/hooke/history`` and ``pair gran/hertz/history`` in 2D.

For a pair i, j with branch vector :math:`\mathbf r_{ij} = \mathbf x_i - \mathbf x_j`,
:math:`r = |\mathbf r_{ij}|`, overlap :math:`\Delta = R_i + R_j - r > 0`, relative velocity
:math:`\mathbf v_{ij} = \mathbf v_i - \mathbf v_j` and effective mass
:math:`m_{\rm eff} = m_i m_j/(m_i+m_j)` (the other particle's mass if one is a wall particle,
LAMMPS' frozen-particle rule), one evaluation does (paper symbols; LAMMPS names in brackets):

* normal part: :math:`v_{nn} = \mathbf v_{ij}\cdot\mathbf r_{ij}` [``vnnr``], and the scalar

  .. math:: c = \big(k_n \Delta / r - m_{\rm eff}\gamma_n v_{nn}/r^2\big)\, p
     \quad [\texttt{ccel}],

  with :math:`p = 1` (Hooke) or :math:`p = \sqrt{\Delta R_{ij}}`, :math:`R_{ij} = R_iR_j/(R_i+R_j)`
  (Hertz, ``polyhertz``), so :math:`\mathbf F^{(n)}_{ij} = c\,\mathbf r_{ij}`, i.e.
  :math:`F_n = k_n\Delta p - m_{\rm eff}\gamma_n p\, v_n`: the paper's
  :math:`k_n = k_n'\sqrt{\Delta R_{ij}}`, :math:`\gamma_n = \gamma_n'\sqrt{\Delta R_{ij}}` with
  LAMMPS' factor :math:`m_{\rm eff}` in the damping. With ``limit_damping`` a negative
  (attractive) :math:`c` is set to 0.
* tangential relative velocity at the contact, including rotation,
  :math:`\mathbf v_t = \mathbf v_{ij} - (\mathbf v_{ij}\cdot\hat{\mathbf n})\hat{\mathbf n}
  - \tfrac{R_i\omega_i + R_j\omega_j}{r}\,\hat{\mathbf z}\times\mathbf r_{ij}` [``vtr``];
* shear history :math:`\mathbf t_{ij}` [``shear``]: incremented by :math:`\mathbf v_t\,dt`,
  then rotated into the current tangent plane by removing its component along
  :math:`\mathbf r_{ij}` (LAMMPS projects without restoring the length);
* tangential force
  :math:`\mathbf F^{(t)} = -p\,(k_t\mathbf t_{ij} + m_{\rm eff}\gamma_t\mathbf v_t)` [``fs``];
* Coulomb truncation: if :math:`|\mathbf F^{(t)}| > \mu |c\, r|` [``fs > fn``, ``xmu``] the
  force is scaled to :math:`\mu|c\,r|` and the history reset to the spring length that gives it,
  :math:`\mathbf t \leftarrow (\mu|c r|/|\mathbf F^{(t)}|)(\mathbf t + m_{\rm eff}\gamma_t
  \mathbf v_t/k_t) - m_{\rm eff}\gamma_t\mathbf v_t/k_t`. The contact is then *truncated* for
  this evaluation: this is where a frictional slip is seen, at every timestep. The length by
  which the spring moved, :math:`|\Delta\mathbf t| = (1 - \mu|c r|/|\mathbf F^{(t)}|)\,
  |\mathbf t + m_{\rm eff}\gamma_t\mathbf v_t/k_t|`, is the plastic slip of that timestep,
  and :math:`\mu|c r|\,|\Delta\mathbf t|` the energy friction dissipated in it; both are
  summed per contact (``slip``, ``work``);
* force on i :math:`c\,\mathbf r_{ij} + \mathbf F^{(t)}` (minus that on j) and torques
  :math:`\tau_i = -R_i\,(\mathbf r_{ij}\times\mathbf F^{(t)})_z/r`, :math:`\tau_j` likewise
  with :math:`R_j`.

Defaults as LAMMPS: ``kt = NULL`` means :math:`2k_n/7`, ``gammat = NULL`` means
:math:`\gamma_n/2`, ``dampflag = 0`` sets :math:`\gamma_t = 0`. The arithmetic is done in the
same order as LAMMPS so both agree to round-off.

Units: lengths in the small diameter a = 1, masses in the disk mass. Hooke :math:`k_n` is a
force per length and Hertz :math:`k_n` a force per length squared; in 2D a pressure is a force
per length, so the pressure scale set by the normal stiffness is :math:`P_0 = k_n a^{\alpha-1}`
with :math:`\alpha` = 1 (Hooke) or 3/2 (Hertz), numerically :math:`P_0 = k_n` for a = 1.
:math:`P/P_0` is then the dimensionless pressure of the theory (about the typical
:math:`(\Delta/a)^{\alpha}`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from granslip.engine.laws.base import normal_factor, tangential_factor
from granslip.engine.state import (
    DASHPOTS,
    FRICTION_FORCE,
    MOBILIZED0,
    SLIPPED,
    SLIPPED_BEFORE,
    TOUCHED,
    TOUCHING,
    TRUNCATED,
    TRUNCATIONS,
)

# per-step marks, kept until `State.reset_slip_marks`
MARKS = SLIPPED | MOBILIZED0 | TOUCHED | SLIPPED_BEFORE

# evaluation modes
MODE_STEP = 0  # a timestep: increment and rotate the history, commit it
MODE_SETUP = 1  # LAMMPS' setup evaluation: no increment/rotation, truncation still commits
MODE_MEASURE = 2  # read-only: nothing in the history changes


class Pairs(NamedTuple):
    """The kernel's view of the pairs within the skin (`state.PairList`, CSR by i) and
    their constants (`pair_constants`)."""

    row_start: np.ndarray
    j: np.ndarray
    shift: np.ndarray
    shear: np.ndarray
    flags: np.ndarray
    onsets: np.ndarray
    slip: np.ndarray
    work: np.ndarray
    constants: np.ndarray


class Particles(NamedTuple):
    """The kernels' view of the particles (`state.State`'s arrays)."""

    x: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    force: np.ndarray  # force and torque, (N, 3)
    radius: np.ndarray
    mass: np.ndarray
    moment: np.ndarray
    wall: np.ndarray
    x_build: np.ndarray


@nb.njit(cache=True, error_model="numpy", fastmath={"contract"})
def pair_rows(r0, r1, jlo, jhi, pairs, particles, law, dt, mode, rec, out, energy):
    """Evaluate the pairs (i, j) of particles i = r0..r1-1 with jlo <= j < jhi (rows of the
    CSR list: the pairs (i, j > i) of each i), adding forces and torques into ``out``
    (N, 3); i's own force is summed in registers over its row and written once.

    The energy bookkeeping (``energy``, `state.ENERGY_COLUMNS` per particle; None switches
    it off and numba compiles the loop without it), in committing modes: per row i what its
    dashpots dissipate over a timestep at this evaluation's velocities (`state.DASHPOTS`: the
    normal ones, and the tangential ones of sticking contacts); the tangential force of each
    truncated contact, added like ``out`` (`state.FRICTION_FORCE`: a sliding contact's
    spring and dashpot act as one element capped at mu F_n), whose work the kicks book; and
    per row i the change p kt (|t0|^2 - |t|^2) / 2 of its truncated springs' energy since
    their last commit (`state.TRUNCATIONS`), so that a sliding contact's dissipation is the
    work done on it less what its spring stored.

    ``law`` is the contact law's kernel constants (`ContactLaw.kernel`): its type selects
    the law's inlined factors (`laws.base`). ``rec`` (P, 3), if not empty,
    receives per pair the signed normal force ``c r`` and the tangential force vector.
    History arrays are updated per ``mode``. Multiply-adds are contracted (FMA): they round
    once where LAMMPS rounds twice, a difference of an ulp.
    """
    record = rec.shape[0] > 0
    step = mode == MODE_STEP
    commit = mode != MODE_MEASURE
    dtstep = dt if step else 0.0
    row_start, pj, shift, shear, flags, onsets, slip, work, pc = pairs
    x, v, omega, radius = particles.x, particles.v, particles.omega, particles.radius
    kn, kt, gamman, gammat, xmu = law.kn, law.kt, law.gamman, law.gammat, law.xmu
    for i in range(r0, r1):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        radi = radius[i]
        wi = radi * omega[i]
        fxi = 0.0
        fyi = 0.0
        tori = 0.0
        dashpots = 0.0
        gxi = 0.0
        gyi = 0.0
        gti = 0.0
        truncations = 0.0
        for p in range(row_start[i], row_start[i + 1]):
            j = pj[p]
            if j < jlo or j >= jhi:
                continue
            delx = xi0 - (x[j, 0] + shift[p, 0])
            dely = xi1 - (x[j, 1] + shift[p, 1])
            rsq = delx * delx + dely * dely
            radsum = pc[2, p]
            if rsq >= radsum * radsum:
                if commit and flags[p] & TOUCHING:
                    # a pair that opens loses its history (slip marks stay until reset), and
                    # its spring the energy it holds at zero overlap (none for Mindlin's)
                    if energy is not None:
                        truncations += 0.5 * tangential_factor(law, 0.0, pc[1, p]) * kt * (
                            shear[p, 0] * shear[p, 0] + shear[p, 1] * shear[p, 1])
                    shear[p, 0] = 0.0
                    shear[p, 1] = 0.0
                    flags[p] &= MARKS
                if record:
                    rec[p, 0] = 0.0
                    rec[p, 1] = 0.0
                    rec[p, 2] = 0.0
                continue
            r = math.sqrt(rsq)
            rinv = 1.0 / r
            rsqinv = rinv * rinv
            vr1 = vi0 - v[j, 0]
            vr2 = vi1 - v[j, 1]
            vnnr = vr1 * delx + vr2 * dely
            vn1 = delx * vnnr * rsqinv
            vn2 = dely * vnnr * rsqinv
            vt1 = vr1 - vn1
            vt2 = vr2 - vn2
            radj = radius[j]
            wr3 = (wi + radj * omega[j]) * rinv
            meff = pc[0, p]
            damp = meff * gamman * vnnr * rsqinv
            overlap = radsum - r
            ccel = kn * overlap * rinv - damp
            pn = normal_factor(law, overlap, pc[1, p])
            ccel *= pn
            pt = tangential_factor(law, overlap, pc[1, p])
            if law.limit_damping and ccel < 0.0:
                ccel = 0.0
            vtr1 = vt1 + dely * wr3
            vtr2 = vt2 - delx * wr3
            s1 = shear[p, 0]
            s2 = shear[p, 1]
            if step:
                s1 += vtr1 * dt
                s2 += vtr2 * dt
            shrmag2 = s1 * s1 + s2 * s2  # LAMMPS' shrmag is only tested against zero
            if step:
                rsht = (s1 * delx + s2 * dely) * rsqinv
                s1 -= rsht * delx
                s2 -= rsht * dely
            fs1 = -pt * (kt * s1 + meff * gammat * vtr1)
            fs2 = -pt * (kt * s2 + meff * gammat * vtr2)
            fs2sq = fs1 * fs1 + fs2 * fs2
            fn = xmu * abs(ccel * r)
            truncated = fs2sq > fn * fn  # |F_t| > mu |F_n|; the root only when truncating
            if truncated:
                fs = math.sqrt(fs2sq)
                if shrmag2 != 0.0 and kt > 0.0:  # kt = 0 only with xmu = 0 (validated)
                    dv1 = meff * gammat * vtr1 / kt
                    dv2 = meff * gammat * vtr2 / kt
                    a1 = s1 + dv1
                    a2 = s2 + dv2
                    ratio = fn / fs
                    s1 = ratio * a1 - dv1
                    s2 = ratio * a2 - dv2
                    fs1 *= ratio
                    fs2 *= ratio
                    if commit:
                        plastic = (1.0 - ratio) * math.sqrt(a1 * a1 + a2 * a2)
                        slip[p] += plastic
                        work[p] += fn * plastic
                else:
                    fs1 = 0.0
                    fs2 = 0.0
            if energy is not None and commit:
                # the dashpots' power at this evaluation's velocities (the normal one; the
                # tangential one of a sticking contact: with limit_damping a clipped normal
                # force is left in the residual); a truncated (sliding) contact's whole
                # tangential force, whose work the kicks book, and its spring's change
                dashpots += pn * damp * vnnr + (0.0 if truncated else pt * meff * gammat * (
                    vtr1 * vtr1 + vtr2 * vtr2))
                if truncated:
                    # the torque again, not shared with ``tor3`` below: sharing it changes
                    # how LLVM contracts the multiply-adds, hence the forces' last bits
                    ftor = rinv * (delx * fs2 - dely * fs1)
                    gxi += fs1
                    gyi += fs2
                    gti += ftor
                    energy[j, FRICTION_FORCE] -= fs1
                    energy[j, FRICTION_FORCE + 1] -= fs2
                    energy[j, FRICTION_FORCE + 2] -= radj * ftor
                    # shear[p] still holds the history as last committed
                    truncations += 0.5 * pt * kt * (shear[p, 0] * shear[p, 0]
                                                    + shear[p, 1] * shear[p, 1]
                                                    - (s1 * s1 + s2 * s2))
            if commit:
                shear[p, 0] = s1
                shear[p, 1] = s2
                fl = flags[p]
                if truncated:
                    if not (fl & TRUNCATED):
                        onsets[p] += 1
                    flags[p] = fl | TOUCHING | TRUNCATED | SLIPPED | TOUCHED
                else:
                    flags[p] = (fl & MARKS) | TOUCHING | TOUCHED
            if record:
                rec[p, 0] = ccel * r
                rec[p, 1] = fs1
                rec[p, 2] = fs2
            fx = delx * ccel + fs1
            fy = dely * ccel + fs2
            tor3 = rinv * (delx * fs2 - dely * fs1)
            fxi += fx
            fyi += fy
            tori += tor3
            out[j, 0] -= fx
            out[j, 1] -= fy
            out[j, 2] -= radj * tor3
        out[i, 0] += fxi
        out[i, 1] += fyi
        out[i, 2] -= radi * tori
        if energy is not None and commit:
            energy[i, DASHPOTS] += dtstep * dashpots
            energy[i, FRICTION_FORCE] += gxi
            energy[i, FRICTION_FORCE + 1] += gyi
            energy[i, FRICTION_FORCE + 2] -= radi * gti
            energy[i, TRUNCATIONS] += truncations


@nb.njit(cache=True)
def pair_forces(pairs, particles, law, dt, mode, rec, out, energy):
    """All pair forces into ``out`` (overwritten); see `pair_rows`."""
    out[:, :] = 0.0
    if energy is not None and mode != MODE_MEASURE:
        energy[:, FRICTION_FORCE:FRICTION_FORCE + 3] = 0.0
    n = pairs.row_start.shape[0] - 1
    pair_rows(0, n, 0, n, pairs, particles, law, dt, mode, rec, out, energy)


EMPTY_REC = np.zeros((0, 3))


@nb.njit(cache=True)
def pair_constants(pi, pj, radius, mass, wall, wall_takes_free_mass):
    """Per pair (rows of a (3, P) array) the effective mass, the effective radius
    R_i R_j / (R_i + R_j) and the contact distance R_i + R_j: constant while the pair list
    is, so the force kernel does no division for them.

    The effective mass is m_i m_j / (m_i + m_j); with ``wall_takes_free_mass`` a contact with
    a wall particle takes the free particle's mass instead, as LAMMPS' granular pair styles
    do for particles of a ``fix freeze`` group (without that fix, a wall group that is merely
    left out of the integrator enters with its own masses)."""
    n = pi.shape[0]
    pc = np.empty((3, n))
    for p in range(n):
        i = pi[p]
        j = pj[p]
        mi = mass[i]
        mj = mass[j]
        m = mi * mj / (mi + mj)
        if wall_takes_free_mass:
            if wall[i] >= 0:
                m = mj
            if wall[j] >= 0:
                m = mi
        pc[0, p] = m
        pc[1, p] = radius[i] * radius[j] / (radius[i] + radius[j])
        pc[2, p] = radius[i] + radius[j]
    return pc


@nb.njit(cache=True)
def load_springs(pi, pj, shift, shear, flags, x, du, dtheta, radius):
    """Increment the shear history of every touching pair by the relative tangential
    displacement of the move ``du`` (N, 2), ``dtheta`` (N,) of the particles at ``x``, as the
    kernel's ``shear += v_t dt`` integrates a motion (v_t including the LAMMPS rotation term
    R_i omega_i + R_j omega_j), evaluated at the midpoint geometry, then project it onto the
    tangent plane at ``x + du`` as the kernel does. Pairs that were not touching start from
    zero history when they touch. Call before moving the particles."""
    for p in range(pi.shape[0]):
        if not (flags[p] & TOUCHING):
            continue
        i = pi[p]
        j = pj[p]
        mx = (x[i, 0] + 0.5 * du[i, 0]) - (x[j, 0] + 0.5 * du[j, 0] + shift[p, 0])
        my = (x[i, 1] + 0.5 * du[i, 1]) - (x[j, 1] + 0.5 * du[j, 1] + shift[p, 1])
        rinv = 1.0 / math.sqrt(mx * mx + my * my)
        nx = mx * rinv
        ny = my * rinv
        dx = du[i, 0] - du[j, 0]
        dy = du[i, 1] - du[j, 1]
        dn = dx * nx + dy * ny
        turn = radius[i] * dtheta[i] + radius[j] * dtheta[j]
        s1 = shear[p, 0] + (dx - dn * nx) + ny * turn
        s2 = shear[p, 1] + (dy - dn * ny) - nx * turn
        ex = (x[i, 0] + du[i, 0]) - (x[j, 0] + du[j, 0] + shift[p, 0])
        ey = (x[i, 1] + du[i, 1]) - (x[j, 1] + du[j, 1] + shift[p, 1])
        rsht = (s1 * ex + s2 * ey) / (ex * ex + ey * ey)
        shear[p, 0] = s1 - rsht * ex
        shear[p, 1] = s2 - rsht * ey
