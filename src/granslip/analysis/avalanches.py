r"""Avalanches of the quasistatic path against the theory (`granslip.protocol.avalanche`).

Per sweep point (``avalanches.csv`` and the step table), over its measured decompression
legs, with 95 % bootstrap intervals over legs (or, with ``resample = "packings"``, over
packings, each drawn with all its legs):

* avalanches per leg, and their rate per unit ln P in bands of P/Pmax (their onsets);
* the size distribution :math:`p(s) \propto s^{-\tau}` of the avalanches (maximum
  likelihood above ``s_min``), and the largest avalanche of a leg;
* the theory's exponents: :math:`d_s` of the mass–extent relation
  :math:`s \propto R^{d_s}`; :math:`\xi(P)`, the mean extent of the avalanches in a band,
  :math:`\xi \propto P^{-\nu/\psi}` with :math:`\psi` of P(strain) per leg, hence
  :math:`\nu`; the predicted :math:`x = \nu (d - d_s)/\psi` (d = 2) against the measured x of
  :math:`N_{\rm aval}(P)`, the sizes of the avalanches from Pmax down to P summed per leg
  (`schedules.SignedPowerLawFit`).

An avalanche's size s and extent R are, by default (``size = "participation"``), its
participation number and its |d|^4-weighted radius of gyration (`protocol.avalanche`), which
measure the rearranging core; ``size = "grains"`` uses the disks moved beyond
``slips.avalanche_length`` and their radius of gyration, which count the 1/r elastic far
field of the core too.
"""

from __future__ import annotations

import numpy as np

from granslip.analysis import quasistatic as qs
from granslip.analysis.fit import log_slope, size_exponent
from granslip.analysis.html import markdown_table
from granslip.analysis.schedules import SignedPowerLawFit, interval_text
from granslip.io import lammps
from granslip.io.rundir import read_table

NAN = float("nan")
BANDS = ((0.3, 1.0), (0.1, 0.3), (0.03, 0.1), (0.001, 0.03))  # of P/Pmax at the onset


def core_size(row: dict):
    """An avalanche's size: its participation number (tables before it: the disks moved);
    of a table, the column."""
    return row["participation"] if "participation" in row else row["grains"]


def largest_avalanche(run_dir, discard_cycles: int) -> tuple[dict, dict] | None:
    """The largest avalanche (`core_size`) of the measured legs of ``run_dir``: its row
    of ``avalanches.csv`` and its snapshot's particles (`lammps.read_dump`, with the
    non-affine displacement); None where there is none (or its snapshot is missing: runs
    before granslip 0.3 wrote none)."""
    path = run_dir / "avalanches.csv"
    table = read_table(path) if path.exists() else {}
    if not table or "snapshot" not in table:
        return None
    measured = np.flatnonzero(table["cycle"] >= discard_cycles)
    if not len(measured):
        return None
    k = int(measured[np.argmax(core_size(table)[measured])])
    row = {c: v[k] for c, v in table.items()}
    snap = (run_dir / "seeds" / f"seed_{int(row['seed'])}" / "snapshots"
            / f"{row['snapshot']}.particles.dump")
    if not snap.exists():
        return None
    return row, lammps.read_dump(snap)[0]


