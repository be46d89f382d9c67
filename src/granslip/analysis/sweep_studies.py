"""The studies a sweep report adds when its points make one: the quasistatic limit (points
that differ in the step fraction), the step schedule (points with more than one kind of
step) and the avalanches of the quasistatic path (points that recorded them). Each returns
its results, figures and HTML (and a markdown table for the docs), or None."""

from __future__ import annotations

import html
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from granslip.analysis import html as hx
from granslip.analysis.sweep_figures import groups, legend


def schedule_study(points) -> dict | None:
    """The schedule test (`granslip.analysis.schedules`), for a sweep whose points
    decompress with more than one kind of step."""
    from granslip.analysis.schedules import ScheduleStudy

    if len({a.cfg.protocol.decompress_step for _, a, _ in points}) < 2:
        return None
    st = ScheduleStudy().compute([(name, a) for name, a, _ in points])
    figs = {}
    for law, n in st.groups:
        fig, ax = plt.subplots(figsize=(6, 4.2))
        st.draw(ax, law, n)
        figs[f"schedules_{law}_{n}"] = fig
    head, rows = st.table()
    chead, crows = st.convergence_table()
    shead, srows = st.sliding_table()
    text = ("<h2>The step schedule and the exponent of N_s/C</h2><p>Per point: N_s/C (slips "
            "of the leg from Pmax down to P over its steps C) with 95 % bootstrap intervals "
            "over legs; x and A of the paper's fit N_s/C = A [1 - (P/Pmax)^x] over the whole "
            "leg (x may be zero or negative: see SignedPowerLawFit); psi of P ~ (strain - "
            "end)^psi and gamma of the slips of a step ~ P^gamma, each fitted per leg for "
            f"{_window_html()}; the exponent the schedule predicts from them; and x fitted "
            "with a free offset over the window where psi and gamma are measured.</p>"
            + hx.table(head, rows) + "<h3>Convergence in the step</h3>"
            + hx.table(chead, crows) + "<h3>The sliding population at the steps' ends</h3>"
            + hx.table(shead, srows))
    return {"results": st.results(), "figures": figs, "html": text,
            "markdown": st.table_markdown()}


MIN_PACKINGS = 4  # for intervals over packings in the avalanche study


