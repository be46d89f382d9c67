"""The paper's figures (and the ones it should have had). Each function returns a Figure."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection, PatchCollection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from granslip.analysis.slips import local_slope  # noqa: E402

COMPRESS, DECOMPRESS = "tab:blue", "tab:red"


def hysteresis(table: dict) -> plt.Figure:
    """P(phi) of every leg: compression blue, decompression red (paper Fig. 1)."""
    fig, ax = plt.subplots(figsize=(5, 4))
    for seed in np.unique(table["seed"]):
        for cycle in np.unique(table["cycle"]):
            for direction, colour in (("compress", COMPRESS), ("decompress", DECOMPRESS)):
                m = ((table["seed"] == seed) & (table["cycle"] == cycle)
                     & (table["direction"] == direction))
                if not m.any():
                    continue
                o = np.argsort(table["step"][m])
                ax.plot(table["phi"][m][o], table["pressure"][m][o], color=colour, lw=1,
                        alpha=0.8 if table["measured"][m][0] else 0.3,
                        label=direction if seed == table["seed"][0] and cycle == 0 else None)
    ax.set_xlabel(r"packing fraction $\phi$")
    ax.set_ylabel("pressure $P$")
    ax.set_ylim(bottom=0)
    ax.legend(frameon=False)
    ax.set_title("hysteresis loop (faint: conditioning cycles)", fontsize=9)
    fig.tight_layout()
    return fig


def cumulative(curve, fit, fit_theory_x, c_label: str) -> plt.Figure:
    """N_s/C against P with the leg-to-leg spread, the fit and the theory (Figs. 2 and 4),
    and N_s itself."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9, 4))
    c = curve.c
    ax.errorbar(curve.pressure, curve.ns / c, yerr=curve.ns_spread / c, fmt="o", ms=3,
                color="k", ecolor="0.6", label=f"data ({curve.n_legs} legs)")
    pp = np.linspace(0, curve.p_max, 200)
    ax.plot(pp, fit.predict(pp) / c, color=DECOMPRESS,
            label=f"fit: A = {fit.a / c:.4g}, x = {fit.x:.3f}")
    ax.plot(pp, fit_theory_x.predict(pp) / c, "--", color="tab:green",
            label=f"theory x = {fit_theory_x.x:.3f} (A fitted)")
    ax.set_xlabel("pressure $P$")
    ax.set_ylabel(r"$\mathcal{N}_s / C$")
    ax.set_title(f"cumulative slips, C = {c_label}", fontsize=9)
    ax.legend(frameon=False, fontsize=8)
    for leg_curve in curve.per_leg:
        ax2.plot(curve.pressure, leg_curve, color="0.7", lw=0.8)
    ax2.plot(curve.pressure, curve.ns, color="k", lw=2, label="mean")
    ax2.set_xlabel("pressure $P$")
    ax2.set_ylabel(r"$\mathcal{N}_s$ (slips from $P_{max}$ down to $P$)")
    ax2.set_title("per leg (grey) and mean", fontsize=9)
    ax2.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    return fig


