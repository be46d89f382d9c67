"""The sweep report's figures, one function each: the amplitude against N and Pmax, the
exponent against friction and the strain step, the collapse, and the slip clusters. Each
takes the analysed points ``(name, Analysis, cluster_summary)`` and returns its figure and its
entry of results.json."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from granslip.analysis.fit import theory_exponent
from granslip.analysis.scaling import ClusterTally, power_fit


def groups(points, key) -> dict:
    """The points grouped by ``key(analysis)``."""
    out: dict = {}
    for name, a, cl in points:
        out.setdefault(key(a), []).append((name, a, cl))
    return out


def legend(ax, fontsize) -> None:
    if ax.get_legend_handles_labels()[0]:  # an empty panel (nothing varied) has none
        ax.legend(frameon=False, fontsize=fontsize)


def amplitude_against_n(points):
    """A against N at fixed (law, mu, Pmax target, strain step); theory A ~ N."""
    def fixed_pmax(a):
        return (a.cfg.contact.model, a.cfg.contact.xmu, a.cfg.protocol.p_max,
                a.cfg.protocol.decompress_strain_step)

    fig, ax = plt.subplots(figsize=(5, 4))
    fits = []
    for key, grp in groups(points, fixed_pmax).items():
        ns = [a.cfg.system.n for _, a, _ in grp]
        amp = [a.results["fit"]["A_over_C"] for _, a, _ in grp]
        if len(set(ns)) < 2:
            continue
        fit = power_fit(ns, amp)
        fits.append({"group": list(key), **fit})
        ax.loglog(ns, amp, "o", label=f"{key[0]}, Pmax={key[2]}: A ~ N^{fit['slope']:.2f}")
        nn = np.geomspace(min(ns), max(ns), 20)
        ax.loglog(nn, fit["prefactor"] * nn ** fit["slope"], "-", color="0.5")
    ax.set_xlabel("N")
    ax.set_ylabel("A (fit of N_s/C)")
    ax.set_title("amplitude against system size (theory: A ~ N)", fontsize=9)
    legend(ax, 7)
    return fig, fits


def amplitude_against_pmax(points):
    """A against Pmax at fixed N. C (steps per leg) grows with Pmax at a fixed strain step,
    so A of N_s/C and A of N_s itself scale differently with Pmax: both are reported."""
    def fixed_n(a):
        return (a.cfg.contact.model, a.cfg.contact.xmu, a.cfg.system.n,
                a.cfg.protocol.decompress_strain_step)

    fig, ax = plt.subplots(figsize=(5, 4))
    fits = []
    for key, grp in groups(points, fixed_n).items():
        pm = [a.curve.p_max / a.cfg.contact.law().p0 for _, a, _ in grp]
        amp = [a.results["fit"]["A_over_C"] for _, a, _ in grp]
        amp_ns = [a.fit.a for _, a, _ in grp]
        xs = [a.fit.x for _, a, _ in grp]
        if len(set(np.round(pm, 12))) < 2:
            continue
        fit = power_fit(pm, amp)
        fit_ns = power_fit(pm, amp_ns)
        fits.append({"group": list(key), **fit, "slope_of_A_of_Ns": fit_ns["slope"],
                     "x_of_pressure_fits": float(np.mean(xs))})
        ax.loglog(pm, amp, "s", label=f"N={key[2]}, A of N_s/C: Pmax^{fit['slope']:.2f}")
        ax.loglog(pm, amp_ns, "^", label=f"N={key[2]}, A of N_s: Pmax^{fit_ns['slope']:.2f} "
                                         f"(x = {np.mean(xs):.2f})")
    ax.set_xlabel("Pmax / P0")
    ax.set_ylabel("amplitude A")
    ax.set_title("amplitude against Pmax (theory: A ~ Pmax^x)", fontsize=9)
    legend(ax, 7)
    return fig, fits


def exponent_against_friction(points):
    """x against mu, by contact law (the theory's x dashed), and against the strain step."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9, 4))
    for model in sorted({a.cfg.contact.model for _, a, _ in points}):
        mine = [a for _, a, _ in points if a.cfg.contact.model == model]
        mu, x, ci = zip(*[(a.cfg.contact.xmu, a.fit.x, a.fit.x_boot_ci) for a in mine])
        err = np.array([[max(xx - c[0], 0.0), max(c[1] - xx, 0.0)] if c is not None
                        else [0, 0] for xx, c in zip(x, ci)]).T
        ax.errorbar(mu, x, yerr=err, fmt="o", label=model)
        ax.axhline(theory_exponent(mine[0].cfg.contact.law().alpha), ls="--", color="0.5")
        ax2.semilogx([a.cfg.protocol.decompress_strain_step for a in mine],
                     [a.fit.x for a in mine], "o", label=model)
    ax.set_xlabel(r"$\mu$")
    ax.set_ylabel("x")
    legend(ax, 8)
    ax.set_title("exponent against friction (dashed: theory)", fontsize=9)
    ax2.set_xlabel("decompression strain step")
    ax2.set_ylabel("x")
    ax2.set_title("exponent against the strain step", fontsize=9)
    return fig, None


def strain_step_fits(points) -> list[dict]:
    """How the slip count of a leg depends on the decompression strain step (no figure)."""
    def fixed_but_step(a):
        return (a.cfg.contact.model, a.cfg.contact.xmu, a.cfg.system.n, a.cfg.protocol.p_max)

    out = []
    for key, grp in groups(points, fixed_but_step).items():
        steps = [a.cfg.protocol.decompress_strain_step for _, a, _ in grp]
        if len(set(steps)) < 2:
            continue
        total = [float(a.curve.ns[0]) for _, a, _ in grp]  # N_s from Pmax down to the end
        per_c = [t / a.curve.c for t, (_, a, _) in zip(total, grp)]
        out.append({
            "group": list(key), "strain_steps": steps, "N_s_total": total,
            "N_s_over_C": per_c, "x": [a.fit.x for _, a, _ in grp],
            "N_s_total_vs_step": power_fit(steps, total, bootstrap=0),
            "N_s_over_C_vs_step": power_fit(steps, per_c, bootstrap=0)})
    return out


def collapse(points):
    """N_s / (C N (Pmax/P0)^x) against P/Pmax with the theory's x: the theory's collapse."""
    fig, ax = plt.subplots(figsize=(5, 4))
    for name, a, _ in points:
        pm = a.curve.p_max / a.cfg.contact.law().p0
        ax.plot(a.curve.pressure / a.curve.p_max,
                a.curve.ns / a.curve.c / (a.cfg.system.n * pm ** a.x_theory), label=name)
    ax.set_xlabel("P / Pmax")
    ax.set_ylabel(r"$\mathcal{N}_s / (C\, N\, (P_{max}/P_0)^{x})$, x = theory")
    ax.set_title("data collapse", fontsize=9)
    legend(ax, 6)
    return fig, None


PICTURE_CLUSTERS = 20_000  # a random subset for the mass-extent picture (the fit: power_fit)


def cluster_summary(tally: ClusterTally, p0: float) -> dict:
    """A point's slip-cluster statistics (`scaling.ClusterTally`) and the clusters its
    mass-extent picture shows: all that the report keeps of a table that may be gigabytes."""
    ext = tally.extended()
    big = np.flatnonzero((ext["size"] >= 3) & (ext["rg"] > 0))
    if len(big) > PICTURE_CLUSTERS:
        big = np.random.default_rng(0).choice(big, PICTURE_CLUSTERS, replace=False)
    return {"stats": tally.stats(p0), "rg": ext["rg"][big], "size": ext["size"][big]}


def slip_clusters(points):
    """The slip clusters of the steps: size distribution, mass-extent relation (d_s) and
    the size-weighted extent xi(P) (zeta), from each point's `cluster_summary`."""
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(12, 3.8))
    stats = []
    for name, a, cl in points:
        if not cl:
            continue
        av = dict(cl["stats"], point=name, zeta_theory=1.0 / a.cfg.contact.law().alpha)
        stats.append(av)
        h = av["size_hist"]
        e = np.array(h["edges"], float)
        c = np.array(h["counts"], float)
        ok = c > 0
        a1.loglog(np.sqrt(e[1:] * e[:-1])[ok], (c / np.diff(e))[ok], "o-", ms=3, label=name)
        a2.loglog(cl["rg"], cl["size"], ".", ms=2, alpha=0.4, rasterized=True)
        if "xi" in av:
            a3.loglog(av["xi_pressure"], av["xi"], "o-", ms=3,
                      label=f"{name}: zeta = {av['zeta']['zeta']:.2f}")
    if stats:
        rg = np.geomspace(0.5, 20, 10)
        a2.loglog(rg, 2 * rg, "--", color="k", label="d_s = 1")
        a2.loglog(rg, 2 * rg ** 2, ":", color="k", label="d_s = 2")
    a1.set_xlabel("cluster size (slipped contacts)")
    a1.set_ylabel("clusters per unit size")
    legend(a1, 6)
    a2.set_xlabel("radius of gyration $R_g$")
    a2.set_ylabel("size")
    legend(a2, 7)
    a2.set_title("mass-extent relation", fontsize=9)
    a3.set_xlabel("P")
    a3.set_ylabel(r"$\xi$ = size-weighted mean $R_g$")
    legend(a3, 6)
    fig.tight_layout()
    return fig, stats
