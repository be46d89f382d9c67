"""From run directories to figures, ``results.json`` and one self-contained ``report.html``.

Python API (freud style: ``compute()``, then read properties; ``plot_*(ax)`` draws a panel)::

    from granslip import Analysis
    a = Analysis(["runs/quick"]).compute()
    a.x, a.x_interval, a.pressure, a.ns      # read-only
    a.plot_cumulative(ax)
    a.write("runs/quick/report")
"""

from __future__ import annotations

import copy
import dataclasses
import json
import textwrap
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from granslip import __version__
from granslip import config as config_mod
from granslip.analysis import figures
from granslip.analysis import html as hx
from granslip.analysis import quasistatic as qs
from granslip.analysis.avalanche_snapshots import core_size, largest_avalanche
from granslip.analysis.fit import PowerLawFit, theory_amplitude, theory_exponent
from granslip.analysis.report_page import degenerate_html, report_html
from granslip.analysis.run_summary import join_tables, table_summary
from granslip.analysis.slips import SlipCurve, decompression_legs
from granslip.io import lammps
from granslip.io.lammps import atomic_write_text
from granslip.io.rundir import read_table
from granslip.protocol.record import leg_ends

PAPER = {
    "hertz": {"x": 0.64, "A": 9200.0, "N": 4000, "p_max": 2.18, "x_theory": 0.66,
              "A_theory": 6713.0},
    "hooke": {"x": 0.97, "A": 15700.0, "N": 4000, "p_max": 5.7, "x_theory": 1.0,
              "A_theory": 22762.0},
}


# On the quasistatic path (overlap steps down to eta = 0.001, Hertz and Hooke, N = 500 and
# 1000: docs/studies) about 30 % of the contacts slide in every step while the packing
# unloads; a step that slips more than half of them is beyond that limit.
QUASISTATIC_FRACTION = 0.3
QUASISTATIC_WARNING = 0.5  # the report notes the steps that slip more contacts than this


def _frozen(a) -> np.ndarray:
    a = np.array(a)
    a.setflags(write=False)
    return a


