"""The combined report of a sweep: scaling of the amplitude and exponent, collapse, and slip
avalanches, beside the theory."""

from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from granslip.analysis.fit import theory_exponent
from granslip.analysis.report import Analysis
from granslip.analysis.scaling import avalanche_stats, power_fit
from granslip.io.lammps import atomic_write_text
from granslip.io.rundir import read_table


def _points(sweep_dir: Path, bootstrap: int):
    """The analysed points, and the points left out with the reason (unfinished, or an
    analysis that failed): the report lists those rather than dropping them silently."""
    out, left_out = [], []
    for d in sorted((sweep_dir / "points").iterdir()):
        if not (d / "steps.csv").exists():
            left_out.append((d.name, "no joined step table (the point did not finish)"))
            continue
        try:
            a = Analysis([d], bootstrap=bootstrap).compute()
        except ValueError as exc:
            left_out.append((d.name, f"not analysed: {exc}"))
            continue
        cl = read_table(d / "clusters.csv") if (d / "clusters.csv").exists() else {}
        if cl:
            keep = cl["cycle"] >= a.cfg.protocol.discard_cycles
            cl = {k: v[keep] for k, v in cl.items()}
        out.append((d.name, a, cl))
    return out, left_out


def _groups(points, key):
    groups: dict = {}
    for name, a, cl in points:
        groups.setdefault(key(a), []).append((name, a, cl))
    return groups