def density(centres, n, spread, x_fit, x_theory) -> plt.Figure:
    """n(P) = -dN_s/dP on log-log axes with P^(x-1), and its local log-log slope."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9, 4))
    ok = n > 0
    ax.errorbar(centres[ok], n[ok], yerr=np.minimum(spread[ok], 0.99 * n[ok]), fmt="o",
                color="k", ms=4, label="data")
    if ok.sum() >= 2:
        ref_p = centres[ok][len(centres[ok]) // 2]
        ref_n = n[ok][len(centres[ok]) // 2]
        pp = np.geomspace(centres[ok].min(), centres[ok].max(), 50)
        ax.plot(pp, ref_n * (pp / ref_p) ** (x_theory - 1), "--", color="tab:green",
                label=f"theory $P^{{{x_theory - 1:.2f}}}$")
        ax.plot(pp, ref_n * (pp / ref_p) ** (x_fit - 1), color=DECOMPRESS,
                label=f"fit $P^{{{x_fit - 1:.2f}}}$")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("pressure $P$")
    ax.set_ylabel(r"slip density $n(P) = -d\mathcal{N}_s/dP$")
    ax.legend(frameon=False, fontsize=8)
    ps, slope = local_slope(centres, n)
    ax2.plot(ps, slope, "o-", color="k", ms=4, label="local slope")
    ax2.axhline(x_theory - 1, ls="--", color="tab:green", label="theory x - 1")
    ax2.axhline(x_fit - 1, color=DECOMPRESS, label="fit x - 1")
    ax2.set_xscale("log")
    ax2.set_xlabel("pressure $P$")
    ax2.set_ylabel(r"$d \ln n / d \ln P$")
    ax2.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    return fig


def coulomb_pdf(samples: list[tuple[float, np.ndarray]]) -> plt.Figure:
    """pdf of (|F_t| - mu F_n) / <F_n> at several pressures (paper Fig. 5)."""
    fig, ax = plt.subplots(figsize=(5, 4))
    cmap = plt.get_cmap("viridis")
    for k, (p, values) in enumerate(samples):
        hist, edges = np.histogram(values, bins=40, density=True)
        ax.plot(0.5 * (edges[1:] + edges[:-1]), hist, "-", color=cmap(k / max(len(samples) - 1,
                                                                              1)),
                label=f"P = {p:.3g}")
    ax.set_xlabel(r"$(F_t - \mu F_n)/\langle F_n\rangle$")
    ax.set_ylabel("pdf")
    ax.set_yscale("log")
    ax.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    return fig


def force_chains(particles: dict, contacts: dict, title: str = "") -> plt.Figure:
    """Disks to scale; contacts as lines of width proportional to F_n; contacts that slipped
    in the step in red (paper Fig. 3)."""
    fig, ax = plt.subplots(figsize=(5, 8))
    xy = np.column_stack([particles["x"], particles["y"]])
    r = particles["radius"]
    wall = particles["type"] >= 3
    disks = [Circle(p, rad) for p, rad in zip(xy, r)]
    ax.add_collection(PatchCollection(disks, facecolor=np.where(wall, "0.35", "0.88"),
                                      edgecolor="0.6", linewidth=0.2))
    index = {int(t): k for k, t in enumerate(particles["id"])}
    if len(contacts.get("id1", [])):
        i = np.array([index[int(t)] for t in contacts["id1"]])
        j = xy[i] - np.column_stack([contacts["bx"], contacts["by"]])  # j's image in contact
        seg = np.stack([xy[i], j], axis=1)
        fn = np.clip(contacts["fn"], 0, None)
        width = 3.0 * fn / max(fn.max(), 1e-300)
        slipped = contacts["slipped"] > 0
        ax.add_collection(LineCollection(seg[~slipped], linewidths=width[~slipped],
                                         colors="k"))
        ax.add_collection(LineCollection(seg[slipped], linewidths=width[slipped],
                                         colors="tab:red"))
        handles = [Line2D([], [], color="k", label=r"contact (width $\propto F_n$)"),
                   Line2D([], [], color="tab:red", label="slipped in this step")]
        ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.8)
    ax.set_aspect("equal")
    ax.set_xlim(xy[:, 0].min() - 1, xy[:, 0].max() + 1)
    ax.set_ylim(xy[:, 1].min() - 1, xy[:, 1].max() + 1)
    ax.set_axis_off()
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def isostaticity(legs: list[dict], n_free: int) -> plt.Figure:
    """Mobilized fraction and Z against P, and Z against n_m with the generalized
    isostaticity line Z = d + 1 + 2 n_m / d (d = 2)."""
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(12, 3.8))
    allnm, allz = [], []
    for leg in legs:
        frac = leg["mobilized"] / np.maximum(leg["contacts"], 1)
        a1.plot(leg["pressure"], frac, ".", ms=3, color=DECOMPRESS)
        a2.plot(leg["pressure"], leg["z"], ".", ms=3, color=DECOMPRESS)
        nm = leg["mobilized"] / np.maximum(n_free - leg["rattlers"], 1)
        allnm.append(nm)
        allz.append(leg["z"])
    a1.set_xscale("log")
    a1.set_xlabel("pressure $P$")
    a1.set_ylabel("mobilized fraction of contacts")
    a2.set_xscale("log")
    a2.axhline(3.0, ls=":", color="0.5", label="d + 1")
    a2.set_xlabel("pressure $P$")
    a2.set_ylabel("coordination $Z$ (non-rattlers)")
    a2.legend(frameon=False, fontsize=8)
    nm = np.concatenate(allnm)
    z = np.concatenate(allz)
    a3.plot(nm, z, ".", ms=3, color=DECOMPRESS, label="decompression steps")
    line = np.linspace(0, max(nm.max(), 0.1) * 1.1, 10)
    a3.plot(line, 3 + line, "--", color="tab:green", label="Z = d + 1 + 2 n_m / d")
    a3.set_xlabel("mobilized contacts per particle $n_m$")
    a3.set_ylabel("$Z$")
    a3.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    return fig