def avalanche_study(sweep_dir: Path, points) -> dict | None:
    """The avalanches of the quasistatic path (`granslip.analysis.avalanches`), for the
    points that recorded them (relative steps, avalanches.csv)."""
    from granslip.analysis.avalanche_snapshots import core_size, largest_avalanche
    from granslip.analysis.avalanches import AvalancheStudy
    from granslip.analysis.figures import draw_avalanche

    chosen = [(name, sweep_dir / "points" / name, a) for name, a, _ in points
              if a.cfg.protocol.decompress_step in ("overlap", "pressure")
              and (sweep_dir / "points" / name / "avalanches.csv").exists()]
    if not chosen:
        return None
    st = AvalancheStudy().compute(chosen)
    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(15, 4))
    st.draw(ax1, ax2, ax3)
    head, rows = st.table()
    text = ("<h2>Avalanches of the quasistatic path</h2><p>An avalanche is a decompression "
            "step whose overlap change stayed beyond its band after the refinements (the "
            "path jumped); per point, with 95 % bootstrap intervals over legs: avalanches "
            "per leg, their rate per unit ln P by band of P/Pmax at the onset, the exponent "
            "τ of the distribution of their sizes s (participation numbers of the non-affine "
            "field), those that moved a disk beyond slips.avalanche_length, the largest (and "
            "the most disks one moved beyond it), "
            "d_s of s ~ R^d_s (R: the extent, the radius of gyration weighted as the "
            "participation number), ν from ξ(P) ~ P^(-ν/ψ), the theory's x = ν (2 - d_s)/ψ "
            "and the measured x of N_aval(P), the sizes summed from Pmax down to P. A step "
            "detects an avalanche whose own drop of the total overlap, in disks' worth "
            "(N times the relative drop), passes N (1 + band - 2^-refinements) η: its "
            "resolution, which grows with N at a fixed η; two points are compared above "
            "the coarser resolution (the convergence and scaling tables).</p>"
            + hx.table(head, rows))
    figs = {"avalanches_of_the_path": fig}
    found = [(name, a, f) for name, d, a in chosen
             if (f := largest_avalanche(d, a.cfg.protocol.discard_cycles))]
    found = [f for f in found if core_size(f[2][0]) > 0]
    if found:  # where a physicist would rather look than read
        name, a, (row, part) = max(found, key=lambda t: core_size(t[2][0]))
        fig, ax = plt.subplots(figsize=(6, 8))
        draw_avalanche(ax, part, a.cfg.slips.avalanche_length,
                       f"{name}: the largest avalanche, participation "
                       f"{core_size(row):.3g}\n({int(row['grains'])} disks moved) at "
                       f"P = {row['p_start']:.3g} → {row['pressure']:.3g}")
        figs["avalanche_largest"] = fig
    results, markdown = st.results(), st.table_markdown()
    # legs of one packing are not independent: where there are packings enough to resample,
    # the same study with intervals over packings beside the one over legs
    several = [c for c in chosen if len(set(c[2].cfg.seeds)) >= MIN_PACKINGS]
    if several:
        sp = AvalancheStudy(resample="packings").compute(several)
        results["over_packings"] = sp.results()
        markdown += (f"\nIntervals over packings (points with at least {MIN_PACKINGS}; each "
                     "resample draws packings with all their legs):\n\n" + sp.table_markdown())
        text += (f"<h3>Intervals over packings</h3><p>The same, for the points with at least "
                 f"{MIN_PACKINGS} packings, resampling packings (each with all its legs) "
                 "instead of legs: the legs of one packing share its structure.</p>"
                 + hx.table(*sp.table()))
    # a jump that moved no disk by slips.avalanche_length is a relaxation's lag released
    sr = AvalancheStudy(rearranging=True).compute(chosen)
    results["rearranging"] = sr.results()
    markdown += ("\nRearranging avalanches only (a free disk moved non-affinely by at least "
                 "slips.avalanche_length):\n\n" + sr.table_markdown())
    text += ("<h3>Rearranging avalanches</h3><p>The same, for the avalanches that moved a "
             "free disk non-affinely by at least slips.avalanche_length: a jump that moved "
             "none released what the relaxation had lagged, no rearrangement (as the event "
             "stepper's dynamics that only finish a corrector).</p>" + hx.table(*sr.table()))
    # a step may hold several rearranging cores: the same study with one avalanche per core
    cored = [c for c in chosen if (c[1] / "cores.csv").exists()]
    if cored:
        sc = AvalancheStudy(size="cores").compute(cored)
        results["per_core"] = sc.results()
        fig, axes = plt.subplots(1, 3, figsize=(15, 4))
        sc.draw(*axes)
        figs["avalanches_per_core"] = fig
        markdown += ("\nOne avalanche per rearranging core (cores.csv: a step's connected "
                     "sets of disks of large D2min; size s: its disks, extent R: their "
                     "radius of gyration):\n\n" + sc.table_markdown())
        text += ("<h3>One avalanche per core</h3><p>The same, counting each rearranging core "
                 "of a step as one avalanche (cores.csv: the connected sets of disks whose "
                 "D2min, the residual of the best local affine map of the step's "
                 "displacements, is at least slips.core_threshold of the step's largest, "
                 "each holding the disks above that share of its own largest). Its size s is "
                 "its disks, its extent R their radius of gyration; sizes start at "
                 "slips.core_disks.</p>" + hx.table(*sc.table()))
    return {"results": results, "figures": figs, "html": text, "markdown": markdown}


def _window_html() -> str:
    from granslip.analysis.quasistatic import WINDOW

    return f"{WINDOW[0]:g} &lt; P/Pmax &lt; {WINDOW[1]:g}"


