r"""The tangent stiffness of a static frictional packing: the force kernel, linearized.

For a contact (i, j) with normal :math:`\hat n` (from j to i), tangent
:math:`\hat t = \hat z\times\hat n`, branch length r, overlap :math:`\delta`, normal force
:math:`F_n(\delta)` and tangential force :math:`F_t = \mathbf F^{(t)}\cdot\hat t` on i, a small
motion :math:`d\mathbf u = d\mathbf u_i - d\mathbf u_j`, :math:`d\theta_i, d\theta_j` changes

* the overlap by :math:`d\delta = -\hat n\cdot d\mathbf u`, the normal by
  :math:`d\phi = \hat t\cdot d\mathbf u / r`, and (as the kernel integrates
  :math:`\mathbf v_t`, LAMMPS' rotation term included) the shear spring by
  :math:`ds_t = \hat t\cdot d\mathbf u - (R_i d\theta_i + R_j d\theta_j)`; the spring turns with
  the normal (the kernel's projection keeps its length to first order);
* :math:`dF_n = F_n'\,d\delta` with :math:`F_n' = k_n` (Hooke) or
  :math:`\tfrac32 k_n\sqrt{R_{ij}\delta}` (Hertz);
* sticking: :math:`dF_t = -k_t\,ds_t + c_t\,d\delta`, with :math:`k_t = k_t^{\rm LAMMPS} p`,
  :math:`p = \sqrt{R_{ij}\delta}` (Hertz) or 1, and :math:`c_t = F_t/(2\delta)` (Hertz: the
  spring stiffens with the overlap; Hooke: 0);
* sliding (held at :math:`|F_t| = \mu F_n`, sliding direction :math:`\sigma = \mathrm{sign}\,F_t`):
  :math:`dF_t = \sigma\mu\,dF_n` while :math:`\sigma\,dF_t^{\rm stick} > \mu\,dF_n`;
* the force on i by :math:`d\mathbf f_i = (dF_n - F_t d\phi)\hat n + (dF_t + F_n d\phi)\hat t`
  (the force-rotation terms: the forces turn with the contact), :math:`d\mathbf f_j =
  -d\mathbf f_i`, and the torques (LAMMPS' lever arms :math:`R_i`, :math:`R_j`) by
  :math:`d\tau_i = -R_i\,dF_t`, :math:`d\tau_j = -R_j\,dF_t`.

Summed over contacts, :math:`d\mathbf F = J\,d\mathbf q` for the generalized forces and
displacements (x, y, spin angle) of the particles. The matrix is not symmetric (Mindlin's
spring has no potential; sliding contacts couple normal to tangential). Wall particles are
prescribed: their columns are the load. Damping forces vanish at rest and do not enter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from granslip.engine.measure import Contacts


@dataclass
class ContactRates:
    """Per contact, what the linearization needs: geometry, forces, stiffnesses."""

    i: np.ndarray
    j: np.ndarray
    n: np.ndarray  # (C, 2) unit normal, from j to i
    t: np.ndarray  # (C, 2) unit tangent z x n
    r: np.ndarray
    overlap: np.ndarray
    fn: np.ndarray  # normal force magnitude (repulsive > 0)
    ft: np.ndarray  # tangential force on i along t
    dfn: np.ndarray  # dF_n / d(overlap)
    kt: np.ndarray  # tangential stiffness kt p
    ct: np.ndarray  # dF_t / d(overlap) of a sticking contact at fixed spring
    ri: np.ndarray
    rj: np.ndarray


def contact_rates(sim, con: Contacts) -> ContactRates:
    """The quantities of `contact_rates` for the touching contacts ``con`` of ``sim``."""
    st, law = sim.state, sim.law
    r = np.linalg.norm(con.branch, axis=1)
    n = con.branch / r[:, None]
    t = np.column_stack([-n[:, 1], n[:, 0]])
    ri, rj = st.radius[con.i], st.radius[con.j]
    d = con.overlap
    model, reff = law.contact_model, ri * rj / (ri + rj)
    ft = np.einsum("ij,ij->i", con.ft, t)
    return ContactRates(con.i, con.j, n, t, r, d, con.fn, ft,
                        model.normal_stiffness(law.kn, d, reff),
                        law.kt_value * model.tangential_factor(d, reff),
                        ft * model.tangential_stiffening(d), ri, rj)


def contact_jacobians(c: ContactRates, sliding: np.ndarray, sigma: np.ndarray,
                      mu: float) -> np.ndarray:
    """(C, 6, 6) derivatives of (f_i, tau_i, f_j, tau_j) by (u_i, theta_i, u_j, theta_j)."""
    nc = len(c.i)
    a, b = c.n, c.t
    aa = np.einsum("ci,cj->cij", a, a)
    ab = np.einsum("ci,cj->cij", a, b)
    bb = np.einsum("ci,cj->cij", b, b)
    stick = ~sliding
    # dF_t / du_i (row) and dF_t / dtheta_i, dtheta_j
    dft_du = np.where(stick[:, None], -c.kt[:, None] * b - c.ct[:, None] * a,
                      -(sigma * mu * c.dfn)[:, None] * a)
    dft_dti = np.where(stick, c.kt * c.ri, 0.0)
    dft_dtj = np.where(stick, c.kt * c.rj, 0.0)
    # df_i / du_i: normal part (dF_n - F_t dphi) n and tangential (dF_t + F_n dphi) t
    m = (-c.dfn[:, None, None] * aa - (c.ft / c.r)[:, None, None] * ab
         + (c.fn / c.r)[:, None, None] * bb + np.einsum("ci,cj->cij", b, dft_du))
    jac = np.zeros((nc, 6, 6))
    jac[:, 0:2, 0:2] = m
    jac[:, 0:2, 3:5] = -m
    jac[:, 0:2, 2] = b * dft_dti[:, None]
    jac[:, 0:2, 5] = b * dft_dtj[:, None]
    jac[:, 3:5, :] = -jac[:, 0:2, :]
    for row, lever in ((2, c.ri), (5, c.rj)):  # tau = -R dF_t
        jac[:, row, 0:2] = -lever[:, None] * dft_du
        jac[:, row, 3:5] = lever[:, None] * dft_du
        jac[:, row, 2] = -lever * dft_dti
        jac[:, row, 5] = -lever * dft_dtj
    return jac


@dataclass
class TangentSystem:
    """J restricted to the free degrees of freedom (``jff``) and their coupling to the walls'
    prescribed motion per unit load (``load``: the generalized force change per unit load
    with the free particles held), with the DOF numbering (3 per moving particle)."""

    jff: sp.csc_matrix
    load: np.ndarray
    dof: np.ndarray  # per particle, the index of its first DOF, or -1 (wall, rattler)
    blocks: np.ndarray  # (C, 6, 6) each contact's `contact_jacobians`


def assemble(c: ContactRates, sliding, sigma, mu: float, moving: np.ndarray,
             wall_motion: np.ndarray) -> TangentSystem:
    """The tangent system of the contacts ``c`` between the particles marked ``moving``;
    ``wall_motion`` (N, 2) is the prescribed displacement per unit load of every particle
    that does not move by itself (zero for rattlers, which are held)."""
    n = len(moving)
    dof = -np.ones(n, np.int64)
    dof[moving] = 3 * np.arange(int(moving.sum()))
    ndof = 3 * int(moving.sum())
    jac = contact_jacobians(c, sliding, sigma, mu)
    # generalized coordinates of each contact: 3 of i, then 3 of j
    gidx = np.concatenate([dof[c.i][:, None] + np.arange(3), dof[c.j][:, None] + np.arange(3)],
                          axis=1)
    gfree = np.concatenate([np.repeat(moving[c.i][:, None], 3, 1),
                            np.repeat(moving[c.j][:, None], 3, 1)], axis=1)
    rows = np.repeat(gidx[:, :, None], 6, axis=2)
    cols = np.repeat(gidx[:, None, :], 6, axis=1)
    keep = gfree[:, :, None] & gfree[:, None, :]
    jff = sp.coo_matrix((jac[keep], (rows[keep], cols[keep])), shape=(ndof, ndof)).tocsc()
    # the load: columns of the prescribed particles times their motion per unit load
    motion = np.zeros((len(c.i), 6))
    motion[:, 0:2] = np.where(moving[c.i][:, None], 0.0, wall_motion[c.i])
    motion[:, 3:5] = np.where(moving[c.j][:, None], 0.0, wall_motion[c.j])
    dforce = np.einsum("cij,cj->ci", jac, motion)
    load = np.zeros(ndof)
    np.add.at(load, gidx[gfree], dforce[gfree])
    return TangentSystem(jff, load, dof, jac)
