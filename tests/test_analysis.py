"""Analysis: the fit recovers known parameters; figures carry the right content."""

import json
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest
from matplotlib.collections import LineCollection, PatchCollection

from granslip.analysis import figures
from granslip.analysis.fit import PowerLawFit, theory_exponent
from granslip.analysis.report import Analysis
from granslip.analysis.slips import SlipCurve, decompression_legs
from granslip.io.rundir import read_table


def synthetic_legs(a, x, p_max=2.0, legs=10, steps=60, seed=0):
    """Legs whose expected cumulative slips are A [1 - (P/Pmax)^x]; each step's count is
    Poisson distributed, and Pmax varies by 2% between legs."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(legs):
        pmx = p_max * (1 + 0.02 * rng.normal())
        p = np.linspace(pmx, 0.0, steps + 1)[1:]
        expected = np.diff(np.concatenate([[0.0], a * (1 - (p / pmx) ** x)]))
        slips = rng.poisson(expected).astype(float)
        out.append({"run": "", "seed": k, "cycle": 2, "p_max": pmx, "pressure": p,
                    "slips": slips, "cumulative": np.cumsum(slips), "steps": steps})
    return out


@pytest.mark.parametrize("a, x", [(9200.0, 0.64), (15700.0, 0.97), (3000.0, 0.4)])
def test_fit_recovers_known_parameters(a, x):
    curve = SlipCurve().compute(synthetic_legs(a, x))
    fit = PowerLawFit(bootstrap=100).compute(curve.pressure, curve.ns, curve.p_max,
                                             spread=curve.ns_spread, per_leg=curve.per_leg)
    assert fit.x == pytest.approx(x, abs=0.03)
    assert fit.a == pytest.approx(a, rel=0.03)
    # the bootstrap over legs is the honest interval: it covers the truth
    assert fit.x_boot_ci[0] < x < fit.x_boot_ci[1]
    assert fit.a_boot_ci[0] < a < fit.a_boot_ci[1]
    # the covariance interval treats the (correlated) points of a cumulative curve as
    # independent and is narrower; the report says so
    assert fit.x_ci[1] - fit.x_ci[0] < fit.x_boot_ci[1] - fit.x_boot_ci[0]


def test_fit_distinguishes_exponents():
    """Data made with x = 1 must not be fitted as the Hertz exponent."""
    curve = SlipCurve().compute(synthetic_legs(5000.0, 1.0))
    fit = PowerLawFit(bootstrap=0).compute(curve.pressure, curve.ns, curve.p_max)
    assert not (fit.x_ci[0] < 2 / 3 < fit.x_ci[1])


def test_theory_exponents():
    assert theory_exponent(1.5) == pytest.approx(2 / 3)
    assert theory_exponent(1.0) == pytest.approx(1.0)


def test_cumulative_counts_follow_the_table(tiny_run):
    t = read_table(tiny_run / "steps.csv")
    legs = decompression_legs(t, "contacts")
    assert len(legs) == 1 and legs[0]["cycle"] == 1  # cycle 0 is conditioning
    dec = (t["direction"] == "decompress") & (t["cycle"] == 1)
    assert legs[0]["cumulative"][-1] == t["slips_contacts"][dec].sum()
    onsets = decompression_legs(t, "onsets")[0]
    assert onsets["cumulative"][-1] == t["slips_onsets"][dec].sum()


@pytest.fixture(scope="module")
def analysis(tiny_ensemble):
    return Analysis([tiny_ensemble], bootstrap=50).compute()


@pytest.mark.slow
def test_figures_have_their_content(analysis):
    figs = analysis.figures()
    assert set(figs) == {"hysteresis", "cumulative_slips", "slip_density", "isostaticity",
                         "coulomb_pdf", "force_chains", "quasistatic"}
    # hysteresis: one curve per leg (3 seeds x 2 cycles x 2 directions), two colours
    ax = figs["hysteresis"].axes[0]
    assert len(ax.lines) == 12
    assert {ln.get_color() for ln in ax.lines} == {figures.COMPRESS, figures.DECOMPRESS}
    assert "phi" in ax.get_xlabel() and ax.get_ylabel().startswith("pressure")
    # cumulative: data with error bars, the fit and the theory; per-leg panel
    ax, ax2 = figs["cumulative_slips"].axes
    assert len(ax.containers) == 1 and len(ax.get_legend().get_texts()) == 3
    assert len(ax2.lines) == analysis.curve.n_legs + 1 == 4
    # density on log-log axes, and its local slope
    ax, ax2 = figs["slip_density"].axes
    assert ax.get_xscale() == ax.get_yscale() == "log"
    assert len(ax2.lines) >= 1
    # pdf at two or more pressures
    assert len(figs["coulomb_pdf"].axes[0].lines) >= 2
    # force chains: every particle of the snapshot drawn, contacts split by slip state
    ax = figs["force_chains"].axes[0]
    disks = [c for c in ax.collections if isinstance(c, PatchCollection)]
    lines = [c for c in ax.collections if isinstance(c, LineCollection)]
    _, part, con = analysis.snapshots()[len(analysis.snapshots()) // 2]
    assert len(disks) == 1 and len(disks[0].get_paths()) == len(part["id"])
    assert len(lines) == 2
    assert sum(len(c.get_segments()) for c in lines) == len(con["id1"])
    assert len([a for a in figs["isostaticity"].axes if a.axison]) == 3
    # how quasistatic: the slipped fraction of every measured decompression step, in [0, 1]
    ax, ax2 = figs["quasistatic"].axes
    points = np.concatenate([ln.get_ydata() for ln in ax.lines if ln.get_marker() == "."])
    steps = sum(leg["steps"] for leg in analysis.legs)
    assert len(points) == steps and np.all((points >= 0) & (points <= 1))
    assert ax.get_xscale() == "log" and ax2.get_yscale() == "log"


@pytest.mark.slow
def test_report_is_self_contained(analysis, tmp_path):
    path = analysis.write(tmp_path / "report")
    text = path.read_text()
    assert "data:image/png;base64," in text and "src='http" not in text
    assert text.count("<img") == 7
    res = json.loads((tmp_path / "report" / "results.json").read_text())
    assert res["legs"] == 3 and res["N"] == 120
    assert res["theory"]["x"] == pytest.approx(2 / 3)
    assert res["fit"]["x_ci95_cov"][0] <= res["fit"]["x"] <= res["fit"]["x_ci95_cov"][1]
    for name in ("hysteresis", "force_chains"):
        assert (tmp_path / "report" / f"{name}.pdf").stat().st_size > 1000


@pytest.mark.slow
def test_one_leg_has_no_bootstrap_interval(tiny_run, tmp_path):
    """With one measured leg there is nothing to resample: the interval is null with the
    reason in results.json, and the report says so instead of printing [nan, nan]."""
    a = Analysis([tiny_run], bootstrap=50).compute()
    assert a.curve.n_legs == 1 and a.x_interval is None and a.amplitude_interval is None
    a.write(tmp_path / "report")
    res = json.loads((tmp_path / "report" / "results.json").read_text())
    assert res["fit"]["x_ci95_bootstrap"] is None and res["fit"]["A_ci95_bootstrap"] is None
    assert res["fit"]["bootstrap_note"] == "needs >= 2 legs (1 measured)"
    html = (tmp_path / "report" / "report.html").read_text()
    text = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "", html)  # base64 may spell nan
    assert "needs &gt;= 2 legs" in text and not re.search(r"\bnan\b", text)


@pytest.mark.slow
def test_report_notes_steps_beyond_the_quasistatic_limit(analysis, tmp_path):
    """The tiny preset's uniform steps slip most contacts at low pressure: the report says
    where, what it means for the count, and which key changes it."""
    q = analysis.results["quasistatic"]
    assert q["max_slipped_fraction_in_fit_window"] > 0.5 and q["warning"]
    assert 0 < q["share_of_steps_above"] < 1 and 0 < q["above_from_p_over_pmax"] < 1
    html = analysis.write(tmp_path / "report").read_text()
    assert "Steps beyond the quasistatic limit" in html
    assert "a smaller protocol.decompress_strain_step comes closer" in html
    assert "protocol.decompress_step picks the schedule" in html
    assert "Not quasistatic" not in html


def data_extent(ax) -> tuple[float, float]:
    """The fraction of the axes' width and height the data's points span (solid lines and
    markers; dashed and dotted fits and references aside)."""
    pts = []
    for line in ax.get_lines():
        if line.get_transform() != ax.transData or line.get_linestyle() in ("--", ":", "-."):
            continue
        xy = np.column_stack([np.asarray(line.get_xdata(), float),
                              np.asarray(line.get_ydata(), float)])
        xy = xy[np.all(np.isfinite(xy), axis=1)]
        if len(xy) >= 3:
            pts.append(ax.transAxes.inverted().transform(ax.transData.transform(xy)))
    if not pts:
        return 1.0, 1.0
    a = np.concatenate(pts)
    a = a[np.all((a >= -1e-9) & (a <= 1 + 1e-9), axis=1)]
    return float(np.ptp(a[:, 0])), float(np.ptp(a[:, 1]))


def test_every_panel_s_data_fills_its_axes(analysis):
    """No figure's data is squeezed into a corner by a few outliers or a cut-off approach:
    its points span at least a third of the axes each way."""
    import matplotlib.pyplot as plt

    figs = analysis.figures()
    try:
        for name, fig in figs.items():
            for k, ax in enumerate(fig.axes):
                if not ax.axison or not ax.get_lines():
                    continue
                wide, high = data_extent(ax)
                assert wide >= 1 / 3 and high >= 1 / 3, (name, k, ax.get_ylabel(), wide, high)
    finally:
        for fig in figs.values():
            plt.close(fig)


@pytest.mark.skipif(shutil.which("chromium") is None, reason="headless Chromium not installed")
def test_report_renders_in_chromium(analysis, tmp_path):
    path = analysis.write(tmp_path / "report")
    shot = tmp_path / "shot.png"
    subprocess.run(["chromium", "--headless", "--no-sandbox", "--disable-gpu",
                    "--disable-background-networking", "--disable-component-update",
                    "--no-first-run", f"--user-data-dir={tmp_path / 'chrome'}",
                    f"--screenshot={shot}", "--window-size=1000,3000", path.as_uri()],
                   check=True, capture_output=True, timeout=120)
    from matplotlib.image import imread
    img = imread(shot)
    assert img.shape[0] >= 2000
    assert img[..., :3].std() > 0.05  # not a blank page


def quasistatic_legs(x, psi, legs=6, steps=400, noise=0.05, seed=1):
    """Decompression legs with P = c (eps - eps_end)^psi, steps of equal ln P (as the overlap
    mode takes them), and per step a measure whose expected value is the increment of
    A (Pmax^x - P^x), with 5 % multiplicative noise."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(legs):
        p_max, c, eps_end = 2.0 * (1 + 0.02 * rng.normal()), 50.0, 0.01 * k
        p_all = p_max * np.geomspace(1.0, 1e-3, steps + 1)
        eps_all = eps_end + (p_all / c) ** (1 / psi)
        rate = 1e3 * (p_all[:-1] ** x - p_all[1:] ** x)
        measure = rate * (1 + noise * rng.normal(size=steps))
        out.append({"p_max": p_max, "pressure": p_all[1:], "strain": eps_all[1:],
                    "strain_step": np.diff(eps_all), "measures": {"work": measure}})
    return out


@pytest.mark.parametrize("x, psi", [(2 / 3, 1.5), (0.3, 1.5), (1.2, 1.0)])
def test_psi_gamma_and_the_local_exponent_tie_as_the_theory_says(x, psi):
    from granslip.analysis import quasistatic as qs

    legs = quasistatic_legs(x, psi)
    psis = [qs.pressure_exponent(leg) for leg in legs]
    assert np.allclose(psis, psi, rtol=2e-3)
    ex = qs.exponents(legs, x, "work")
    lo, hi = ex["x_local_ci95_bootstrap"]
    assert lo <= x <= hi and hi - lo < 0.05
    lo, hi = ex["gamma_ci95_bootstrap"]
    assert lo <= x - 1 / psi <= hi  # dN/d eps ~ P^(x - 1/psi)
    assert ex["x_from_psi_gamma"] == pytest.approx(ex["x_local"], abs=0.02)


def test_importing_the_analysis_leaves_the_plotting_backend_alone():
    """A notebook user keeps the backend they chose (the command line picks Agg itself)."""
    code = ("import matplotlib; matplotlib.use('svg'); import granslip.analysis.report, "
            "granslip.analysis.sweep_report; print(matplotlib.get_backend())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "svg"
