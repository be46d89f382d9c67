"""The paper's figures (and the ones it should have had), as panels that draw on an axes.

Each ``draw_*`` function draws one panel on the matplotlib axes it is given (so a notebook can
place it anywhere: `granslip.analysis.report.Analysis` has a ``plot_*`` method for each); the
report's figures are made of them. Log axes go through `log_axis`, which labels a few round
values per decade and never the minor ticks, so labels do not run into each other at the
report's size.
"""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.lines import Line2D
from matplotlib.patches import Circle
from matplotlib.ticker import (
    FuncFormatter,
    LogLocator,
    MaxNLocator,
    NullFormatter,
)

from granslip.analysis.slips import local_slope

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


# the hysteresis loop's main axes show the jammed packing: P at least this fraction of Pmax
JAMMED_FRACTION = 0.005


def _hysteresis_lines(ax, table: dict, lw: float = 1.0) -> None:
    for seed in np.unique(table["seed"]):
        for cycle in np.unique(table["cycle"]):
            for direction, colour in (("compress", COMPRESS), ("decompress", DECOMPRESS)):
                m = ((table["seed"] == seed) & (table["cycle"] == cycle)
                     & (table["direction"] == direction))
                if not m.any():
                    continue
                o = np.argsort(table["step"][m])
                ax.plot(table["phi"][m][o], table["pressure"][m][o], color=colour, lw=lw,
                        alpha=0.8 if table["measured"][m][0] else 0.3)


def draw_hysteresis(ax, table: dict) -> None:
    """P(phi) of every leg: compression blue, decompression red (paper Fig. 1). The main
    axes hold the jammed packing (P >= `JAMMED_FRACTION` Pmax); an inset shows every leg
    from the loose start of the first compression, with the main axes' window boxed."""
    _hysteresis_lines(ax, table)
    p, phi = table["pressure"], table["phi"]
    jammed = p >= JAMMED_FRACTION * p.max()
    lo, hi = float(phi[jammed].min()), float(phi[jammed].max())
    pad = 0.05 * (hi - lo or 1e-3)
    ax.set_xlim(lo - pad, hi + pad)
    ax.xaxis.set_major_locator(MaxNLocator(5))
    ax.set_ylim(0, 1.05 * p.max())
    ax.set_xlabel(r"packing fraction $\phi$")
    ax.set_ylabel("pressure $P$")
    ax.legend(handles=[Line2D([], [], color=COMPRESS, label="compress"),
                       Line2D([], [], color=DECOMPRESS, label="decompress")],
              frameon=False, loc="lower right")
    ax.set_title("hysteresis loop (faint: conditioning cycles)", fontsize=9)
    if phi.min() < lo - pad:  # the loose approach lies outside: show it in an inset
        inset = ax.inset_axes([0.08, 0.52, 0.36, 0.4])
        _hysteresis_lines(inset, table, lw=0.7)
        inset.set_ylim(0, 1.05 * p.max())
        inset.add_patch(plt.Rectangle((lo - pad, 0), hi - lo + 2 * pad, 1.05 * p.max(),
                                      fill=False, ls=":", color="0.3"))
        inset.set_title("all legs, from the loose start", fontsize=7)
        inset.tick_params(labelsize=6)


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
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=2,
                  fontsize=7, frameon=False)
    _frame_packing(ax, particles, title)


def _frame_packing(ax, particles: dict, title: str) -> None:
    """Axes to scale around the packing between the bottom and top walls (types 3, 4; the
    side walls reach higher), without a frame."""
    xy = np.column_stack([particles["x"], particles["y"]])
    rows = np.isin(particles["type"], (3, 4)) | (particles["type"] < 3)
    ax.set_aspect("equal")
    ax.set_xlim(xy[:, 0].min() - 1, xy[:, 0].max() + 1)
    ax.set_ylim(xy[rows, 1].min() - 1, xy[rows, 1].max() + 1)
    ax.set_axis_off()
    ax.set_title(title, fontsize=9)


