"""The text of a run's report page: what it measured, the fit against the theory and the
paper, the exponents, where the time went, the figures with their captions, the config."""

from __future__ import annotations

import html

import numpy as np

from granslip import config as config_mod
from granslip.analysis import figures
from granslip.analysis import html as hx

CAPTIONS = {
    "hysteresis": "Hysteresis loop P(φ) of the jammed packing (P ≥ "
                  f"{100 * figures.JAMMED_FRACTION:g} % of Pmax): compression blue, "
                  "decompression red. The loose start of the first compression, "
                  "cut from the main axes, is in the inset with every leg (the box "
                  "marks the main axes).",
    "cumulative_slips": "Cumulative slips N_s/C with the leg-to-leg spread, the fit "
                        "and the theory exponent; right: N_s per leg and mean.",
    "slip_density": "Slip density n(P) = −dN_s/dP (log–log) with P^(x−1), and its "
                    "local slope: a drifting slope is an exponent that changes "
                    "with P.",
    "coulomb_pdf": "pdf of F_t − μF_n (over ⟨F_n⟩) at several pressures of one "
                   "decompression leg.",
    "force_chains": "Force chains: line width ∝ F_n; red contacts slipped during "
                    "the step's relaxation.",
    "isostaticity": "Mobilized fraction and Z against P, and Z against n_m with the "
                    "generalized isostaticity line Z = d + 1 + 2n_m/d. Axes span the "
                    "bulk of the steps (1.25 × their 98th percentile); steps beyond "
                    "are open marks on the edge, with their count.",
    "largest_avalanche": "The largest avalanche of the measured legs (a decompression step "
                         "where the quasistatic path jumped): disks coloured by their "
                         "non-affine displacement over the step (the displacement less the "
                         "affine map of the walls' gap; grey below slips.avalanche_length), "
                         "arrows of it on the disks that moved.",
    "quasistatic": "How quasistatic was this? Left: the fraction of the contacts "
                   "that slipped in each step; about 0.3 on the quasistatic path, "
                   "the dotted line marks 0.5, above which a step slips contacts "
                   "a smaller step would have left sticking (near 1 the count "
                   "saturates at the number of contacts). Right: the measured "
                   "relative change of the overlaps of the load-bearing contacts "
                   "in each step.",
}


def _not_whole_note(legs: list[dict]) -> str:
    """Which measured legs did not reach their target, and whether the fits hold them."""
    if not legs:
        return ""
    included = legs[0]["included"]
    items = "".join(f"<li>{html.escape(leg['run'])}: {html.escape(leg['why'])}</li>"
                    for leg in legs)
    return hx.note(
        f"<b>{figures.plural(len(legs), 'measured leg')} did not reach the target its "
        "protocol set</b> (step table: leg_end), "
        + ("and every number and figure below <b>includes</b> them (include_cut):"
           if included else "and every number and figure below leaves them out (granslip "
           "report --include-cut keeps them):") + f"<ul>{items}</ul>")


def _not_drawn_note(not_drawn: dict) -> str:
    if not not_drawn:
        return ""
    items = "".join(f"<li><b>{html.escape(k)}</b>: {html.escape(v)}</li>"
                    for k, v in not_drawn.items())
    return hx.note(f"<b>Not drawn</b> (the run's data do not allow it):<ul>{items}</ul>")


def degenerate_html(results: dict, png: dict[str, str]) -> str:
    """The page of runs that could not be analysed (`report._degenerate_report`)."""
    rows = [[leg["run"], str(leg["seed"]), str(leg["cycle"]), leg["direction"],
             str(leg["step"] + 1), leg["end"] or "(not finished)", f"{leg['pressure']:.4g}"]
            for leg in results["legs"]]
    legs = (hx.table(["run", "seed", "cycle", "leg", "steps", "ended at", "last P"], rows)
            if rows else "<p>The step tables record no leg end (written before granslip "
            "recorded them, or empty).</p>")
    imgs = "".join(hx.figure(n, b, CAPTIONS.get(n, n)) for n, b in png.items())
    return hx.page("granslip report", f"""<h1>Frictional slips on decompression</h1>
{_not_drawn_note(results['not_drawn'])}
<h2>How each leg ended</h2>{legs}
{imgs}
<p>Report by granslip {results['granslip_version']}; runs:
{html.escape(', '.join(results['runs']))}</p>""")