def sweep_report(sweep_dir, out=None, bootstrap: int = 100) -> Path:
    sweep_dir = Path(sweep_dir)
    out = Path(out) if out else sweep_dir / "report"
    out.mkdir(parents=True, exist_ok=True)
    points, left_out = _points(sweep_dir, bootstrap)
    if not points:
        reasons = "; ".join(f"{n}: {why}" for n, why in left_out)
        raise ValueError(f"{sweep_dir}: no finished sweep points with measured legs"
                         + (f" ({reasons})" if reasons else ""))
    rows = []
    for name, a, _ in points:
        r = a.results
        rows.append({"point": name, "N": r["N"], "model": r["contact_model"], "mu": r["mu"],
                     "p_max": r["P_max"], "legs": r["legs"], "C": r["C"],
                     "x": r["fit"]["x"], "x_ci95_bootstrap": r["fit"]["x_ci95_bootstrap"],
                     "A_over_C": r["fit"]["A_over_C"], "x_theory": r["theory"]["x"],
                     "decompress_strain_step": a.cfg.protocol.decompress_strain_step,
                     "relax_method": a.cfg.relax.method, "force_tol": a.cfg.relax.force_tol})
    figs, results = {}, {"points": rows, "left_out": [{"point": n, "reason": why}
                                                   for n, why in left_out]}

    # A against N at fixed (model, mu, Pmax target, strain step)
    def fixed_pmax(a):
        return (a.cfg.contact.model, a.cfg.contact.xmu, a.cfg.protocol.p_max,
                a.cfg.protocol.decompress_strain_step)

    fig, ax = plt.subplots(figsize=(5, 4))
    results["A_vs_N"] = []
    for key, grp in _groups(points, fixed_pmax).items():
        ns = [a.cfg.system.n for _, a, _ in grp]
        amp = [a.results["fit"]["A_over_C"] for _, a, _ in grp]
        if len(set(ns)) < 2:
            continue
        fit = power_fit(ns, amp)
        results["A_vs_N"].append({"group": list(key), **fit})
        ax.loglog(ns, amp, "o", label=f"{key[0]}, Pmax={key[2]}: A ~ N^{fit['slope']:.2f}")
        nn = np.geomspace(min(ns), max(ns), 20)
        ax.loglog(nn, fit["prefactor"] * nn ** fit["slope"], "-", color="0.5")
    ax.set_xlabel("N")
    ax.set_ylabel("A (fit of N_s/C)")
    ax.set_title("amplitude against system size (theory: A ~ N)", fontsize=9)
    _legend(ax, 7)
    figs["A_vs_N"] = fig

    # A against Pmax at fixed N
    def fixed_n(a):
        return (a.cfg.contact.model, a.cfg.contact.xmu, a.cfg.system.n,
                a.cfg.protocol.decompress_strain_step)

    # C (steps per leg) grows with Pmax at a fixed strain step, so A of N_s/C and A of N_s
    # itself scale differently with Pmax: both are reported
    fig, ax = plt.subplots(figsize=(5, 4))
    results["A_vs_Pmax"] = []
    for key, grp in _groups(points, fixed_n).items():
        pm = [a.curve.p_max / a.cfg.contact.law().p0 for _, a, _ in grp]
        amp = [a.results["fit"]["A_over_C"] for _, a, _ in grp]
        amp_ns = [a.fit.a for _, a, _ in grp]
        xs = [a.fit.x for _, a, _ in grp]
        if len(set(np.round(pm, 12))) < 2:
            continue
        fit = power_fit(pm, amp)
        fit_ns = power_fit(pm, amp_ns)
        results["A_vs_Pmax"].append({"group": list(key), **fit,
                                     "slope_of_A_of_Ns": fit_ns["slope"],
                                     "x_of_pressure_fits": float(np.mean(xs))})
        ax.loglog(pm, amp, "s", label=f"N={key[2]}, A of N_s/C: Pmax^{fit['slope']:.2f}")
        ax.loglog(pm, amp_ns, "^", label=f"N={key[2]}, A of N_s: Pmax^{fit_ns['slope']:.2f} "
                                         f"(x = {np.mean(xs):.2f})")
    ax.set_xlabel("Pmax / P0")
    ax.set_ylabel("amplitude A")
    ax.set_title("amplitude against Pmax (theory: A ~ Pmax^x)", fontsize=9)
    _legend(ax, 7)
    figs["A_vs_Pmax"] = fig

    # x against mu, by contact law; and against the strain step
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9, 4))
    for model in sorted({a.cfg.contact.model for _, a, _ in points}):
        sel = [(a.cfg.contact.xmu, a.fit.x, a.fit.x_boot_ci) for _, a, _ in points
               if a.cfg.contact.model == model]
        mu, x, ci = zip(*sel)
        err = np.array([[max(xx - c[0], 0.0), max(c[1] - xx, 0.0)] if c is not None
                        else [0, 0] for xx, c in zip(x, ci)]).T
        ax.errorbar(mu, x, yerr=err, fmt="o", label=model)
        ax.axhline(theory_exponent(1.5 if model == "hertz" else 1.0), ls="--", color="0.5")
        st = [(a.cfg.protocol.decompress_strain_step, a.fit.x) for _, a, _ in points
              if a.cfg.contact.model == model]
        ax2.semilogx(*zip(*st), "o", label=model)
    ax.set_xlabel(r"$\mu$")
    ax.set_ylabel("x")
    _legend(ax, 8)
    ax.set_title("exponent against friction (dashed: theory)", fontsize=9)
    ax2.set_xlabel("decompression strain step")
    ax2.set_ylabel("x")
    ax2.set_title("exponent against the strain step", fontsize=9)
    figs["x_vs_mu"] = fig

    # the quasistatic limit: how the slip count depends on the decompression strain step
    def fixed_but_step(a):
        return (a.cfg.contact.model, a.cfg.contact.xmu, a.cfg.system.n, a.cfg.protocol.p_max)

    results["strain_step"] = []
    for key, grp in _groups(points, fixed_but_step).items():
        steps = [a.cfg.protocol.decompress_strain_step for _, a, _ in grp]
        if len(set(steps)) < 2:
            continue
        total = [float(a.curve.ns[0]) for _, a, _ in grp]  # N_s from Pmax down to the end
        per_c = [t / a.curve.c for t, (_, a, _) in zip(total, grp)]
        results["strain_step"].append({
            "group": list(key), "strain_steps": steps, "N_s_total": total,
            "N_s_over_C": per_c, "x": [a.fit.x for _, a, _ in grp],
            "N_s_total_vs_step": power_fit(steps, total, bootstrap=0),
            "N_s_over_C_vs_step": power_fit(steps, per_c, bootstrap=0)})

    # collapse
    fig, ax = plt.subplots(figsize=(5, 4))
    for name, a, _ in points:
        x_th = a.x_theory
        pm = a.curve.p_max / a.cfg.contact.law().p0
        ax.plot(a.curve.pressure / a.curve.p_max,
                a.curve.ns / a.curve.c / (a.cfg.system.n * pm ** x_th), label=name)
    ax.set_xlabel("P / Pmax")
    ax.set_ylabel(r"$\mathcal{N}_s / (C\, N\, (P_{max}/P_0)^{x})$, x = theory")
    ax.set_title("data collapse", fontsize=9)
    _legend(ax, 6)
    figs["collapse"] = fig

    # avalanches
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(12, 3.8))
    results["avalanches"] = []
    for name, a, cl in points:
        if not cl:
            continue
        av = avalanche_stats(cl, a.cfg.contact.law().p0)
        av["point"] = name
        av["zeta_theory"] = 1.0 / a.cfg.contact.law().alpha
        results["avalanches"].append(av)
        h = av["size_hist"]
        e = np.array(h["edges"], float)
        c = np.array(h["counts"], float)
        ok = c > 0
        a1.loglog(np.sqrt(e[1:] * e[:-1])[ok], (c / np.diff(e))[ok], "o-", ms=3, label=name)
        big = np.flatnonzero((cl["size"] >= 3) & (cl["rg"] > 0))
        if len(big) > 20_000:  # a random subset: the picture, not the fit (power_fit)
            big = np.random.default_rng(0).choice(big, 20_000, replace=False)
        a2.loglog(cl["rg"][big], cl["size"][big], ".", ms=2, alpha=0.4, rasterized=True)
        if "xi" in av:
            a3.loglog(av["xi_pressure"], av["xi"], "o-", ms=3,
                      label=f"{name}: zeta = {av['zeta']['zeta']:.2f}")
    if results["avalanches"]:
        rg = np.geomspace(0.5, 20, 10)
        a2.loglog(rg, 2 * rg, "--", color="k", label="d_s = 1")
        a2.loglog(rg, 2 * rg ** 2, ":", color="k", label="d_s = 2")
    a1.set_xlabel("cluster size (slipped contacts)")
    a1.set_ylabel("clusters per unit size")
    _legend(a1, 6)
    a2.set_xlabel("radius of gyration $R_g$")
    a2.set_ylabel("size")
    _legend(a2, 7)
    a2.set_title("mass-extent relation", fontsize=9)
    a3.set_xlabel("P")
    a3.set_ylabel(r"$\xi$ = size-weighted mean $R_g$")
    _legend(a3, 6)
    fig.tight_layout()
    figs["avalanches"] = fig

    schedules = _schedule_study(points)
    study = None if schedules else _quasistatic_study(points)
    if study:
        results["quasistatic"] = study["results"]
        figs.update(study["figures"])
    if schedules:
        results["schedules"] = schedules["results"]
        figs.update(schedules["figures"])
        atomic_write_text(out / "schedules.md", schedules["markdown"])
    avalanches = _avalanche_study(sweep_dir, points)
    if avalanches:
        results["avalanches_of_the_path"] = avalanches["results"]
        figs.update(avalanches["figures"])
        atomic_write_text(out / "avalanches.md", avalanches["markdown"])

    pngs = {}
    for name, f in figs.items():
        buf = io.BytesIO()
        f.tight_layout()
        f.savefig(buf, format="png", dpi=120)
        (out / f"{name}.png").write_bytes(buf.getvalue())
        f.savefig(out / f"{name}.pdf")
        pngs[name] = base64.b64encode(buf.getvalue()).decode()
        plt.close(f)
    atomic_write_text(out / "results.json", json.dumps(results, indent=2, default=float) + "\n")
    table = "".join(
        "<tr>" + "".join(f"<td>{html.escape(_fmt(r[k]))}</td>" for k in
                         ("point", "N", "model", "mu", "p_max", "legs", "C", "x",
                          "x_ci95_bootstrap", "x_theory", "A_over_C")) + "</tr>" for r in rows)
    imgs = "".join(f"<figure><img src='data:image/png;base64,{b}' alt='{n}'></figure>"
                   for n, b in pngs.items())
    summary = _fits_html(results)
    aval = _avalanches_html(results["avalanches"])
    atomic_write_text(out / "report.html", f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>granslip sweep report</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto}}