def quasistatic_study(points) -> dict | None:
    """The quasistatic-limit study: points that differ in the decompression step only,
    grouped by law, N, damping and stepper; every step fraction of a group on one figure,
    and the convergence of each slip measure as the step shrinks."""
    from granslip.analysis import figures as fg
    from granslip.analysis import quasistatic as qs

    if not any(a.cfg.protocol.decompress_step != "strain" for _, a, _ in points):
        return None

    def key(a):
        c = a.cfg
        return (c.contact.model, c.system.n, c.relax.viscous, c.protocol.stepper)

    def eta(a):
        if a.cfg.protocol.decompress_step == "overlap":
            return a.cfg.protocol.step_fraction
        changes = np.concatenate([leg["overlap_change"] for leg in a.legs])
        return float(np.median(changes[changes > 0]))  # the uniform step's own

    results, figs, parts = [], {}, []
    for gk, grp in sorted(groups(points, key).items(), key=lambda kv: str(kv[0])):
        grp = sorted(grp, key=lambda item: -eta(item[1]))
        rows = []
        fig, axes = fg.figure(8, 4.6, 3.6)
        cmap = plt.get_cmap("viridis")
        for k, (name, a, _) in enumerate(grp):
            legs = a.legs
            e = eta(a)
            uniform = a.cfg.protocol.decompress_step == "strain"
            label = f"uniform ({e:.2g})" if uniform else f"eta = {e:g}"
            colour = "tab:red" if uniform else cmap(k / max(len(grp) - 1, 1))
            fg.draw_slipped_fraction(axes[0], legs, label=label, color=colour)
            axes[1].plot(a.curve.pressure, a.curve.ns, color=colour, label=label)
            for ax, measure in zip(axes[2:], ("contacts", "new", "moved", "repeated",
                                              "slip_distance", "friction_work")):
                pc, rate = qs.rate_per_ln_overlap(legs, measure)
                ax.plot(pc, rate, "o-", ms=3, color=colour, label=label)
                ax.set_title(f"{measure} per unit ln(overlap)", fontsize=9)
            row = {"point": name, "eta": e, "uniform": uniform, "legs": len(legs),
                   "steps_per_leg": float(np.mean([leg["steps"] for leg in legs])),
                   "slipped_fraction_median": float(np.median(np.concatenate(
                       [leg["slipped_fraction"][qs._in_window(leg, qs.WINDOW)]
                        for leg in legs]))),
                   "slipped_fraction_max": qs.slipped_fraction_in_window(legs),
                   "cpu_seconds": a.cpu_seconds,
                   "psi": a.exponents["psi"], "psi_ci95": a.exponents["psi_ci95_bootstrap"],
                   "measures": {}}
            for measure in qs.MEASURES:
                half = qs.mean_interval(qs.leg_totals(legs, measure, 0.5))
                end = qs.mean_interval(qs.leg_totals(legs, measure))
                row["measures"][measure] = {"N_s_half": half, "N_s_end": end,
                                            **qs.measure_fit(legs, measure, 100)}
            # the paper's quantity: the count of a whole leg over its number of steps C
            row["ns_over_c"] = qs.ns_over_c(legs)
            rows.append(row)
        for ax in axes[1:]:
            fg.log_axis(ax, "xy" if ax is not axes[1] else "x")
        axes[1].set_xlabel("pressure $P$")
        axes[1].set_ylabel(r"$\mathcal{N}_s$ (contacts)")
        for ax in axes[2:]:
            ax.set_xlabel("pressure $P$")
        legend(axes[0], 6)
        fig.suptitle(f"{gk[0]}, N = {gk[1]}, viscous = {gk[2]}, {gk[3]} stepper", fontsize=10)
        fig.tight_layout()
        fname = f"quasistatic_{gk[0]}_{gk[1]}_{gk[2]}_{gk[3]}"
        figs[fname] = fig
        steps = [r for r in rows if not r["uniform"]]
        summary = {"group": list(gk), "rows": rows, "convergence": {}}
        if len(steps) >= 2:
            small, smaller = steps[-2], steps[-1]
            for measure in qs.MEASURES:
                ms, mt = small["measures"][measure], smaller["measures"][measure]
                summary["convergence"][measure] = {
                    "etas": [small["eta"], smaller["eta"]],
                    "separation_half": qs.separation(ms["N_s_half"], mt["N_s_half"]),
                    "separation_end": qs.separation(ms["N_s_end"], mt["N_s_end"]),
                    "beta_end": qs.step_scaling([r["eta"] for r in steps],
                                                [r["measures"][measure]["N_s_end"][0]
                                                 for r in steps]),
                }
            summary["convergence"]["contacts per step (N_s/C)"] = {
                "etas": [small["eta"], smaller["eta"]], "separation_half": None,
                "separation_end": qs.separation(small["ns_over_c"], smaller["ns_over_c"]),
                "beta_end": qs.step_scaling([r["eta"] for r in steps],
                                            [r["ns_over_c"][0] for r in steps])}
        results.append(summary)
        parts.append(_study_html(summary))
    html_text = ("<h2>The quasistatic limit</h2><p>Per point: legs, steps per leg, the slipped "
                 "fraction per step for 0.05 &lt; P/Pmax &lt; 0.9 (median, max), N_s of each "
                 "measure at P/Pmax = 0.5 and at the end with 95 % bootstrap intervals over "
                 "legs, x of N_s(P), x_loc of dN_s/dln P ~ P^x_loc and psi and gamma "
                 "(x_loc = 1/psi + gamma), CPU time. "
                 "Convergence: the two smallest step fractions' N_s in units of their "
                 "combined interval half-width (below 1: the same at 95 %), and beta of "
                 "N_s(end) ~ eta^beta over the step fractions (0: a limit; -1: the measure "
                 "counts steps).</p>" + "".join(parts))
    return {"results": results, "figures": figs, "html": html_text}


