"""The combined report of a sweep: scaling of the amplitude and exponent, collapse, and slip
avalanches, beside the theory (figures: `sweep_figures`; studies: `sweep_studies`)."""

from __future__ import annotations

import html
import json
from pathlib import Path

from granslip.analysis import html as hx
from granslip.analysis import sweep_figures as sf
from granslip.analysis.report import Analysis
from granslip.analysis.scaling import ClusterTally
from granslip.analysis.sweep_studies import avalanche_study, quasistatic_study, schedule_study
from granslip.io.lammps import atomic_write_text
from granslip.io.rundir import table_chunks

COLUMNS = ("point", "N", "model", "mu", "p_max", "legs", "C", "x", "x_ci95_bootstrap",
           "x_theory", "A_over_C")
CLUSTER_COLUMNS = ("cycle", "pressure", "size", "rg")  # what `scaling.ClusterTally` reads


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
        out.append((d.name, a, _clusters(d, a)))
    return out, left_out


def _clusters(point: Path, a: Analysis) -> dict:
    """The summary of the point's measured legs' slip clusters (empty without a table),
    reduced as the table is read (a long point's is larger than memory)."""
    path, tally, rows = point / "clusters.csv", ClusterTally(), 0
    for chunk in table_chunks(path, CLUSTER_COLUMNS) if path.exists() else ():
        keep = chunk["cycle"] >= a.cfg.protocol.discard_cycles
        tally.add({k: chunk[k][keep] for k in ("pressure", "size", "rg")})
        rows += len(keep)
    return sf.cluster_summary(tally, a.cfg.contact.law().p0) if rows else {}


def sweep_report(sweep_dir, out=None, bootstrap: int = 100) -> Path:
    """Analyse every finished point of ``sweep_dir`` and write the sweep's report (HTML,
    results.json, figures; default ``sweep_dir/report``)."""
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
                     "relax_method": a.cfg.relax.method, "force_tol": a.cfg.relax.force_tol,
                     "legs_not_whole": r["legs_not_whole"]})
    results = {"points": rows, "left_out": [{"point": n, "reason": why} for n, why in left_out]}
    figs = {}
    for name, draw, key in (("A_vs_N", sf.amplitude_against_n, "A_vs_N"),
                            ("A_vs_Pmax", sf.amplitude_against_pmax, "A_vs_Pmax"),
                            ("x_vs_mu", sf.exponent_against_friction, None),
                            ("collapse", sf.collapse, None),
                            ("avalanches", sf.slip_clusters, "avalanches")):
        figs[name], entry = draw(points)
        if key:
            results[key] = entry
    results["strain_step"] = sf.strain_step_fits(points)
    results = {k: results[k] for k in ("points", "left_out", "A_vs_N", "A_vs_Pmax",
                                       "strain_step", "avalanches")}

    schedules = schedule_study(points)
    # the quasistatic limit of the relative steps (with uniform strain steps beside them, as
    # its references), also in a sweep that compares schedules
    study = quasistatic_study([p for p in points
                               if p[1].cfg.protocol.decompress_step in ("overlap", "strain")])
    avalanches = avalanche_study(sweep_dir, points)
    for key, part in (("quasistatic", study), ("schedules", schedules),
                      ("avalanches_of_the_path", avalanches)):
        if part:
            results[key] = part["results"]
            figs.update(part["figures"])
    for name, part in (("schedules", schedules), ("avalanches", avalanches)):
        if part:
            atomic_write_text(out / f"{name}.md", part["markdown"])

    pngs = hx.save_figures(figs, out, dpi=120, tight=True)
    atomic_write_text(out / "results.json", json.dumps(results, indent=2, default=float) + "\n")
    table = hx.table(["point", "N", "law", "μ", "Pmax", "legs", "C", "x", "x 95% (bootstrap)",
                      "x theory", "A (of N_s/C)"], [[r[k] for k in COLUMNS] for r in rows])
    body = (f"<h1>Sweep {html.escape(sweep_dir.name)}</h1>{table}"
            f"<h2>Scaling fits</h2>{_fits_html(results)}"
            "<h2>Slip clusters (d_s: theory 1; ζ: theory ν/ψ)</h2>"
            f"{_avalanches_html(results['avalanches'])}"
            + "".join(part["html"] for part in (study, schedules, avalanches) if part)
            + _left_out_html(left_out) + _not_whole_html(rows)
            + "".join(hx.figure(n, b) for n, b in pngs.items()))
    atomic_write_text(out / "report.html", hx.page("granslip sweep report", body, width=1100))
    return out / "report.html"


