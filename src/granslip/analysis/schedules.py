r"""What sets the exponent of :math:`\mathcal N_s/C`: the decompression schedule.

In the quasistatic limit the contacts that slip in a step are the sliding population
:math:`n_{sl}(P)` (contacts that slide on while the packing unloads), so the cumulative count
of a leg is :math:`n_{sl}` summed over its steps. With :math:`P = c(\varepsilon -
\varepsilon_{\rm end})^\psi` along the leg and :math:`n_{sl} \propto P^\gamma`, a leg
decompressed in

* uniform strain steps (``decompress_step = "strain"``, the paper's):
  :math:`\mathcal N_s/C \propto P_{\max}^x - P^x` with :math:`x = 1/\psi + \gamma`;
* uniform pressure drops (``"pressure_drop"``): :math:`x = 1 + \gamma`;
* uniform relative steps (``"overlap"``, ``"pressure"``): :math:`x = \gamma`.

`ScheduleStudy` measures, per sweep point, :math:`\psi` (`quasistatic.pressure_exponent`) and
:math:`\gamma` (the log-binned slope of the slips of a step against P,
`step_count_exponent`) on each leg, the prediction of its schedule with a 95 % bootstrap
interval over legs, and the x of the paper's fit of the whole curve (`PowerLawFit`), and
says whether the fitted x lies in the prediction's interval.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from granslip.analysis import quasistatic as qs
from granslip.analysis.fit import theory_exponent
from granslip.analysis.html import markdown_table

SCHEDULES = {"strain": "uniform strain", "pressure_drop": "uniform ΔP",
             "overlap": "uniform Δδ/δ", "pressure": "uniform ΔP/P"}
PREDICTION = {"strain": "1/ψ + γ", "pressure_drop": "1 + γ", "overlap": "γ", "pressure": "γ"}
# N_s/C is reported at these P/Pmax (and at the end of the leg)
LEVELS = (0.5, 0.1)


def predicted_exponent(schedule: str, psi: float, gamma: float) -> float:
    """The exponent x of N_s/C of a leg decompressed with ``schedule`` (a
    ``protocol.decompress_step``) when P ~ (strain - end)^psi and n_sl ~ P^gamma."""
    if schedule == "strain":
        return 1.0 / psi + gamma
    if schedule == "pressure_drop":
        return 1.0 + gamma
    return gamma


def step_count_exponent(leg: dict, window=qs.WINDOW, bins: int = 8) -> float:
    """gamma of one leg: the slope of log(slips of a step) against log P (steps binned in
    log P, each at the geometric middle of the pressures it crossed) for P/Pmax in the
    window; in the quasistatic limit the slips of a step are n_sl(P)."""
    p_prev = np.concatenate([[leg["p_max"]], leg["pressure"][:-1]])
    mid = np.sqrt(np.clip(p_prev, 1e-300, None) * np.clip(leg["pressure"], 1e-300, None))
    sel = qs._in_window({"pressure": mid, "p_max": leg["p_max"]}, window)
    # a condensed leg's "step" sums several (`store.condense`): its mean per step
    per_step = leg["slips"] / leg.get("step_count", 1)
    return qs.rate_exponent([(mid[sel], per_step[sel].astype(float))], bins)


def sliding_population(legs: list[dict], window=qs.WINDOW) -> dict:
    """What the step ends show of the sliding population, over the steps in the window:
    the median fraction of the contacts at the Coulomb limit at a step's end
    (``sliding_end``) against the median fraction that slid during a step, and the contacts
    that started and stopped sliding per unit ln P (mean over legs, 95 % interval). A
    relaxation leaves most sliding contacts just below the cap, so the end fraction
    under-counts n_sl; the slips of a step count it in the small-step limit."""
    if not legs or "sliding_end" not in legs[0]:
        return {}
    ends, starts, stops = [], [], []
    for leg in legs:
        sel = qs._in_window(leg, window)
        p_prev = np.concatenate([[leg["p_max"]], leg["pressure"][:-1]])
        dlnp = np.log(np.clip(p_prev[sel], 1e-300, None)) - np.log(
            np.clip(leg["pressure"][sel], 1e-300, None))
        span = float(dlnp.sum())
        ends.append(leg["sliding_end"][sel] / np.maximum(leg["contacts"][sel], 1))
        if span > 0:
            starts.append(float(leg["started_sliding"][sel].sum()) / span)
            stops.append(float(leg["stopped_sliding"][sel].sum()) / span)
    return {"sliding_end_fraction_median": float(np.median(np.concatenate(ends))),
            "started_per_ln_p": qs.mean_interval(np.array(starts)),
            "stopped_per_ln_p": qs.mean_interval(np.array(stops))}


def _shape(u: np.ndarray, x: float) -> np.ndarray:
    """(1 - u^x)/x, continuous through x = 0 (where it is -ln u)."""
    lu = np.log(u)
    return -lu if abs(x) < 1e-9 else -np.expm1(x * lu) / x


class SignedPowerLawFit:
    """The paper's N_s/C = A [1 - (P/Pmax)^x] written as B (1 - u^x)/x with B = A x, u =
    P/Pmax, so that x may be zero (B ln(Pmax/P)) or negative (a count that grows faster than
    logarithmically as P falls, as uniform relative steps give when n_sl grows on
    unloading); for x > 0 the same least squares as `fit.PowerLawFit`. Unweighted, over the
    leg-mean curve; ``x_ci95`` and ``a_ci95`` are 95 % bootstrap intervals over legs.

    With a ``window`` of P/Pmax the curve is fitted there only, with a free offset
    (N_s/C = c + B (1 - u^x)/x): the exponent of the count's rate in the window, where psi
    and gamma are measured, without the leg's first and last steps."""

    X_RANGE = (-3.0, 10.0)

    def __init__(self, bootstrap: int = 200, seed: int = 0, window=None):
        self.bootstrap = bootstrap
        self.seed = seed
        self.window = window

    def _profile(self, u, y) -> tuple[float, float]:
        offset = self.window is not None

        def cost(x):
            g = _shape(u, x)
            if offset:
                m = np.column_stack([np.ones_like(g), g])
                coef = np.linalg.lstsq(m, y, rcond=None)[0]
                return float(np.sum((y - m @ coef) ** 2)), float(coef[1])
            b = float(np.dot(g, y) / np.dot(g, g))
            return float(np.sum((y - b * g) ** 2)), b

        grid = np.linspace(*self.X_RANGE, 27)
        k = int(np.argmin([cost(x)[0] for x in grid]))
        lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
        res = minimize_scalar(lambda x: cost(x)[0], bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-6})
        return float(res.x), cost(float(res.x))[1]

    def compute(self, p: np.ndarray, y: np.ndarray, p_max: float,
                per_leg: np.ndarray | None = None, groups=None) -> SignedPowerLawFit:
        """Fit ``y`` (the leg-mean curve at pressures ``p``); ``per_leg`` (a curve per leg)
        gives the intervals, resampling legs, or with ``groups`` (a label per leg) whole
        groups (`quasistatic.resample`)."""
        lo, hi = self.window or (0.0, 1.0)
        sel = (p > max(lo, 0.0) * p_max) & (p < hi * p_max) & (p < p_max)
        u = p[sel] / p_max
        self.x, self.b = self._profile(u, y[sel])
        self.a = self.b / self.x if self.x != 0 else float("inf")
        self.x_ci95 = self.a_ci95 = None
        if per_leg is not None and len(per_leg) >= 2 and self.bootstrap > 0:
            rng = np.random.default_rng(self.seed)
            boot = []
            for _ in range(self.bootstrap):
                pick = qs.resample(rng, len(per_leg), groups)
                x, b = self._profile(u, per_leg[pick].mean(axis=0)[sel])
                boot.append((x, b / x if x != 0 else np.nan))
            boot = np.array(boot)
            self.x_ci95 = [float(v) for v in np.percentile(boot[:, 0], [2.5, 97.5])]
            if np.all(np.isfinite(boot[:, 1])):
                self.a_ci95 = [float(v) for v in np.percentile(boot[:, 1], [2.5, 97.5])]
        return self