def _study_html(summary) -> str:
    def ci(v):
        return "n/a" if v is None else f"[{v[0]:.4g}, {v[1]:.4g}]"

    head = ("<tr><th>point</th><th>eta</th><th>legs</th><th>steps/leg</th>"
            "<th>slipped frac (med, max)</th><th>N_s(0.5)</th><th>N_s(end)</th>"
            "<th>N_s(end)/C</th><th>x</th>"
            "<th>x_loc</th><th>psi</th><th>gamma</th><th>CPU s</th></tr>")
    body = ""
    for r in summary["rows"]:
        m = r["measures"]["contacts"]
        body += (f"<tr><td>{html.escape(r['point'])}</td><td>{r['eta']:.3g}</td>"
                 f"<td>{r['legs']}</td><td>{r['steps_per_leg']:.0f}</td>"
                 f"<td>{r['slipped_fraction_median']:.3f}, {r['slipped_fraction_max']:.3f}</td>"
                 f"<td>{m['N_s_half'][0]:.4g} {ci(m['N_s_half'][1])}</td>"
                 f"<td>{m['N_s_end'][0]:.4g} {ci(m['N_s_end'][1])}</td>"
                 f"<td>{r['ns_over_c'][0]:.4g} {ci(r['ns_over_c'][1])}</td>"
                 f"<td>{hx.num(m['x'])} {ci(m['x_ci95_bootstrap'])}</td>"
                 f"<td>{hx.num(m['x_local'])} {ci(m['x_local_ci95_bootstrap'])}</td>"
                 f"<td>{hx.num(r['psi'])} {ci(r['psi_ci95'])}</td>"
                 f"<td>{hx.num(m['gamma'])} {ci(m['gamma_ci95_bootstrap'])}</td>"
                 f"<td>{r['cpu_seconds']:.0f}</td></tr>")
    conv = "".join(
        f"<tr><td>{k}</td><td>{v['etas']}</td><td>{hx.num(v['separation_half'])}</td>"
        f"<td>{hx.num(v['separation_end'])}</td><td>{hx.num(v['beta_end'])}</td></tr>"
        for k, v in summary["convergence"].items())
    g = summary["group"]
    return (f"<h3>{html.escape(str(g[0]))}, N = {g[1]}, viscous = {g[2]}, {g[3]} "
            f"stepper</h3><table>{head}{body}</table><table><tr><th>measure</th>"
            f"<th>two smallest eta</th><th>separation at 0.5</th><th>at the end</th>"
            f"<th>beta</th></tr>{conv}</table><p>{html.escape(_verdict(summary))}</p>")


def _verdict(summary) -> str:
    """What the convergence table says, in words."""
    conv = summary["convergence"]
    if not conv:
        return "Fewer than two step fractions: no convergence to judge."
    steps = [r for r in summary["rows"] if not r["uniform"]]
    last = steps[-1]["measures"]
    repeated = last["repeated"]["N_s_end"][0] / max(last["contacts"]["N_s_end"][0], 1e-300)
    limit = [m for m, v in conv.items() if v["separation_end"] is not None
             and v["separation_end"] < 2 and v["beta_end"] is not None
             and abs(v["beta_end"]) < 0.2]
    grows = [f"{m} (eta^{v['beta_end']:.2f})" for m, v in conv.items()
             if v["beta_end"] is not None and v["beta_end"] < -0.5]
    per_step = conv.get("contacts per step (N_s/C)")
    text = []
    if limit:
        text.append("Not distinguished from step-independent (the two smallest step "
                    "fractions within 2 combined half-widths, |beta| < 0.2; an unpaired test "
                    "on the same packings, weak): " + ", ".join(limit) + ".")
    if grows:
        text.append("No limit: " + ", ".join(grows) + " keep growing as the step shrinks, "
                    f"nearly as 1/eta; {100 * repeated:.0f} % of the contacts that slipped in "
                    "a step at the smallest eta had slipped in the step before, so these "
                    "counts count sliding that continues from step to step, not new events.")
    if per_step and per_step["beta_end"] is not None:
        sep = per_step["separation_end"]
        text.append(f"The paper's quantity, N_s/C (slipped contacts per step), goes as "
                    f"eta^{per_step['beta_end']:.2f} and its two smallest eta lie "
                    f"{hx.num(sep)} combined half-widths apart: "
                    + ("the unpaired test (weak) does not tell them apart"
                       if sep is not None and sep < 2 else "it is still moving")
                    + " (a quarter to a third of the contacts slide in every step as the "
                    "packing unloads, so N_s/C is a strain average of the sliding "
                    "population).")
    return " ".join(text) or ("No measure is step-independent by the unpaired test and none "
                              "grows as 1/eta.")