def store_report(store, out=None) -> Path:
    """The studies of a study store (`granslip.analysis.store`), made from its stored points
    alone: ``results.json``, the tables as markdown (``<study>.md``, what the docs' study
    pages show) and the figures, in ``out`` (default ``runs/study-<store's name>``: the
    store stays data)."""
    from granslip.analysis.store import TABLES, stored_points

    store = Path(store)
    out = Path(out) if out else Path("runs") / f"study-{store.resolve().name}"
    out.mkdir(parents=True, exist_ok=True)
    stored = stored_points(store)
    points = [(p.name, p, {}) for p in stored]
    results, figs = {"store": str(store), "points": [name for name, _, _ in points]}, {}
    for key, part in (("schedules", schedule_study(points)),
                      ("quasistatic", quasistatic_study(points))):
        if part:
            results[key] = part["results"]
            figs.update(part["figures"])
            if "markdown" in part:
                atomic_write_text(out / f"{key}.md", part["markdown"])
    atomic_write_text(out / "fits.md", TABLES["fits"](stored))
    if any(p.has_records("avalanches") for p in stored):
        atomic_write_text(out / "avalanches.md", TABLES["avalanches"](stored))
    hx.save_figures(figs, out, dpi=120, tight=True)
    atomic_write_text(out / "results.json", json.dumps(results, indent=2, default=float) + "\n")
    return out


def _left_out_html(left_out) -> str:
    if not left_out:
        return ""
    items = "".join(f"<li><b>{html.escape(n)}</b>: {html.escape(why)}</li>" for n, why in left_out)
    return (hx.note(f"<b>{len(left_out)} point(s) left out of this report:</b>")
            + f"<ul>{items}</ul>")


def _not_whole_html(rows) -> str:
    """The points' measured legs that did not reach their targets (left out of the fits)."""
    items = "".join(f"<li><b>{html.escape(r['point'])}</b>: {html.escape(leg['why'])}</li>"
                    for r in rows for leg in r["legs_not_whole"])
    if not items:
        return ""
    return (hx.note("<b>Measured legs that did not reach their target</b>, left out of every "
                    "number above (the step tables' leg_end):") + f"<ul>{items}</ul>")


def _fits_html(results: dict) -> str:
    """The power-law fits of the sweep as one table (results.json holds every number)."""
    rows = []
    for what, label in (("A_vs_N", "A against N"), ("A_vs_Pmax", "A against Pmax"),
                        ("strain_step", "N_s against the strain step")):
        for entry in results.get(what, []):
            fit = entry.get("N_s_total_vs_step", entry)  # the strain-step entries nest theirs
            group = ", ".join(str(g) for g in entry.get("group", []))
            rows.append([label, group, fit.get("points", ""), fit.get("slope", float("nan")),
                         hx.interval(fit.get("slope_ci95_bootstrap")),
                         hx.interval(fit.get("slope_ci95_cov"))])
    return hx.table(["fit", "group (law, μ, ...)", "points", "slope",
                        "95 % (bootstrap over points)", "95 % (covariance)"], rows)


def _avalanches_html(avalanches: list[dict]) -> str:
    rows = []
    for av in avalanches:
        ds, zeta = av.get("d_s", {}), av.get("zeta", {})
        rows.append([av["point"], av.get("clusters", ""), av.get("largest", ""),
                     ds.get("slope", float("nan")), hx.interval(ds.get("slope_ci95_bootstrap")),
                     zeta.get("zeta", float("nan")), hx.interval(zeta.get("zeta_ci95_bootstrap")),
                     av.get("zeta_theory", float("nan"))])
    return hx.table(["point", "clusters", "largest (contacts)", "d_s", "d_s 95 %", "ζ",
                        "ζ 95 %", "ζ theory"], rows)