class AvalancheStudy:
    """The avalanches of a sweep's points (freud style: ``compute()``, then read ``rows``).

    ``points`` are ``(name, run directory, analysis)`` triples (`report.Analysis`,
    computed); a point without ``avalanches.csv`` is left out."""

    # (size, extent) columns of avalanches.csv per measure of size
    SIZES = {"participation": ("participation", "extent"), "grains": ("grains", "rg")}

    # what a bootstrap resample draws: legs, or packings (a leg's key: all legs of a seed)
    RESAMPLE = {"legs": None, "packings": "seed"}

    def __init__(self, samples: int = 500, s_min: int = 2, size: str = "participation",
                 resample: str = "legs"):
        if size not in self.SIZES:
            raise ValueError(f"AvalancheStudy: size = {size!r}; one of {list(self.SIZES)}")
        if resample not in self.RESAMPLE:
            raise ValueError(f"AvalancheStudy: resample = {resample!r}; one of "
                             f"{list(self.RESAMPLE)}")
        self.samples = samples
        self.resample = resample
        self.by = self.RESAMPLE[resample]
        self.s_min = s_min
        self.size = size
        self.size_column, self.extent_column = self.SIZES[size]

    def _legs(self, run_dir, a) -> list[dict]:
        table = read_table(run_dir / "avalanches.csv")
        legs = []
        for leg in a.legs:
            sel = (table["seed"] == leg["seed"]) & (table["cycle"] == leg["cycle"]) \
                if table else np.zeros(0, bool)
            aval = {k: v[sel] for k, v in table.items()} if table else {}
            legs.append({**leg, "aval": aval})
        return legs

    def compute(self, points) -> AvalancheStudy:
        rows = []
        size, ext = self.size_column, self.extent_column
        discrete = self.size == "grains"
        by = self.by
        for name, run_dir, a in points:
            if not (run_dir / "avalanches.csv").exists():
                continue
            legs = self._legs(run_dir, a)
            cfg = a.cfg
            psi = np.nanmean([qs.pressure_exponent(leg) for leg in legs])
            row = {"point": name, "law": cfg.contact.model, "N": cfg.system.n,
                   "eta": cfg.protocol.step_fraction, "stepper": cfg.protocol.stepper,
                   "legs": len(legs), "packings": len({leg["seed"] for leg in legs}),
                   "psi": float(psi), "size": self.size, "resample": self.resample}
            # tables without the columns (participation and extent: granslip 0.3) give NaN
            sized = _has(legs, size) and _has(legs, ext)

            def boot(stat, legs=legs, sized=sized):
                return qs.bootstrap(legs, stat, self.samples, by=by) if sized else (NAN, None)

            row["per_leg"] = qs.bootstrap(legs, _per_leg, self.samples, by=by)
            row["rate_per_ln_p"] = [
                {"band": list(b), **dict(zip(("rate", "ci95"), qs.bootstrap(
                    legs, _band_rate(b), self.samples, by=by)))}
                for b in BANDS]
            row["tau"] = boot(lambda ls: size_exponent(_cat(ls, size), self.s_min, discrete))
            row["largest_grains"] = float(max((_cat([leg], "grains").max(initial=0)
                                               for leg in legs), default=0))
            row["largest"] = float(max((_cat([leg], size).max(initial=0) for leg in legs),
                                       default=0)) if sized else NAN
            row["largest_per_leg"] = boot(lambda ls: _largest(ls, size))
            row["d_s"] = boot(lambda ls: _mass_extent(ls, size, ext, self.s_min))
            row["xi_slope"] = boot(lambda ls: _xi_slope(ls, size, ext, self.s_min))
            slope = row["xi_slope"][0]
            nu = -psi * slope if np.isfinite(slope) else float("nan")
            d_s = row["d_s"][0]
            row["nu"] = nu
            row["x_predicted"] = nu * (2.0 - d_s) / psi if np.isfinite(nu) else float("nan")
            fit = _aval_fit(legs, size, self.samples, by) if sized else None
            row["x_measured"] = (fit.x, fit.x_ci95) if fit else (NAN, None)
            row["a_measured"] = (fit.a, fit.a_ci95) if fit else (NAN, None)
            row["total_per_leg"] = boot(lambda ls: _total(ls, size))
            row["largest_near_unjamming"] = boot(lambda ls: _largest(ls, size, BANDS[-1]))
            row["energy_released_total"] = float(np.sum(_cat(legs, "energy_released")))
            row["cpu_seconds"] = float(sum(np.sum(t["wall_time"]) for t in a.tables))
            row["fallbacks"] = _fallbacks(legs) if cfg.protocol.stepper == "event" else None
            row["_sizes"] = _cat(legs, size)
            row["_legs"] = legs
            rows.append(row)
        rows.sort(key=lambda r: (r["law"], r["N"], r["stepper"], -r["eta"]))
        self.rows = rows
        self.convergence = []
        groups: dict = {}
        for r in rows:
            groups.setdefault((r["law"], r["N"], r["stepper"]), []).append(r)
        for key, rs in groups.items():
            if len(rs) >= 2:
                a, b = rs[-2], rs[-1]
                self.convergence.append({
                    "group": list(key), "etas": [a["eta"], b["eta"]],
                    "per_leg_separation": qs.separation(a["per_leg"], b["per_leg"]),
                    "band_separations": [qs.separation((x["rate"], x["ci95"]),
                                                       (y["rate"], y["ci95"]))
                                         for x, y in zip(a["rate_per_ln_p"],
                                                         b["rate_per_ln_p"])],
                    "tau_separation": qs.separation(a["tau"], b["tau"])})
        self.steppers = []  # relax against event at the same law, N and step
        by_step: dict = {}
        for r in rows:
            by_step.setdefault((r["law"], r["N"], r["eta"]), {})[r["stepper"]] = r
        for key, pair in by_step.items():
            if {"relax", "event"} <= set(pair):
                a, b = pair["relax"], pair["event"]
                self.steppers.append({
                    "group": list(key), "per_leg": [a["per_leg"][0], b["per_leg"][0]],
                    "per_leg_separation": qs.separation(a["per_leg"], b["per_leg"]),
                    "largest": [a["largest"], b["largest"]]})
        self.scaling = []
        by_n: dict = {}
        for r in rows:
            by_n.setdefault((r["law"], r["eta"], r["stepper"]), []).append(r)
        for key, rs in by_n.items():
            if len({r["N"] for r in rs}) >= 2:
                self.scaling.append({
                    "group": list(key), "N": [r["N"] for r in rs],
                    "per_leg_slope": _n_slope(rs, _per_leg, self.samples, by),
                    "total_slope": _n_slope(rs, lambda ls: _total(ls, size), self.samples,
                                            by),
                    "largest_slope": _n_slope(rs, lambda ls: _largest(ls, size),
                                              self.samples, by),
                    "largest_unjamming_slope": _n_slope(
                        rs, lambda ls: _largest(ls, size, BANDS[-1]), self.samples, by)})
        return self

    def results(self) -> dict:
        return {"rows": [{k: v for k, v in r.items() if not k.startswith("_")}
                         for r in self.rows], "convergence": self.convergence,
                "steppers": self.steppers,
                "scaling_with_N": self.scaling}

    def table(self) -> tuple[list[str], list[list[str]]]:
        head = ["law, N", "η", "legs", "avalanches per leg"] + [
            f"rate per ln P, P/Pmax in [{lo:g}, {hi:g}]" for lo, hi in BANDS] + [
            f"τ ({self.size})", f"largest ({self.size})", "largest (disks moved)", "d_s",
            "ν", "ψ", "x predicted", "x of N_aval", "A of N_aval", "N_aval per leg (end)",
            "largest near unjamming, per leg (P/Pmax < 0.03)",
            "event stepper's fallbacks per band: instability / numerical of the steps "
            "(+ steps where damped dynamics only finished a failed corrector)",
            "CPU time"]
        rows = []
        for r in self.rows:
            rows.append([f"{r['law']}, {r['N']}", f"{r['eta']:g}", str(r["legs"]),
                         interval_text(r["per_leg"], 3)]
                        + [interval_text((b["rate"], b["ci95"]), 2) for b in r["rate_per_ln_p"]]
                        + [interval_text(r["tau"], 3), _num(r["largest"]),
                           f"{r['largest_grains']:.0f}",
                           interval_text(r["d_s"], 3),
                           _num(r["nu"]), _num(r["psi"]), _num(r["x_predicted"]),
                           interval_text(r["x_measured"], 2), interval_text(r["a_measured"], 3),
                           interval_text(r["total_per_leg"], 3),
                           interval_text(r["largest_near_unjamming"], 3),
                           _fallback_text(r["fallbacks"]),
                           f"{int(r['cpu_seconds'] // 60)}m{int(r['cpu_seconds'] % 60):02d}s"])
        return head, rows

    def table_markdown(self) -> str:
        out = markdown_table(*self.table())

        def group(c):
            return ", ".join(map(str, c["group"]))

        if self.convergence:
            out += [""] + markdown_table(
                ["law, N, stepper", "two smallest η", "per leg apart", "rate apart, by band",
                 "τ apart"],
                [[group(c), f"{c['etas'][0]:g}, {c['etas'][1]:g}",
                  _num(c["per_leg_separation"]),
                  ", ".join(_num(s) for s in c["band_separations"]), _num(c["tau_separation"])]
                 for c in self.convergence])
        if self.steppers:
            out += [""] + markdown_table(
                ["law, N, η", "avalanches per leg, relax / event", "apart",
                 "largest, relax / event"],
                [[group(c), f"{_num(c['per_leg'][0])} / {_num(c['per_leg'][1])}",
                  _num(c["per_leg_separation"]),
                  f"{_num(c['largest'][0])} / {_num(c['largest'][1])}"]
                 for c in self.steppers])
        if self.scaling:
            out += [""] + markdown_table(
                ["law, η, stepper", "N", "avalanches per leg ~ N^a: a",
                 "N_aval per leg (end) ~ N^c: c", "largest per leg ~ N^b: b",
                 "largest near unjamming ~ N^b: b"],
                [[group(c), ", ".join(map(str, c["N"])),
                  interval_text(c["per_leg_slope"], 2), interval_text(c["total_slope"], 2),
                  interval_text(c["largest_slope"], 2),
                  interval_text(c["largest_unjamming_slope"], 2)]
                 for c in self.scaling])
        return "\n".join(out) + "\n"

    def draw(self, ax_rate, ax_size) -> None:
        """The rate per unit ln P against P/Pmax, and the sizes (avalanches per leg of at
        least s disks against s)."""
        for r in self.rows:
            label = f"{r['law']}, N = {r['N']}, η = {r['eta']:g}"
            mids = [np.sqrt(b["band"][0] * b["band"][1]) for b in r["rate_per_ln_p"]]
            rate = [b["rate"] for b in r["rate_per_ln_p"]]
            ax_rate.plot(mids, rate, "o-", ms=3, label=label)
            sizes = np.sort(r.get("_sizes", np.zeros(0)))[::-1]
            sizes = sizes[sizes > 0]
            if len(sizes):  # a handful of events: their rank plot, not a binned density
                ax_size.loglog(sizes, np.arange(1, len(sizes) + 1) / r["legs"], "o-", ms=3,
                               drawstyle="steps-post", label=label)
        ax_rate.set_xscale("log")
        ax_rate.set_xlabel("P / Pmax at the onset")
        ax_rate.set_ylabel("avalanches per leg per unit ln P")
        ax_size.set_xlabel("participation number, s" if self.size == "participation"
                           else "disks moved non-affinely, s")
        ax_size.set_ylabel("avalanches per leg moving at least s")
        for ax in (ax_rate, ax_size):
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=6, frameon=False)