def draw_avalanche(ax, particles: dict, length: float, title: str = "") -> None:
    """An avalanche: the disks at the end of its step coloured by their non-affine
    displacement (log scale from ``length``, the threshold that counts a disk as moved), and
    arrows of it from where the moved disks started (magnified where all are short)."""
    from matplotlib.colors import LogNorm

    xy = np.column_stack([particles["x"], particles["y"]])
    r = particles["radius"]
    wall = particles["type"] >= 3
    d = np.column_stack([particles["dxna"], particles["dyna"]])
    mag = np.hypot(d[:, 0], d[:, 1])
    norm = LogNorm(vmin=length, vmax=max(float(mag.max()), 10 * length))
    cmap = plt.get_cmap("magma_r")
    colours = np.where(wall[:, None], (0.35, 0.35, 0.35, 1.0),
                       np.where((mag > length)[:, None], cmap(norm(np.maximum(mag, length))),
                                (0.93, 0.93, 0.93, 1.0)))
    ax.add_collection(PatchCollection([Circle(p, rad) for p, rad in zip(xy, r)],
                                      facecolor=colours, edgecolor="0.6", linewidth=0.2))
    moved = (mag > length) & ~wall
    label = "non-affine displacement"
    if moved.any():  # from where each disk started, magnified so the longest is 0.5
        gain = max(1.0, 0.5 / float(mag.max()))
        tail = xy - d
        ax.quiver(tail[moved, 0], tail[moved, 1], d[moved, 0], d[moved, 1], angles="xy",
                  scale_units="xy", scale=1.0 / gain, width=0.003, color="tab:cyan")
        label += f" (arrows × {gain:.3g})" if gain > 1 else " (arrows to scale)"
    sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
    ax.figure.colorbar(sm, ax=ax, shrink=0.6, label=label)
    _frame_packing(ax, particles, title)


def bulk_limit(values: np.ndarray, quantile: float = 0.98, room: float = 1.25) -> float:
    """An axis limit from the bulk of ``values``: ``room`` times their ``quantile`` (a few
    outlying steps do not squeeze the rest against an edge)."""
    v = values[np.isfinite(values)]
    if not len(v):
        return 1.0
    top = float(np.quantile(v, quantile)) * room
    return top if top > 0 else float(v.max()) or 1.0


def mark_beyond(ax, x: np.ndarray, y: np.ndarray, xmax: float | None = None,
                ymax: float | None = None) -> int:
    """Points beyond the axes' ``xmax`` (``ymax``) drawn on that edge as open arrowheads,
    with their count; returns it."""
    out = np.zeros(len(x), bool)
    if xmax is not None:
        out |= x > xmax
    if ymax is not None:
        out |= y > ymax
    k = int(out.sum())
    if k:  # on the edge they passed, inside the axes along the other direction
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        ex = np.clip(x[out], x0, xmax if xmax is not None else x1)
        ey = np.clip(y[out], y0, ymax if ymax is not None else y1)
        marker = ">" if xmax is not None and np.all(x[out] > xmax) else "^"
        ax.plot(ex, ey, marker, ms=5, mfc="none", color="0.3", clip_on=False)
        ax.text(0.98, 0.02, f"{plural(k, 'step')} beyond the axes (open marks)",
                transform=ax.transAxes, ha="right", va="bottom", fontsize=7, color="0.3")
    return k


def draw_mobilized(ax, legs: list[dict]) -> None:
    fracs = [leg["mobilized"] / np.maximum(leg["contacts"], 1) for leg in legs]
    for leg, frac in zip(legs, fracs):
        ax.plot(leg["pressure"], frac, ".", ms=3, color=DECOMPRESS)
    log_axis(ax, "x")
    top = bulk_limit(np.concatenate(fracs)) if fracs else 1.0
    ax.set_ylim(0, top)
    mark_beyond(ax, np.concatenate([leg["pressure"] for leg in legs]), np.concatenate(fracs),
                ymax=top)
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
    right = bulk_limit(nm)
    line = np.linspace(0, right, 10)
    ax.plot(line, 3 + line, "--", color="tab:green", label="Z = d + 1 + 2 n_m / d")
    ax.set_xlim(0, right)
    ax.xaxis.set_major_locator(MaxNLocator(4))
    lo, hi = np.quantile(z, [0.01, 0.99]) if len(z) else (3.0, 4.0)
    pad = 0.15 * (hi - lo or 0.1)
    ax.set_ylim(lo - pad, hi + pad)
    if 3 + right < lo - pad:  # the line lies below the packings' Z: say so on the axes
        ax.text(0.02, 0.03, f"the line lies below (Z ≤ {3 + right:.3g} here)",
                transform=ax.transAxes, fontsize=7, color="tab:green")
    mark_beyond(ax, nm, z, xmax=right)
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