def _step_size(cfg) -> str:
    pc = cfg.protocol
    if pc.decompress_step == "strain":
        return f"Δε = {pc.decompress_strain_step:g}"
    if pc.decompress_step == "pressure_drop":
        return f"ΔP = {pc.step_fraction:g} P_turn"
    return f"η = {pc.step_fraction:g}"


class ScheduleStudy:
    """The schedule test over the points of a sweep (freud style: ``compute()``, then read
    ``rows``, ``groups`` and ``figure``).

    ``points`` are ``(name, analysis)`` pairs (`report.Analysis`, computed). Rows are grouped
    by (law, N); within a group by schedule, the steps from large to small.
    """

    def __init__(self, samples: int = 1000, bootstrap: int = 200):
        self.samples = samples
        self.bootstrap = bootstrap

    def compute(self, points) -> ScheduleStudy:
        rows = []
        for name, a in points:
            cfg = a.cfg
            schedule = cfg.protocol.decompress_step
            legs = a.legs
            psi_leg = np.array([qs.pressure_exponent(leg) for leg in legs])
            gamma_leg = np.array([step_count_exponent(leg) for leg in legs])
            pred_leg = np.array([predicted_exponent(schedule, p, g)
                                 for p, g in zip(psi_leg, gamma_leg)])
            ok = np.isfinite(pred_leg)
            pred, pred_ci = (qs.mean_interval(pred_leg[ok], self.samples) if ok.any()
                             else (float("nan"), None))
            c = a.curve
            fit = SignedPowerLawFit(self.bootstrap).compute(c.pressure, c.ns / c.c, c.p_max,
                                                            c.per_leg / c.c)
            local = SignedPowerLawFit(self.bootstrap, window=qs.WINDOW).compute(
                c.pressure, c.ns / c.c, c.p_max, c.per_leg / c.c)
            inside = _overlap(pred_ci, fit.x_ci95)
            inside_local = _overlap(pred_ci, local.x_ci95)
            law = cfg.contact.law()
            rows.append({
                "point": name, "law": cfg.contact.model, "N": cfg.system.n,
                "schedule": schedule, "step": _step_size(cfg), "legs": len(legs),
                "C": a.curve.c,
                "ns_over_c": {f"{u:g}": qs.ns_over_c(legs, u) for u in LEVELS}
                | {"end": qs.ns_over_c(legs)},
                "x": fit.x, "x_ci95": fit.x_ci95, "A_over_C": fit.a,
                "A_over_C_ci95": fit.a_ci95, "B_over_C": fit.b,
                "x_window": local.x, "x_window_ci95": local.x_ci95,
                "x_window_within_prediction": inside_local,
                "psi": qs.mean_interval(psi_leg[np.isfinite(psi_leg)], self.samples),
                "gamma": qs.mean_interval(gamma_leg[np.isfinite(gamma_leg)], self.samples),
                "x_predicted": pred, "x_predicted_ci95": pred_ci,
                "prediction": PREDICTION.get(schedule, "?"), "x_within_prediction": inside,
                "x_theory": theory_exponent(law.alpha),
                # the paper's form at the theory's x, its amplitude fitted
                "A_over_C_at_theory_x": a.fit_theory_x.a / a.curve.c,
                "slipped_fraction_median": float(np.median(np.concatenate(
                    [leg["slipped_fraction"][qs._in_window(leg, qs.WINDOW)] for leg in legs]))),
                "sliding": sliding_population(legs),
                "cpu_seconds": a.cpu_seconds,
                "_curve": a.curve, "_legs": legs,
            })
        order = list(SCHEDULES)
        rows.sort(key=lambda r: (r["law"], r["N"], order.index(r["schedule"])
                                 if r["schedule"] in order else 9, r["C"]))
        self.rows = rows
        self.groups = {}
        for r in rows:
            self.groups.setdefault((r["law"], r["N"]), {}).setdefault(r["schedule"], []).append(r)
        self.convergence = []
        for (law, n), by in self.groups.items():
            for schedule, rs in by.items():
                # each step against the next smaller one, on the same packings
                for a, b in zip(rs[:-1], rs[1:]):
                    sep = qs.separation(a["ns_over_c"]["end"], b["ns_over_c"]["end"])
                    paired = qs.paired_difference(a["_legs"], b["_legs"], qs.leg_ns_over_c,
                                                  self.samples)
                    self.convergence.append({"law": law, "N": n, "schedule": schedule,
                                             "steps": [a["step"], b["step"]],
                                             "separation_end": sep, "paired_end": paired})
        return self

    # -- reading ----------------------------------------------------------------------------
    def results(self) -> dict:
        return {"rows": [{k: v for k, v in r.items() if not k.startswith("_")}
                         for r in self.rows], "convergence": self.convergence}

    def table(self) -> tuple[list[str], list[list[str]]]:
        """The schedule test as (header, rows of text)."""
        head = ["law, N", "schedule", "step", "legs", "C", "N_s/C at P/Pmax = 0.5",
                "N_s/C (end)", "x fitted", "A", "ψ", "γ", "x predicted", "overlap",
                f"x in {qs.WINDOW[0]:g} < P/Pmax < {qs.WINDOW[1]:g}", "overlap",
                "CPU time"]
        rows = []
        for r in self.rows:
            rows.append([
                f"{r['law']}, {r['N']}", SCHEDULES.get(r["schedule"], r["schedule"]),
                r["step"], str(r["legs"]), f"{r['C']:.0f}",
                interval_text(r["ns_over_c"]["0.5"], 3), interval_text(r["ns_over_c"]["end"], 3),
                interval_text((r["x"], r["x_ci95"]), 2),
                interval_text((r["A_over_C"], r["A_over_C_ci95"]), 3),
                interval_text(r["psi"], 3), interval_text(r["gamma"], 2),
                f"{r['prediction']} = "
                + interval_text((r["x_predicted"], r["x_predicted_ci95"]), 2),
                _YES[r["x_within_prediction"]],
                interval_text((r["x_window"], r["x_window_ci95"]), 2),
                _YES[r["x_window_within_prediction"]], _duration(r["cpu_seconds"])])
        return head, rows

    def sliding_table(self) -> tuple[list[str], list[list[str]]]:
        """The sliding population as the step ends show it (`sliding_population`)."""
        head = ["law, N", "schedule", "step", "slid in a step", "at the limit at the end",
                "started sliding per ln P", "stopped sliding per ln P"]
        rows = []
        for r in self.rows:
            sl = r["sliding"]
            if sl:
                rows.append([f"{r['law']}, {r['N']}", SCHEDULES.get(r["schedule"], "?"),
                             r["step"], f"{r['slipped_fraction_median']:.3f}",
                             f"{sl['sliding_end_fraction_median']:.3f}",
                             interval_text(sl["started_per_ln_p"], 3),
                             interval_text(sl["stopped_per_ln_p"], 3)])
        return head, rows

    def convergence_table(self) -> tuple[list[str], list[list[str]]]:
        """Each step against the next smaller one: N_s/C(end) paired by packing and cycle
        (`quasistatic.paired_difference`), and the unpaired separation beside it."""
        head = ["law, N", "schedule", "steps", "N_s/C(end) change, paired [95 %]",
                "lower in", "sign test p", "unpaired (half-widths)"]
        rows = []
        for c in self.convergence:
            p = c["paired_end"]
            rows.append([
                f"{c['law']}, {c['N']}", SCHEDULES.get(c["schedule"], c["schedule"]),
                f"{c['steps'][0]} → {c['steps'][1]}",
                "n/a" if p is None else
                interval_text((100 * p["change"], None if p["change_ci95"] is None
                               else [100 * v for v in p["change_ci95"]]), 2) + " %",
                "n/a" if p is None else f"{p['lower']} of {p['pairs']}",
                "n/a" if p is None else f"{p['sign_test_p']:.2g}",
                "n/a" if c["separation_end"] is None else f"{c['separation_end']:.2f}"])
        return head, rows

    def exponent_tables(self) -> list[tuple[str, list[str], list[list[str]]]]:
        """Per (law, N): the fitted x against the schedule's prediction, as (title, header,
        rows) narrow enough for a docs page."""
        window = f"x in {qs.WINDOW[0]:g} < P/Pmax < {qs.WINDOW[1]:g}"
        out = []
        for (law, n), by in self.groups.items():
            rows = [[f"{SCHEDULES.get(r['schedule'], r['schedule'])} ({r['prediction']})",
                     r["step"], interval_text((r["x"], r["x_ci95"]), 2),
                     interval_text((r["x_predicted"], r["x_predicted_ci95"]), 2),
                     _YES[r["x_within_prediction"]],
                     interval_text((r["x_window"], r["x_window_ci95"]), 2),
                     _YES[r["x_window_within_prediction"]]]
                    for rs in by.values() for r in rs]
            out.append((f"{law}, N = {n}", ["schedule (prediction)", "step", "x, whole leg",
                                            "x predicted", "overlap", window, "overlap"], rows))
        return out

    def measures_table(self) -> tuple[list[str], list[list[str]]]:
        """Per point: C, N_s/C at the end, A, ψ, γ and the CPU time."""
        head = ["law, N", "step", "C", "N_s/C (end)", "ψ", "γ", "CPU time"]
        rows = [[f"{r['law']}, {r['N']}", r["step"], f"{r['C']:.0f}",
                 interval_text(r["ns_over_c"]["end"], 3), interval_text(r["psi"], 3),
                 interval_text(r["gamma"], 2), _duration(r["cpu_seconds"])] for r in self.rows]
        return head, rows

    def table_markdown(self, sliding: bool = True) -> str:
        """The schedule test as markdown tables of at most seven columns (what the CLI
        prints and the docs' study page shows): per (law, N) the exponent against its
        prediction, then every point's measures, the convergence in the step (paired) and,
        with ``sliding``, the sliding population."""
        out = []
        for title, head, rows in self.exponent_tables():
            out += [f"**{title}**", ""] + markdown_table(head, rows) + [""]
        tables = [self.measures_table(), self.convergence_table()]
        for head, rows in tables + ([self.sliding_table()] if sliding else []):
            if rows:
                out += markdown_table(head, rows) + [""]
        return "\n".join(out)

    def draw(self, ax, law: str, n: int) -> None:
        """N_s/C against P/Pmax of each schedule at its smallest step, with the paper's curve
        A [1 - (P/Pmax)^x] at the theory's x (A fitted to the uniform-strain curve)."""
        by = self.groups.get((law, n), {})
        colours = {"strain": "tab:red", "pressure_drop": "tab:blue", "overlap": "tab:green",
                   "pressure": "tab:olive"}
        for schedule, rs in by.items():
            r = rs[-1]
            c = r["_curve"]
            u = c.pressure / c.p_max
            ax.plot(u, c.ns / c.c, color=colours.get(schedule, "k"),
                    label=f"{SCHEDULES.get(schedule, schedule)} ({r['step']}): "
                          f"x = {r['x']:.2f}")
        ref = (by.get("strain") or next(iter(by.values()), [None]))[-1]
        if ref is not None:
            uu = np.linspace(0.0, 1.0, 100)
            ax.plot(uu, ref["A_over_C_at_theory_x"] * (1 - uu ** ref["x_theory"]), "k--",
                    label=f"the paper's A [1 - (P/Pmax)^x] at x = {ref['x_theory']:.2f}")
        ax.set_xlabel("P / Pmax")
        ax.set_ylabel(r"$\mathcal{N}_s / C$")
        ax.set_title(f"{law}, N = {n}: each schedule at its smallest step", fontsize=9)
        ax.legend(fontsize=6)


_YES = {True: "yes", False: "no", None: "n/a"}



def _overlap(a, b) -> bool | None:
    """Whether two intervals overlap (None without both)."""
    if a is None or b is None:
        return None
    return bool(a[0] <= b[1] and b[0] <= a[1])


def _duration(seconds: float) -> str:
    return f"{int(seconds // 60)}m{int(seconds % 60):02d}s"


def interval_text(v, digits: int) -> str:
    """(mean, 95 % interval or None) as text: "m [lo, hi]", "m", or "n/a"."""
    mean, ci = v
    if mean is None or not np.isfinite(mean):
        return "n/a"
    text = f"{mean:.{digits}g}"
    return text if ci is None else f"{text} [{ci[0]:.{digits}g}, {ci[1]:.{digits}g}]"
