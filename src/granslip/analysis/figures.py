"""The paper's figures (and the ones it should have had), as panels that draw on an axes.

Each ``draw_*`` function draws one panel on the matplotlib axes it is given (so a notebook can
place it anywhere: `granslip.analysis.report.Analysis` has a ``plot_*`` method for each); the
report's figures are made of them. Log axes go through `log_axis`, which labels a few round
values per decade and never the minor ticks, so labels do not run into each other at the
report's size.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection, PatchCollection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402
from matplotlib.ticker import (  # noqa: E402
    FuncFormatter,
    LogLocator,
    MaxNLocator,
    NullFormatter,
)

from granslip.analysis.slips import local_slope  # noqa: E402

COMPRESS, DECOMPRESS = "tab:blue", "tab:red"


def log_axis(ax, which: str = "x") -> None:
    """Logarithmic ``which`` axis ("x", "y" or "xy") with readable labels: 1, 2, 5 per decade
    over a short range, powers of ten over a long one, plain numbers, no minor labels."""
    for w in which:
        axis = ax.xaxis if w == "x" else ax.yaxis
        (ax.set_xscale if w == "x" else ax.set_yscale)("log")
        ax.relim()
        ax.autoscale_view()
        lo, hi = ax.get_xlim() if w == "x" else ax.get_ylim()
        decades = math.log10(hi / lo) if lo > 0 and hi > lo else 1.0
        subs = (1.0, 2.0, 5.0) if decades < 1.5 else (1.0, 3.0) if decades < 3 else (1.0,)
        axis.set_major_locator(LogLocator(base=10.0, subs=subs, numticks=9))
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.3g}"))
        axis.set_minor_formatter(NullFormatter())


def draw_hysteresis(ax, table: dict) -> None:
    """P(phi) of every leg: compression blue, decompression red (paper Fig. 1)."""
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


def draw_cumulative(ax, curve, fit, fit_theory_x, c_label: str) -> None:
    """N_s/C against P with the leg-to-leg spread, the fit and the theory (Figs. 2 and 4)."""
    c = curve.c
    ax.errorbar(curve.pressure, curve.ns / c, yerr=curve.ns_spread / c, fmt="o", ms=3,
                color="k", ecolor="0.6", label=f"data ({plural(curve.n_legs, 'leg')})")
    pp = np.linspace(0, curve.p_max, 200)
    ax.plot(pp, fit.predict(pp) / c, color=DECOMPRESS,
            label=f"fit: A = {fit.a / c:.4g}, x = {fit.x:.3f}")
    ax.plot(pp, fit_theory_x.predict(pp) / c, "--", color="tab:green",
            label=f"theory x = {fit_theory_x.x:.3f} (A fitted)")
    ax.set_xlabel("pressure $P$")
    ax.set_ylabel(r"$\mathcal{N}_s / C$")
    ax.set_title(f"cumulative slips, C = {c_label}", fontsize=9)
    ax.legend(frameon=False, fontsize=8)


def draw_cumulative_per_leg(ax, curve) -> None:
    """N_s itself, per leg (grey) and their mean."""
    for leg_curve in curve.per_leg:
        ax.plot(curve.pressure, leg_curve, color="0.7", lw=0.8)
    ax.plot(curve.pressure, curve.ns, color="k", lw=2, label="mean")
    ax.set_xlabel("pressure $P$")
    ax.set_ylabel(r"$\mathcal{N}_s$ (slips from $P_{max}$ down to $P$)")
    ax.set_title("per leg (grey) and mean", fontsize=9)
    ax.legend(frameon=False, fontsize=8)


def draw_density(ax, centres, n, spread, x_fit, x_theory) -> None:
    """n(P) = -dN_s/dP on log-log axes with P^(x-1)."""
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
    log_axis(ax, "xy")
    ax.set_xlabel("pressure $P$")
    ax.set_ylabel(r"slip density $n(P) = -d\mathcal{N}_s/dP$")
    ax.legend(frameon=False, fontsize=8)


def draw_local_slope(ax, centres, n, x_fit, x_theory) -> None:
    """d ln n / d ln P: a drifting slope is an exponent that changes with P."""
    ps, slope = local_slope(centres, n)
    ax.plot(ps, slope, "o-", color="k", ms=4, label="local slope")
    ax.axhline(x_theory - 1, ls="--", color="tab:green", label="theory x - 1")
    ax.axhline(x_fit - 1, color=DECOMPRESS, label="fit x - 1")
    if len(ps):
        log_axis(ax, "x")
    ax.set_xlabel("pressure $P$")
    ax.set_ylabel(r"$d \ln n / d \ln P$")
    ax.legend(frameon=False, fontsize=8)


def draw_coulomb_pdf(ax, samples: list[tuple[float, np.ndarray]]) -> None:
    """pdf of (|F_t| - mu F_n) / <F_n> at several pressures (paper Fig. 5)."""
    cmap = plt.get_cmap("viridis")
    for k, (p, values) in enumerate(samples):
        hist, edges = np.histogram(values, bins=40, density=True)
        ax.plot(0.5 * (edges[1:] + edges[:-1]), hist, "-",
                color=cmap(k / max(len(samples) - 1, 1)), label=f"P = {p:.3g}")
    ax.set_xlabel(r"$(F_t - \mu F_n)/\langle F_n\rangle$")
    ax.xaxis.set_major_locator(MaxNLocator(5))
    ax.set_ylabel("pdf")
    log_axis(ax, "y")
    ax.legend(frameon=False, fontsize=8)


def draw_force_chains(ax, particles: dict, contacts: dict, title: str = "") -> None:
    """Disks to scale; contacts as lines of width proportional to F_n; contacts that slipped
    in the step in red (paper Fig. 3)."""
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
    # the packing between the bottom and top walls (types 3, 4); the side walls reach higher
    rows = np.isin(particles["type"], (3, 4)) | ~wall
    ax.set_ylim(xy[rows, 1].min() - 1, xy[rows, 1].max() + 1)
    ax.set_axis_off()
    ax.set_title(title, fontsize=9)


def draw_mobilized(ax, legs: list[dict]) -> None:
    for leg in legs:
        frac = leg["mobilized"] / np.maximum(leg["contacts"], 1)
        ax.plot(leg["pressure"], frac, ".", ms=3, color=DECOMPRESS)
    log_axis(ax, "x")
    ax.set_xlabel("pressure $P$")
    ax.set_ylabel("mobilized fraction of contacts")


def draw_coordination(ax, legs: list[dict]) -> None:
    for leg in legs:
        ax.plot(leg["pressure"], leg["z"], ".", ms=3, color=DECOMPRESS)
    ax.axhline(3.0, ls=":", color="0.5", label="d + 1")
    log_axis(ax, "x")
    ax.set_xlabel("pressure $P$")
    ax.set_ylabel("coordination $Z$ (non-rattlers)")
    ax.legend(frameon=False, fontsize=8)


def draw_isostaticity(ax, legs: list[dict], n_free: int) -> None:
    """Z against n_m with the generalized isostaticity line Z = d + 1 + 2 n_m / d (d = 2)."""
    nm = np.concatenate([leg["mobilized"] / np.maximum(n_free - leg["rattlers"], 1)
                         for leg in legs])
    z = np.concatenate([leg["z"] for leg in legs])
    ax.plot(nm, z, ".", ms=3, color=DECOMPRESS, label="decompression steps")
    line = np.linspace(0, max(nm.max(), 0.1) * 1.1, 10)
    ax.plot(line, 3 + line, "--", color="tab:green", label="Z = d + 1 + 2 n_m / d")
    ax.set_xlabel("mobilized contacts per particle $n_m$")
    ax.set_ylabel("$Z$")
    ax.legend(frameon=False, fontsize=8)


def draw_slipped_fraction(ax, legs: list[dict], label=None, color=DECOMPRESS,
                          warn: float | None = None) -> None:
    """Slipped contacts over contacts per step, against P: near 1, nearly every contact
    slides in every step and the count saturates; in the quasistatic limit it falls with
    the step."""
    for k, leg in enumerate(legs):
        if "slipped_fraction" in leg:
            ax.plot(leg["pressure"], leg["slipped_fraction"], ".", ms=3, color=color,
                    label=label if k == 0 else None)
    if warn is not None:
        ax.axhline(warn, ls=":", color="0.4", label=f"{warn:g}")
    log_axis(ax, "x")
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("pressure $P$")
    ax.set_ylabel("slipped fraction of contacts per step")


def draw_overlap_change(ax, legs: list[dict], label=None, color=DECOMPRESS) -> None:
    """Measured relative change of the mean overlap of the load-bearing contacts per step."""
    for k, leg in enumerate(legs):
        if "overlap_change" in leg:
            ok = leg["overlap_change"] > 0
            ax.plot(leg["pressure"][ok], leg["overlap_change"][ok], ".", ms=3, color=color,
                    label=label if k == 0 else None)
    log_axis(ax, "xy")
    ax.set_xlabel("pressure $P$")
    ax.set_ylabel(r"$\Delta\langle\delta\rangle/\langle\delta\rangle$ per step")


def figure(panels: int = 1, width: float = 4.6, height: float = 3.8):
    """A figure of ``panels`` panels of the report's size, at most two to a row (wider ones
    would be shrunk below readability in the report's page)."""
    ncols = min(panels, 2)
    nrows = (panels + 1) // 2
    fig, axes = plt.subplots(nrows, ncols, figsize=(width * ncols, height * nrows),
                             squeeze=False)
    axes = list(axes.ravel())
    for ax in axes[panels:]:
        ax.set_axis_off()
    return fig, axes[:panels]


def plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"