def _has(legs, column: str) -> bool:
    return any(column in leg["aval"] for leg in legs)


def _fallbacks(legs) -> list[dict]:
    """Per band of P/Pmax (a step's pressure over its leg's turnaround), the event stepper's
    steps, those it left to damped dynamics by kind (`EventStepper.classify`), and those
    where damped dynamics finished a failed corrector without leaving the path."""
    out = []
    for lo, hi in BANDS:
        steps = instab = numer = finished = 0
        for leg in legs:
            if "fallback" not in leg:
                continue
            u = leg["pressure"] / leg["p_max"]
            sel = (u >= lo) & (u < hi)
            kinds = np.asarray(leg["fallback"][sel], str)
            steps += int(sel.sum())
            instab += int(np.char.startswith(kinds, "instability").sum())
            numer += int(np.char.startswith(kinds, "numerical").sum())
            if "dynamics_corrections" in leg:
                finished += int(np.count_nonzero(leg["dynamics_corrections"][sel] > 0))
        out.append({"band": [lo, hi], "steps": steps, "instability": instab,
                    "numerical": numer, "finished_by_dynamics": finished})
    return out


def _fallback_text(fallbacks) -> str:
    if fallbacks is None:
        return "n/a (relax)"
    return "; ".join(f"{f['instability']}/{f['numerical']} of {f['steps']}"
                     + (f" (+{f['finished_by_dynamics']})" if f["finished_by_dynamics"] else "")
                     for f in fallbacks)


