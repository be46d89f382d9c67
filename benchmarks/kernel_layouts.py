"""What numba vectorizes of a pair-force evaluation: the kernel as it is against the pieces
of a three-pass layout (gather each pair's relative geometry into pair-ordered arrays, the
force law as a dense branch-free loop, scatter the pair forces onto the particles).

    python benchmarks/kernel_layouts.py [--n 4000] [--repeat 300] [--skins 0.3 0.15 ...]

One dense Hertz packing (phi = 0.85, small random velocities, the engine benchmark's
parameters). Printed: microseconds per evaluation of all pairs for the kernel
(`contact.pair_forces`, one timestep's evaluation, no energy bookkeeping) and for each pass,
and whether LLVM emitted packed (ymm) square roots and divisions for the pass. The dense law
here is a prototype of the Hertz law in MODE_STEP (increment, rotate, Coulomb cap as selects),
not the kernel's arithmetic to the bit: it measures what the layout could gain, nothing more.
With ``--skins`` it measures instead what a contact list without the skin's non-touching
pairs could gain: the kernel's time per evaluation with the neighbor list built at each skin
(the pairs listed, those touching).
"""

from __future__ import annotations

import argparse
import math
import time

import numba as nb
import numpy as np

from granslip.engine import ContactLaw, Simulation
from granslip.engine.contact import EMPTY_REC, MODE_STEP, pair_forces
from granslip.protocol.packing import periodic_packing

PAIR = "gran/hertz/history 2e4 NULL 50 NULL 0.5 1"
DT = 1e-3


@nb.njit(fastmath={"contract"}, error_model="numpy")
def gather(pi, pj, shift, x, v, omega, radius, g):
    """Per pair: branch vector, relative velocity, summed rim speeds (5, P)."""
    for p in range(pi.shape[0]):
        i = pi[p]
        j = pj[p]
        g[0, p] = x[i, 0] - (x[j, 0] + shift[p, 0])
        g[1, p] = x[i, 1] - (x[j, 1] + shift[p, 1])
        g[2, p] = v[i, 0] - v[j, 0]
        g[3, p] = v[i, 1] - v[j, 1]
        g[4, p] = radius[i] * omega[i] + radius[j] * omega[j]


@nb.njit(fastmath={"contract"}, error_model="numpy")
def dense_law(g, sh0, sh1, meff_, reff_, radsum_, kn, kt, gamman, gammat, xmu, dt, f):
    """The Hertz law on pair-ordered arrays, every branch a select."""
    for p in range(g.shape[1]):
        delx = g[0, p]
        dely = g[1, p]
        vr1 = g[2, p]
        vr2 = g[3, p]
        rsq = delx * delx + dely * dely
        radsum = radsum_[p]
        touch = rsq < radsum * radsum
        r = math.sqrt(rsq)
        rinv = 1.0 / r
        rsqinv = rinv * rinv
        vnnr = vr1 * delx + vr2 * dely
        wr3 = g[4, p] * rinv
        meff = meff_[p]
        overlap = radsum - r
        pn = math.sqrt(max(overlap, 0.0) * reff_[p])
        ccel = (kn * overlap * rinv - meff * gamman * vnnr * rsqinv) * pn
        vtr1 = vr1 - delx * vnnr * rsqinv + dely * wr3
        vtr2 = vr2 - dely * vnnr * rsqinv - delx * wr3
        s1 = sh0[p] + vtr1 * dt
        s2 = sh1[p] + vtr2 * dt
        rsht = (s1 * delx + s2 * dely) * rsqinv
        s1 -= rsht * delx
        s2 -= rsht * dely
        fs1 = -pn * (kt * s1 + meff * gammat * vtr1)
        fs2 = -pn * (kt * s2 + meff * gammat * vtr2)
        fs2sq = fs1 * fs1 + fs2 * fs2
        fn = xmu * abs(ccel * r)
        trunc = fs2sq > fn * fn
        ratio = fn / math.sqrt(fs2sq)
        dv1 = meff * gammat * vtr1 / kt
        dv2 = meff * gammat * vtr2 / kt
        s1 = ratio * (s1 + dv1) - dv1 if trunc else s1
        s2 = ratio * (s2 + dv2) - dv2 if trunc else s2
        fs1 = fs1 * ratio if trunc else fs1
        fs2 = fs2 * ratio if trunc else fs2
        sh0[p] = s1 if touch else 0.0
        sh1[p] = s2 if touch else 0.0
        f[0, p] = delx * ccel + fs1 if touch else 0.0
        f[1, p] = dely * ccel + fs2 if touch else 0.0
        f[2, p] = rinv * (delx * fs2 - dely * fs1) if touch else 0.0