class Analysis:
    """Slip statistics, fit and figures of one or more runs of the same system.

    ``compute()`` reads the run directories; then read the properties (arrays are read-only,
    ``results`` is a copy) or draw any panel with its ``plot_*(ax)`` method.
    """

    def __init__(self, run_dirs, window=(0.0, 1.0), bootstrap: int = 200,
                 count: str | None = None, include_cut: bool = False):
        self.run_dirs = [Path(d) for d in run_dirs]
        self.window = window
        self.bootstrap = bootstrap
        self.count = count
        # legs that did not reach their targets (`slips.decompression_legs`' ``whole``):
        # left out of every statistic unless asked for, and named in the results
        self.include_cut = include_cut

    def compute(self) -> Analysis:
        self._read()
        return self._analyse()

    def _read(self) -> None:
        """The runs' configs, tables and measured legs, and what the tables say of the runs
        beyond the legs (``_summary``: `table_summary`)."""
        self.configs = [config_mod.load(d / "config.toml") for d in self.run_dirs]
        cfg = self.cfg = self.configs[0]
        for d, other in zip(self.run_dirs, self.configs):
            if (other.system.n, other.contact.model) != (cfg.system.n, cfg.contact.model):
                raise ValueError(f"{d}: a different system (N or contact law) than "
                                 f"{self.run_dirs[0]}; report them separately")
        self.count = self.count or cfg.slips.count
        self.tables = [read_table(d / "steps.csv") for d in self.run_dirs]
        legs = []
        for d, t in zip(self.run_dirs, self.tables):
            legs += decompression_legs(t, self.count, run=str(d))
        self._select(legs)
        self._summary = table_summary(self.run_dirs, self.tables, self.configs)

    def _select(self, legs: list[dict]) -> None:
        self.legs = [leg for leg in legs if leg["whole"] or self.include_cut]
        self.not_whole = [{"run": leg["run"], "seed": leg["seed"], "cycle": leg["cycle"],
                           "why": leg["cut"], "included": self.include_cut}
                          for leg in legs if not leg["whole"]]
        if not self.legs and self.not_whole:
            raise ValueError(f"no measured decompression leg reached its target: "
                             f"{len(self.not_whole)} left out ("
                             + "; ".join(c["why"] for c in self.not_whole)
                             + "); include them with include_cut (granslip report "
                             "--include-cut)")

    def _analyse(self) -> Analysis:
        cfg, legs = self.cfg, self.legs
        self.curve = SlipCurve().compute(legs)
        c = self.curve
        self.fit = PowerLawFit(self.window, self.bootstrap).compute(
            c.pressure, c.ns, c.p_max, spread=c.ns_spread, per_leg=c.per_leg)
        law = cfg.contact.law()
        self.exponents = qs.exponents(legs, self.fit.x, self.count,
                                      samples=min(self.bootstrap, 200))
        self.max_slipped_fraction = qs.slipped_fraction_in_window(legs, self.window)
        self.beyond_share, self.beyond_from = qs.steps_beyond(legs, QUASISTATIC_WARNING,
                                                              self.window)
        self.x_theory = theory_exponent(law.alpha)
        self.fit_theory_x = _fit_fixed_x(c, self.x_theory)
        self.density = c.density()
        n = cfg.system.n
        summary = self._summary
        self._results = {
            "granslip_version": __version__,
            "runs": summary["runs"], "made_by": summary["made_by"],
            "N": n, "contact_model": cfg.contact.model, "mu": cfg.contact.xmu,
            "kn": cfg.contact.kn, "P0": law.p0, "seeds": [list(c_.seeds) for c_ in
                                                          self.configs],
            "legs": c.n_legs, "legs_not_whole": self.not_whole,
            "P_max": c.p_max, "P_max_over_P0": c.p_max / law.p0,
            "C": c.c,
            **{k: summary[k] for k in ("relaxations_not_converged",
                                       "relaxation_steps_per_quasistatic_step", "cost",
                                       "cpu_seconds")},
            "definitions": {
                "slip_count": self.count,
                "slip_count_meaning": config_mod.Slips.model_fields["count"].description,
                "C": "mean number of decompression steps per leg",
                "N_s": "cumulative slips from P_max down to P, averaged over legs",
                "fit": "N_s/C = A [1 - (P/P_max)^x], unweighted least squares on the "
                       "leg-mean curve",
                "P0": "pressure scale kn a^(alpha-1) with a = 1, i.e. P0 = kn",
                "decompress_step": cfg.protocol.decompress_step,
                "decompress_strain_step": cfg.protocol.decompress_strain_step,
                "step_fraction": cfg.protocol.step_fraction,
                "stepper": cfg.protocol.stepper,
                "affine_shear": cfg.protocol.affine_shear,
                "relaxation": cfg.relax.model_dump(),
                "psi": "P = c (strain - strain_end)^psi per leg, fitted for P/Pmax in "
                       f"{list(qs.WINDOW)}; gamma: the rate per unit strain of the slip "
                       "count goes as P^gamma there; x = 1/psi + gamma ties them",
            },
            "exponents": self.exponents,
            "quasistatic": {
                "max_slipped_fraction_in_fit_window": self.max_slipped_fraction,
                "quasistatic_path_fraction": QUASISTATIC_FRACTION,
                "warning_above": QUASISTATIC_WARNING,
                "share_of_steps_above": self.beyond_share,
                "above_from_p_over_pmax": self.beyond_from,
                "warning": bool(self.max_slipped_fraction > QUASISTATIC_WARNING),
            },
            "turnarounds_above_tolerance": summary["turnarounds_above_tolerance"],
            "fit": {**self.fit.as_dict(), "A_over_C": self.fit.a / c.c,
                    "A_of_N_s": self.fit.a},
            "fit_at_theory_x": {"x": self.x_theory, "A": self.fit_theory_x.a,
                                "A_over_C": self.fit_theory_x.a / c.c},
            "theory": {
                "x": self.x_theory, "nu": 1.0, "d": 2, "d_s": 1.0, "psi": law.alpha,
                "A_with_P0_kn": theory_amplitude(n, c.p_max, law.p0, self.x_theory),
                "A_with_P0_1": theory_amplitude(n, c.p_max, 1.0, self.x_theory),
            },
            "paper": PAPER[cfg.contact.model],
        }
        return self

    # -- read-only results ---------------------------------------------------------------
    @property
    def results(self) -> dict:
        """Everything ``results.json`` holds (a copy: changing it changes nothing here)."""
        return copy.deepcopy(self._results)

    @property
    def pressure(self) -> np.ndarray:
        """The pressure grid of the leg-averaged curve (u * mean Pmax)."""
        return _frozen(self.curve.pressure)

    @property
    def ns(self) -> np.ndarray:
        """N_s(P), slips from Pmax down to P, averaged over legs at equal P/Pmax."""
        return _frozen(self.curve.ns)

    @property
    def ns_spread(self) -> np.ndarray:
        return _frozen(self.curve.ns_spread)

    @property
    def ns_per_leg(self) -> np.ndarray:
        return _frozen(self.curve.per_leg)

    @property
    def x(self) -> float:
        """The fitted exponent of N_s = A [1 - (P/Pmax)^x] (the same for N_s/C)."""
        return self.fit.x

    @property
    def x_interval(self) -> tuple[float, float] | None:
        """95 % bootstrap interval of x over legs (None with fewer than 2 legs)."""
        return self.fit.x_boot_ci

    @property
    def amplitude(self) -> float:
        """A of N_s/C (the paper's amplitude)."""
        return self.fit.a / self.curve.c

    @property
    def amplitude_interval(self) -> tuple[float, float] | None:
        ci = self.fit.a_boot_ci
        return None if ci is None else (ci[0] / self.curve.c, ci[1] / self.curve.c)

    def has_records(self, table: str) -> bool:
        """Whether the (first) run wrote the record table ``table`` ('avalanches',
        'cores')."""
        return (self.run_dirs[0] / f"{table}.csv").exists()

    def records(self, table: str) -> dict[str, np.ndarray]:
        """The rows of the (first) run's record table ``table`` ('avalanches', 'cores')."""
        return read_table(self.run_dirs[0] / f"{table}.csv")

    @property
    def cpu_seconds(self) -> float:
        """The runs' steps' wall-clock seconds, summed over packings (CPU time)."""
        return self._summary["cpu_seconds"]

    @property
    def psi(self) -> float:
        return self.exponents["psi"]

    @property
    def gamma(self) -> float:
        return self.exponents["gamma"]

    # -- panels -----------------------------------------------------------------------------
    def plot_hysteresis(self, ax) -> None:
        figures.draw_hysteresis(ax, join_tables(self.tables))

    def plot_cumulative(self, ax) -> None:
        figures.draw_cumulative(ax, self.curve, self.fit, self.fit_theory_x,
                                f"{self.curve.c:.1f} steps per leg")

    def plot_cumulative_per_leg(self, ax) -> None:
        figures.draw_cumulative_per_leg(ax, self.curve)

    def plot_density(self, ax) -> None:
        figures.draw_density(ax, *self.density, self.fit.x, self.x_theory)

    def plot_local_slope(self, ax) -> None:
        centres, n, _ = self.density
        figures.draw_local_slope(ax, centres, n, self.fit.x, self.x_theory)

    def plot_coulomb_pdf(self, ax) -> None:
        figures.draw_coulomb_pdf(ax, self._coulomb_samples())

    def plot_force_chains(self, ax) -> None:
        snaps = self.snapshots()
        if not snaps:
            raise ValueError("no contact snapshots in the measured legs (output.snapshot_every)")
        p, part, con = snaps[len(snaps) // 2]
        figures.draw_force_chains(ax, part, con,
                                  f"P = {p:.3g} (decompression); red: slipped in this step")

    def largest_avalanche(self) -> tuple[dict, dict] | None:
        """The largest avalanche of the measured legs (`avalanches.core_size`), and its
        snapshot (`avalanches.largest_avalanche`), over the runs; None without one."""
        found = [f for d in self.run_dirs
                 if (f := largest_avalanche(d, self.cfg.protocol.discard_cycles))]
        return max(found, key=lambda f: core_size(f[0])) if found else None

    def plot_largest_avalanche(self, ax) -> None:
        found = self.largest_avalanche()
        if found is None:
            raise ValueError("no avalanche with a snapshot in the measured legs")
        row, part = found
        figures.draw_avalanche(
            ax, part, self.cfg.slips.avalanche_length,
            f"largest avalanche: participation {core_size(row):.3g} "
            f"({int(row['grains'])} disks moved), P/Pmax "
            f"{row['p_start'] / self.curve.p_max:.2g} → {row['pressure'] / self.curve.p_max:.2g}"
            f"\n(seed {int(row['seed'])}, cycle {int(row['cycle'])}, step {int(row['step'])})")

    def plot_mobilized(self, ax) -> None:
        figures.draw_mobilized(ax, self.legs)

    def plot_coordination(self, ax) -> None:
        figures.draw_coordination(ax, self.legs)

    def plot_isostaticity(self, ax) -> None:
        figures.draw_isostaticity(ax, self.legs, self.cfg.system.n)

    def plot_slipped_fraction(self, ax) -> None:
        figures.draw_slipped_fraction(ax, self.legs, warn=QUASISTATIC_WARNING)

    def plot_overlap_change(self, ax) -> None:
        figures.draw_overlap_change(ax, self.legs)

    # -- figures ----------------------------------------------------------------------------
    def figures(self) -> dict[str, plt.Figure]:
        """The report's figures, each made of the panels above."""
        layout = {
            "hysteresis": [self.plot_hysteresis],
            "cumulative_slips": [self.plot_cumulative, self.plot_cumulative_per_leg],
            "slip_density": [self.plot_density, self.plot_local_slope],
            "isostaticity": [self.plot_mobilized, self.plot_coordination,
                             self.plot_isostaticity],
            "quasistatic": [self.plot_slipped_fraction, self.plot_overlap_change],
        }
        if self.snapshots():
            layout["coulomb_pdf"] = [self.plot_coulomb_pdf]
            layout["force_chains"] = [self.plot_force_chains]
        largest = self.largest_avalanche()
        if largest and core_size(largest[0]) > 0:
            layout["largest_avalanche"] = [self.plot_largest_avalanche]
        out = {}
        self.not_drawn = {}
        for name, panels in layout.items():
            size = (5.0, 8.0) if name in ("force_chains", "largest_avalanche") else (4.6, 3.8)
            fig, axes = figures.figure(len(panels), *size)
            for panel, ax in zip(panels, axes):
                self._draw(panel, ax)
            fig.tight_layout()
            out[name] = fig
        return out

    def _draw(self, panel, ax) -> None:
        """A panel, or on its axes (and in ``not_drawn``) why it could not be drawn: a
        degenerate run (one step per leg, no pressure) is said so, never a failed report."""
        try:
            panel(ax)
        except Exception as exc:  # noqa: BLE001 - any panel's failure becomes its note
            why = f"{type(exc).__name__}: {exc}"
            self.not_drawn[panel.__name__.removeprefix("plot_")] = why
            ax.clear()
            ax.set_axis_off()
            ax.text(0.5, 0.5, "not drawn:\n" + "\n".join(textwrap.wrap(why, 40)),
                    ha="center", va="center", transform=ax.transAxes, fontsize=8)

    def _coulomb_samples(self) -> list[tuple[float, np.ndarray]]:
        samples = []
        for p, part, con in self.snapshots():
            wall_ids = part["id"][part["type"] >= 3].astype(int)
            keep = ~np.isin(con["id1"].astype(int), wall_ids) & ~np.isin(
                con["id2"].astype(int), wall_ids)
            ft = np.hypot(con["ftx"][keep], con["fty"][keep])
            fn = np.abs(con["fn"][keep])
            samples.append((p, (ft - self.cfg.contact.xmu * fn) / max(fn.mean(), 1e-300)))
        return samples

    def snapshots(self, targets=(0.9, 0.3, 0.05)) -> list[tuple[float, dict, dict]]:
        """Contact snapshots of the first measured decompression leg nearest to the target
        pressures (fractions of Pmax)."""
        if not self.legs:
            return []
        leg = self.legs[0]
        run = Path(leg["run"])
        t = self.tables[self.run_dirs.index(run)]
        m = ((t["seed"] == leg["seed"]) & (t["cycle"] == leg["cycle"])
             & (t["direction"] == "decompress") & (t["snapshot"] != ""))
        if not m.any():
            return []
        ps, names = t["pressure"][m], t["snapshot"][m]
        chosen = []
        for f in targets:
            k = int(np.argmin(np.abs(ps - f * leg["p_max"])))
            if names[k] not in [c[0] for c in chosen]:
                chosen.append((names[k], ps[k]))
        out = []
        sdir = run / "seeds" / f"seed_{leg['seed']}" / "snapshots"
        for name, p in chosen:
            part = lammps.read_dump(sdir / f"{name}.particles.dump")[0]
            con = lammps.read_dump(sdir / f"{name}.contacts.dump")[0]
            out.append((float(p), part, con))
        return out

    # -- output -----------------------------------------------------------------------------
    def write(self, out) -> Path:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        png = hx.save_figures(self.figures(), out, dpi=130)
        self._results["not_drawn"] = dict(self.not_drawn)
        atomic_write_text(out / "results.json", json.dumps(self._results, indent=2,
                                                           default=float) + "\n")
        atomic_write_text(out / "report.html", report_html(self, png))
        return out / "report.html"


def _fit_fixed_x(curve: SlipCurve, x: float) -> PowerLawFit:
    """One-parameter least squares for A at the theory exponent."""
    basis = 1.0 - (curve.pressure / curve.p_max) ** x
    a = float(np.dot(basis, curve.ns) / np.dot(basis, basis))
    fit = PowerLawFit()
    fit.p_max, fit.a, fit.x = curve.p_max, a, x
    return fit


def write_report(run_dirs, out=None, include_cut: bool = False) -> Path:
    """The report of ``run_dirs`` (default folder: the first one's ``report/``). A run with
    nothing to fit (no measured leg that reached its target, legs of one step) gets a page
    that says why and shows how each leg ended, with what can still be drawn."""
    run_dirs = [Path(d) for d in run_dirs]
    out = Path(out) if out else run_dirs[0] / "report"
    try:
        analysis = Analysis(run_dirs, include_cut=include_cut).compute()
    except Exception as exc:  # noqa: BLE001 - a degenerate run's report says what failed
        return _degenerate_report(run_dirs, out, f"{type(exc).__name__}: {exc}")
    return analysis.write(out)


def _degenerate_report(run_dirs: list[Path], out: Path, why: str) -> Path:
    """The page of runs that cannot be analysed: why, every leg's end, the hysteresis loop
    where the tables hold one."""
    out.mkdir(parents=True, exist_ok=True)
    tables = [read_table(d / "steps.csv") if (d / "steps.csv").exists() else {}
              for d in run_dirs]
    legs = [(str(d), e) for d, t in zip(run_dirs, tables) for e in leg_ends(t) or []]
    figs, not_drawn = {}, {"report": why}
    if any(len(t.get("seed", ())) for t in tables):
        fig, (ax,) = figures.figure(1, 4.6, 3.8)
        try:
            figures.draw_hysteresis(ax, join_tables([t for t in tables if t]))
            figs["hysteresis"] = fig
        except Exception as exc:  # noqa: BLE001
            not_drawn["hysteresis"] = f"{type(exc).__name__}: {exc}"
            plt.close(fig)
    png = hx.save_figures(figs, out, dpi=130)
    results = {"granslip_version": __version__, "runs": [str(d) for d in run_dirs],
               "not_drawn": not_drawn,
               "legs": [{"run": r, **dataclasses.asdict(e), "reached": e.reached}
                        for r, e in legs]}
    atomic_write_text(out / "results.json", json.dumps(results, indent=2) + "\n")
    atomic_write_text(out / "report.html", degenerate_html(results, png))
    return out / "report.html"