def _made_by(made_by: dict) -> str:
    """"runs by granslip 0.3.0 (seeds 3, 4 added by 0.3.1)", one clause per version."""
    versions = sorted({m["granslip_version"] or "0.2 or older" for m in made_by.values()})
    added = [f"seeds {', '.join(map(str, a['seeds']))} added by {a['granslip_version']}"
             for m in made_by.values() for a in m["seeds_added"]]
    return (f"runs by granslip {', '.join(versions)}"
            + (f" ({'; '.join(added)})" if added else ""))


def report_html(analysis, png: dict[str, str]) -> str:
    """The report page of an `Analysis` (its results and config) with its figures
    (``png``: name -> base64, `html.save_figures`)."""
    r, cfg = analysis.results, analysis.cfg
    f = r["fit"]
    th = r["theory"]
    paper = r["paper"]
    ex = r["exponents"]

    def num(v):
        return "n/a" if v is None or not np.isfinite(v) else f"{v:.3f}"

    def ci(v):
        if v is None:
            return f.get("bootstrap_note", "needs >= 2 legs")
        return f"[{v[0]:.4g}, {v[1]:.4g}]"

    def scaled(v, c):
        return None if v is None else list(np.array(v) / c)

    rows = [
        ("exponent x", f"{f['x']:.3f}", ci(f["x_ci95_cov"]), ci(f["x_ci95_bootstrap"]),
         f"{th['x']:.3f}", f"{paper['x']}"),
        ("amplitude A (N_s/C)", f"{f['A_over_C']:.4g}", ci(scaled(f["A_ci95_cov"], r["C"])),
         ci(scaled(f["A_ci95_bootstrap"], r["C"])),
         f"{th['A_with_P0_kn']:.4g} (P0 = kn); {th['A_with_P0_1']:.4g} (P0 = 1)",
         f"{paper['A']:g} (N = {paper['N']}, Pmax = {paper['p_max']})"),
    ]
    table = "".join(f"<tr>{''.join(f'<td>{html.escape(str(c))}</td>' for c in row)}</tr>"
                    for row in rows)
    imgs = "".join(hx.figure(name, b64, CAPTIONS.get(name, name)) for name, b64 in png.items())
    cfg_text = html.escape(config_mod.dump(cfg))
    q = r["quasistatic"]
    warning = _not_whole_note(r["legs_not_whole"]) + _not_drawn_note(r.get("not_drawn", {}))
    if q["warning"]:
        key = ("protocol.decompress_strain_step"
               if cfg.protocol.decompress_step == "strain" else "protocol.step_fraction")
        step = (f"uniform strain steps of {cfg.protocol.decompress_strain_step:g}, "
                "which grow against the overlaps as P falls"
                if cfg.protocol.decompress_step == "strain" else
                f"steps of protocol.step_fraction = {cfg.protocol.step_fraction:g}")
        warning += hx.note(
            f"<b>Steps beyond the quasistatic limit below P/P<sub>max</sub> ≈ "
            f"{q['above_from_p_over_pmax']:.2g}</b> "
            f"({100 * q['share_of_steps_above']:.0f} % of the fitted steps): there up to "
            f"{100 * q['max_slipped_fraction_in_fit_window']:.0f} % of the contacts "
            f"slipped in one step, against about {100 * q['quasistatic_path_fraction']:.0f}"
            " % on the quasistatic path. As the step shrinks the slips of a step approach "
            "the sliding population n<sub>sl</sub>(P), the contacts that slide on while the "
            "packing unloads, and N<sub>s</sub>/C their average over the leg; a "
            "step that slips more also slips contacts a smaller step would have left "
            "sticking, so N<sub>s</sub>/C lies above its small-step value at these "
            f"pressures and the fitted x is not yet the schedule's. This run took {step}; "
            f"a smaller {key} comes closer (about 3000 steps per leg in the schedules "
            "study of the documentation), and protocol.decompress_step picks the "
            "schedule, which sets x.")
    psi_ci = ex["psi_ci95_bootstrap"]
    gamma_ci = ex["gamma_ci95_bootstrap"]
    x_check = ex["x_from_psi_gamma"]
    exps = (f"<p>Per leg P = c (ε − ε<sub>end</sub>)<sup>ψ</sup>: ψ = {num(ex['psi'])} "
            f"(95 %: {ci(psi_ci)}); the rate per unit strain of the slip count goes as "
            f"P<sup>γ</sup> with γ = {num(ex['gamma'])} (95 %: {ci(gamma_ci)}) "
            f"(P/P<sub>max</sub> "
            f"in {ex['window_p_over_pmax']}); 1/ψ + γ = "
            f"{num(x_check)} against the local "
            f"exponent of dN<sub>s</sub>/dln P ∝ P<sup>x</sup> in the same window, "
            f"x<sub>loc</sub> = {num(ex['x_local'])} (95 %: "
            f"{ci(ex['x_local_ci95_bootstrap'])}), and the fitted x = {f['x']:.3f} (the "
            "fit of the whole curve weighs the steps near Pmax most). With γ = 0 (as "
            "many slips per unit strain at every pressure) x = 1/ψ: 2/3 for Hertz, 1 for "
            "Hooke.</p>")
    cost = "; ".join(
        f"{d}: {c['quasistatic_steps']} quasistatic steps × "
        f"{c['timesteps_per_quasistatic_step']:.0f} timesteps × "
        f"{c['microseconds_per_timestep']:.0f} µs = {c['seconds']:.0f} s (of which "
        f"{c['dynamics_seconds']:.0f} s in the timestep loops)"
        for d, c in r["cost"].items())
    return hx.page("granslip report", f"""<h1>Frictional slips on decompression</h1>
<p>N = {r['N']} disks, {r['contact_model']} contacts, μ = {r['mu']}, kn = {r['kn']:g}
(P0 = {r['P0']:g}); {figures.plural(r['legs'], 'measured decompression leg')};
mean P<sub>max</sub> = {r['P_max']:.4g} (P<sub>max</sub>/P0 = {r['P_max_over_P0']:.3g});
C = {r['C']:.1f} steps per leg; {r['relaxations_not_converged']} relaxations missed their
budget; {cost};
slips counted as <b>{html.escape(r['definitions']['slip_count'])}</b>
({html.escape(r['definitions']['slip_count_meaning'])}). Report by granslip
{r['granslip_version']}; {html.escape(_made_by(r['made_by']))}.</p>
{warning}
<h2>Fit against theory</h2>
<p>N_s/C = A [1 − (P/P<sub>max</sub>)<sup>x</sup>], fitted for P/P<sub>max</sub> in
{r['fit']['window_p_over_pmax']}; intervals are 95%.</p>
<table><tr><th></th><th>granslip</th>
<th>CI (covariance; ignores the correlation of cumulative points, too narrow)</th>
<th>CI (bootstrap over legs)</th>
<th>theory</th><th>paper</th></tr>{table}</table>
<p>With x fixed at the theory value {r['fit_at_theory_x']['x']:.3f}, the fitted amplitude is
A/C = {r['fit_at_theory_x']['A_over_C']:.4g}. The amplitude of N<sub>s</sub> itself is
{f['A_of_N_s']:.4g}. As the step shrinks the slips of a step tend to the sliding population
n<sub>sl</sub>(P) and N<sub>s</sub>/C changes less and less (a limit is not shown: the
documentation's quasistatic-limit study); its exponent depends on how the steps are spaced
in P. The power-law account x = 1/ψ + γ for uniform strain steps, 1 + γ for uniform pressure
drops and γ for uniform relative steps (n<sub>sl</sub> ∝ P<sup>γ</sup>) meets the fitted x for
Hertz uniform strain steps at N = 500 only (the step-schedule study).</p>
{exps}
{imgs}
<h2>Configuration</h2><pre>{cfg_text}</pre>
<p>Runs: {html.escape(', '.join(r['runs']))}</p>""")