def _per_leg(legs) -> float:
    return float(np.mean([_n(leg) for leg in legs]))


def _total(legs, size: str) -> float:
    """The mean over ``legs`` of the sizes of a leg's avalanches summed (N_aval at its end)."""
    return float(np.mean([_cat([leg], size).sum() for leg in legs]))


def _largest(legs, size: str, band=None) -> float:
    """The mean over ``legs`` of each leg's largest avalanche (0 for a leg without), of
    those with onsets in ``band`` of P/Pmax if given."""
    out = []
    for leg in legs:
        s = _cat([leg], size)
        if band is not None and len(s):
            u = leg["aval"]["p_start"] / leg["p_max"]
            s = s[(u >= band[0]) & (u < band[1])]
        out.append(s.max(initial=0))
    return float(np.mean(out))


def _n_slope(rows, stat, samples, by=None, seed=0):
    """The slope of log(stat) against log N over points, and its 95 % interval resampling
    each point's legs (with ``by``, its packings: `quasistatic.resample`; NaN where a stat
    is 0)."""
    n = np.array([r["N"] for r in rows], float)

    def slope(values):
        v = np.asarray(values, float)
        return float(np.polyfit(np.log(n), np.log(v), 1)[0]) if np.all(v > 0) else np.nan

    value = slope([stat(r["_legs"]) for r in rows])
    groups = [qs.leg_groups(r["_legs"], by) for r in rows]
    rng = np.random.default_rng(seed)
    boots = []
    for _ in range(samples):
        boots.append(slope([stat([r["_legs"][k] for k in qs.resample(rng, len(r["_legs"]), g)])
                            for r, g in zip(rows, groups)]))
    boots = np.array([b for b in boots if np.isfinite(b)])
    ci = [float(v) for v in np.percentile(boots, [2.5, 97.5])] if len(boots) > samples // 2 \
        else None
    return value, ci