td,th{{border:1px solid #bbb;padding:3px 6px}}table{{border-collapse:collapse;font-size:85%}}
img{{max-width:100%}}pre{{background:#f4f4f4;padding:1em;font-size:75%;overflow:auto}}</style>
</head><body><h1>Sweep {html.escape(sweep_dir.name)}</h1>
<table><tr><th>point</th><th>N</th><th>law</th><th>μ</th><th>Pmax</th><th>legs</th><th>C</th>
<th>x</th><th>x 95% (bootstrap)</th><th>x theory</th><th>A (of N_s/C)</th></tr>{table}</table>
<h2>Scaling fits</h2>{summary}
<h2>Slip clusters (d_s: theory 1; ζ: theory ν/ψ)</h2>{aval}
{study["html"] if study else ""}
{schedules["html"] if schedules else ""}
{avalanches["html"] if avalanches else ""}
{_left_out_html(left_out)}
{imgs}</body></html>
""")
    return out / "report.html"


def _schedule_study(points) -> dict | None:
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
            + _html_table(head, rows) + "<h3>Convergence in the step</h3>"
            + _html_table(chead, crows) + "<h3>The sliding population at the steps' ends</h3>"
            + _html_table(shead, srows))
    return {"results": st.results(), "figures": figs, "html": text,
            "markdown": st.table_markdown()}


def _avalanche_study(sweep_dir: Path, points) -> dict | None:
    """The avalanches of the quasistatic path (`granslip.analysis.avalanches`), for the
    points that recorded them (relative steps, avalanches.csv)."""
    from granslip.analysis.avalanches import AvalancheStudy

    chosen = [(name, sweep_dir / "points" / name, a) for name, a, _ in points
              if a.cfg.protocol.decompress_step in ("overlap", "pressure")
              and (sweep_dir / "points" / name / "avalanches.csv").exists()]
    if not chosen:
        return None
    st = AvalancheStudy().compute(chosen)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    st.draw(ax1, ax2)
    head, rows = st.table()
    text = ("<h2>Avalanches of the quasistatic path</h2><p>An avalanche is a decompression "
            "step whose overlap change stayed beyond its band after the refinements (the "
            "path jumped); per point, with 95 % bootstrap intervals over legs: avalanches "
            "per leg, their rate per unit ln P by band of P/Pmax at the onset, the exponent "
            "τ of the distribution of the disks they move non-affinely, the largest, d_s of "
            "disks ~ R_g^d_s, ν from ξ(P) ~ P^(-ν/ψ), the theory's x = ν (2 - d_s)/ψ and the "
            "measured x of N_aval(P), the disks moved by avalanches from Pmax down to P.</p>"
            + _html_table(head, rows))
    return {"results": st.results(), "figures": {"avalanches_of_the_path": fig},
            "html": text, "markdown": st.table_markdown()}


def _window_html() -> str:
    from granslip.analysis.quasistatic import WINDOW

    return f"{WINDOW[0]:g} &lt; P/Pmax &lt; {WINDOW[1]:g}"


def _quasistatic_study(points) -> dict | None:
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
    for gk, grp in sorted(_groups(points, key).items(), key=lambda kv: str(kv[0])):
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
                   "cpu_seconds": float(sum(np.sum(t["wall_time"]) for t in a.tables)),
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
        _legend(axes[0], 6)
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
                 f"<td>{_num(m['x'])} {ci(m['x_ci95_bootstrap'])}</td>"
                 f"<td>{_num(m['x_local'])} {ci(m['x_local_ci95_bootstrap'])}</td>"
                 f"<td>{_num(r['psi'])} {ci(r['psi_ci95'])}</td>"
                 f"<td>{_num(m['gamma'])} {ci(m['gamma_ci95_bootstrap'])}</td>"
                 f"<td>{r['cpu_seconds']:.0f}</td></tr>")
    conv = "".join(
        f"<tr><td>{k}</td><td>{v['etas']}</td><td>{_num(v['separation_half'])}</td>"
        f"<td>{_num(v['separation_end'])}</td><td>{_num(v['beta_end'])}</td></tr>"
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
        text.append("Converged as eta -> 0 (the two smallest step fractions within 2 "
                    "half-widths, |beta| < 0.2): " + ", ".join(limit) + ".")
    if grows:
        text.append("No limit: " + ", ".join(grows) + " keep growing as the step shrinks, "
                    f"nearly as 1/eta; {100 * repeated:.0f} % of the contacts that slipped in "
                    "a step at the smallest eta had slipped in the step before, so these "
                    "counts count sliding that continues from step to step, not new events.")
    if per_step and per_step["beta_end"] is not None:
        sep = per_step["separation_end"]
        text.append(f"The paper's quantity, N_s/C (slipped contacts per step), goes as "
                    f"eta^{per_step['beta_end']:.2f} and its two smallest eta lie "
                    f"{_num(sep)} half-widths apart: "
                    + ("it has reached a limit" if sep is not None and sep < 2 else
                       "it is still moving")
                    + " (a quarter to a third of the contacts slide in every step as the "
                    "packing unloads, so N_s/C is a strain average of the sliding "
                    "population).")
    return " ".join(text) or "No measure converged and none grows as 1/eta."


def _num(v) -> str:
    return "n/a" if v is None or (isinstance(v, float) and not np.isfinite(v)) else f"{v:.3g}"


def _legend(ax, fontsize) -> None:
    if ax.get_legend_handles_labels()[0]:  # an empty panel (nothing varied) has none
        ax.legend(frameon=False, fontsize=fontsize)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(f"{float(x):.3g}" for x in v) + "]"
    if v is None:
        return "needs >= 2 legs"
    return str(v)


def _left_out_html(left_out) -> str:
    if not left_out:
        return ""
    items = "".join(f"<li><b>{html.escape(n)}</b>: {html.escape(why)}</li>" for n, why in left_out)
    return (f"<p style='background:#fff6e0;border:1px solid #d9a400;padding:8px'>"
            f"<b>{len(left_out)} point(s) left out of this report:</b></p><ul>{items}</ul>")


def _ci(v) -> str:
    return f"[{_fmt(v[0])}, {_fmt(v[1])}]" if v else "–"


def _html_table(head: list[str], rows: list[list]) -> str:
    if not rows:
        return "<p>none (no group with two or more points)</p>"
    th = "".join(f"<th>{html.escape(h)}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_fmt(c) if not isinstance(c, str) else c)}"
                                    "</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{th}</tr>{body}</table>"


def _fits_html(results: dict) -> str:
    """The power-law fits of the sweep as one table (results.json holds every number)."""
    rows = []
    for what, label in (("A_vs_N", "A against N"), ("A_vs_Pmax", "A against Pmax"),
                        ("strain_step", "N_s against the strain step")):
        for entry in results.get(what, []):
            fit = entry.get("N_s_total_vs_step", entry)  # the strain-step entries nest theirs
            group = ", ".join(str(g) for g in entry.get("group", []))
            rows.append([label, group, fit.get("points", ""), fit.get("slope", float("nan")),
                         _ci(fit.get("slope_ci95_bootstrap")), _ci(fit.get("slope_ci95_cov"))])
    return _html_table(["fit", "group (law, μ, ...)", "points", "slope",
                        "95 % (bootstrap over points)", "95 % (covariance)"], rows)


def _avalanches_html(avalanches: list[dict]) -> str:
    rows = []
    for av in avalanches:
        ds, zeta = av.get("d_s", {}), av.get("zeta", {})
        rows.append([av["point"], av.get("clusters", ""), av.get("largest", ""),
                     ds.get("slope", float("nan")), _ci(ds.get("slope_ci95_bootstrap")),
                     zeta.get("zeta", float("nan")), _ci(zeta.get("zeta_ci95_bootstrap")),
                     av.get("zeta_theory", float("nan"))])
    return _html_table(["point", "clusters", "largest (contacts)", "d_s", "d_s 95 %", "ζ",
                        "ζ 95 %", "ζ theory"], rows)