@nb.njit(fastmath={"contract"}, error_model="numpy")
def scatter(row_start, pj, radius, f, out):
    """The pair forces summed per particle, row by row (the kernel's order)."""
    for i in range(row_start.shape[0] - 1):
        fxi = 0.0
        fyi = 0.0
        ti = 0.0
        for p in range(row_start[i], row_start[i + 1]):
            j = pj[p]
            fxi += f[0, p]
            fyi += f[1, p]
            ti += f[2, p]
            out[j, 0] -= f[0, p]
            out[j, 1] -= f[1, p]
            out[j, 2] -= radius[j] * f[2, p]
        out[i, 0] += fxi
        out[i, 1] += fyi
        out[i, 2] -= radius[i] * ti


def microseconds(fn, repeat: int) -> float:
    fn()  # compile
    t = time.perf_counter()
    for _ in range(repeat):
        fn()
    return (time.perf_counter() - t) / repeat * 1e6


def packed(dispatcher) -> str:
    asm = next(iter(dispatcher.inspect_asm().values()))
    return "yes" if "vsqrtpd" in asm and "ymm" in asm else "no"


def packing(n: int, skin: float) -> tuple[Simulation, ContactLaw]:
    st = periodic_packing(n, 0.85, seed=1)
    st.v[:] = np.random.default_rng(2).normal(0, 0.01, st.v.shape)
    law = ContactLaw.from_lammps(PAIR)
    sim = Simulation(st, law, DT, skin=skin, viscous=0.1, threads=1)
    sim.run(50)
    return sim, law


def kernel_call(sim: Simulation, law: ContactLaw):
    """One timestep's evaluation of all pairs, from the same shear history every call."""
    c, k = sim.state.pairs, law.kernel()
    out = np.zeros((sim.state.n, 3))
    kp, kq = sim.kernel_pairs(), sim.kernel_particles()
    shear0 = c.shear.copy()

    def kernel():
        c.shear[:] = shear0
        pair_forces(kp, kq, k, DT, MODE_STEP, EMPTY_REC, out, None)

    return kernel


def skins(n: int, values: list[float], repeat: int) -> None:
    print(f"N = {n}; microseconds per evaluation (best of 3)")
    print(f"{'skin':>6} {'pairs':>7} {'touching':>9} {'us':>7}")
    for skin in values:
        sim, law = packing(n, skin)
        c = sim.state.pairs
        us = min(microseconds(kernel_call(sim, law), repeat) for _ in range(3))
        print(f"{skin:6g} {len(c.i):7d} {int(np.count_nonzero(c.flags & 1)):9d} {us:7.0f}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=4000)
    ap.add_argument("--repeat", type=int, default=300)
    ap.add_argument("--skins", type=float, nargs="*")
    args = ap.parse_args()
    if args.skins:
        skins(args.n, args.skins, args.repeat)
        return
    sim, law = packing(args.n, 0.3)
    st = sim.state
    c, k = st.pairs, law.kernel()
    pc = np.ascontiguousarray(sim.pair_constants())
    npairs = len(c.i)
    g, f = np.zeros((5, npairs)), np.zeros((3, npairs))
    sh0, sh1 = c.shear[:, 0].copy(), c.shear[:, 1].copy()
    out = np.zeros((st.n, 3))
    shear0 = c.shear.copy()
    kernel = kernel_call(sim, law)
    rows = [
        # (numba does not show the assembly of cached code; the kernel's loop is scalar)
        ("kernel (pair_forces)", microseconds(kernel, args.repeat), "-"),
        ("gather (pair geometry)", microseconds(
            lambda: gather(c.i, c.j, c.shift, st.x, st.v, st.omega, st.radius, g),
            args.repeat), packed(gather)),
        ("dense law", microseconds(
            lambda: dense_law(g, sh0, sh1, pc[0], pc[1], pc[2], k.kn, k.kt, k.gamman,
                              k.gammat, k.xmu, DT, f), args.repeat), packed(dense_law)),
        ("scatter (sums per particle)", microseconds(
            lambda: scatter(c.row_start, c.j, st.radius, f, out), args.repeat),
         packed(scatter)),
    ]
    c.shear[:] = shear0
    print(f"N = {st.n}, {npairs} pairs in the skin, "
          f"{int(np.count_nonzero(c.flags & 1))} touching; microseconds per evaluation")
    print(f"{'pass':<30} {'us':>8} {'packed sqrt/div':>16}")
    for name, us, vec in rows:
        print(f"{name:<30} {us:8.0f} {vec:>16}")
    three = sum(us for _, us, _ in rows[1:])
    print(f"{'three passes':<30} {three:8.0f} {'':>16}   kernel / three passes = "
          f"{rows[0][1] / three:.2f}")


if __name__ == "__main__":
    main()