def _n(leg) -> int:
    return len(leg["aval"].get("step", []))


def _cat(legs, key) -> np.ndarray:
    parts = [leg["aval"][key] for leg in legs if leg["aval"] and key in leg["aval"]]
    return np.concatenate(parts) if parts else np.zeros(0)


def _band_rate(band):
    lo, hi = band

    def stat(legs):
        count = 0
        for leg in legs:
            if leg["aval"]:
                u = leg["aval"]["p_start"] / leg["p_max"]
                count += int(np.count_nonzero((u >= lo) & (u < hi)))
        return count / (len(legs) * np.log(hi / lo))
    return stat


def _mass_extent(legs, size: str, ext: str, s_min: float) -> float:
    """d_s of s ~ R^d_s over the avalanches of at least ``s_min``."""
    s, rg = _cat(legs, size), _cat(legs, ext)
    keep = s >= s_min
    return log_slope(rg[keep], s[keep])


def _xi_slope(legs, size: str, ext: str, s_min: float) -> float:
    """d ln xi / d ln P: xi the mean extent of the avalanches of a band (of at least
    ``s_min``)."""
    p, rg, s = [], [], []
    for leg in legs:
        if leg["aval"]:
            p.append(leg["aval"]["p_start"] / leg["p_max"])
            rg.append(leg["aval"][ext])
            s.append(leg["aval"][size])
    if not p:
        return float("nan")
    p, rg, s = np.concatenate(p), np.concatenate(rg), np.concatenate(s)
    mids, xi = [], []
    for lo, hi in BANDS:
        sel = (p >= lo) & (p < hi) & (s >= s_min)
        if sel.sum() >= 2:
            mids.append(np.sqrt(lo * hi))
            xi.append(rg[sel].mean())
    return log_slope(mids, xi) if len(mids) >= 3 else float("nan")


def _aval_fit(legs, size: str, samples, by=None) -> SignedPowerLawFit | None:
    """The fit N_aval(P)/legs = A [1 - (P/Pmax)^x] of the avalanches' sizes, cumulated from
    Pmax down (per leg on a grid of P/Pmax, averaged); None without avalanches."""
    u = np.linspace(1e-3, 0.999, 200)
    curves = []
    for leg in legs:
        if leg["aval"]:
            uo = leg["aval"]["p_start"] / leg["p_max"]
            w = leg["aval"][size]
            curves.append(np.array([w[uo >= x].sum() for x in u], float))
        else:
            curves.append(np.zeros_like(u))
    per_leg = np.array(curves)
    if not per_leg.any():
        return None
    return SignedPowerLawFit(bootstrap=min(samples, 200)).compute(
        u, per_leg.mean(axis=0), 1.0, per_leg, qs.leg_groups(legs, by))


def _num(v) -> str:
    return "n/a" if v is None or not np.isfinite(v) else f"{v:.3g}"
