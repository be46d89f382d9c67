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
field of the core too; ``size = "cores"`` counts each rearranging core of a step
(``cores.csv``, `protocol.avalanche.nonaffine_cores`) as one avalanche, of its disks (of
large D2min) and their radius of gyration, above at least ``slips.core_disks``.
"""

from __future__ import annotations

import numpy as np

from granslip.analysis import quasistatic as qs
from granslip.analysis.avalanche_stats import (
    BANDS,
    above,
    aval_fit,
    band_rate,
    cat,
    count,
    drops,
    fallback_text,
    fallbacks,
    first_legs_matched,
    has_column,
    largest,
    mass_extent,
    n_slope,
    onsets_from,
    per_leg,
    rearranging,
    resolution,
    total,
    xi_slope,
)
from granslip.analysis.fit import size_exponent
from granslip.analysis.html import markdown_table
from granslip.analysis.schedules import interval_text
from granslip.protocol.packing import scaled_box

NAN = float("nan")


class AvalancheStudy:
    """The avalanches of a sweep's points (freud style: ``compute()``, then read ``rows``).

    ``points`` are ``(name, run directory, analysis)`` triples (`report.Analysis`,
    computed); a point without ``avalanches.csv`` is left out. Points of different
    resolutions (`avalanche_stats.resolution`) are compared above ``margin`` times the
    coarsest (2: beyond the octave where a coarser step sees fewer of the drops). With
    ``rearranging``, only the avalanches that moved a disk by ``slips.avalanche_length``
    (`avalanche_stats.rearranging`); the table counts those per leg either way."""

    # per measure of size: the table it is read from, its size and extent columns, and the
    # column of disks its largest moved
    SIZES = {"participation": ("avalanches.csv", "participation", "extent", "grains"),
             "grains": ("avalanches.csv", "grains", "rg", "grains"),
             "cores": ("cores.csv", "disks", "rg", "disks")}

    # what a bootstrap resample draws: legs, or packings (a leg's key: all legs of a seed)
    RESAMPLE = {"legs": None, "packings": "seed"}

    def __init__(self, samples: int = 500, s_min: int = 2, size: str = "participation",
                 resample: str = "legs", margin: float = 1.0, rearranging: bool = False):
        if size not in self.SIZES:
            raise ValueError(f"AvalancheStudy: size = {size!r}; one of {list(self.SIZES)}")
        if resample not in self.RESAMPLE:
            raise ValueError(f"AvalancheStudy: resample = {resample!r}; one of "
                             f"{list(self.RESAMPLE)}")
        if not margin >= 1:
            raise ValueError(f"AvalancheStudy: margin = {margin!r}; at least 1 (points are "
                             "compared above margin times the coarsest resolution)")
        self.margin, self.rearranging = margin, rearranging
        self.samples = samples
        self.resample = resample
        self.by = self.RESAMPLE[resample]
        self.s_min = s_min
        self.size = size
        self.table_name, self.size_column, self.extent_column, self.moved_column = \
            self.SIZES[size]

    def _legs(self, a) -> list[dict]:
        table = a.records(self.table_name.removesuffix(".csv"))
        legs = []
        for leg in a.legs:
            sel = (table["seed"] == leg["seed"]) & (table["cycle"] == leg["cycle"]) \
                if table else np.zeros(0, bool)
            aval = {k: v[sel] for k, v in table.items()} if table else {}
            if "jump_size" in aval:
                aval["drop"] = drops(aval, a.cfg.protocol, a.cfg.system.n)
            legs.append({**leg, "aval": aval})
        return rearranging(legs, a.cfg.slips.avalanche_length) if self.rearranging else legs

    def compute(self, points) -> AvalancheStudy:
        rows = []
        size, ext = self.size_column, self.extent_column
        discrete = self.size != "participation"
        by = self.by
        for name, _, a in points:
            if not a.has_records(self.table_name.removesuffix(".csv")):
                continue
            legs = self._legs(a)
            cfg = a.cfg
            psi = np.nanmean([qs.pressure_exponent(leg) for leg in legs])
            row = {"point": name, "law": cfg.contact.model, "N": cfg.system.n,
                   "eta": cfg.protocol.step_fraction, "stepper": cfg.protocol.stepper,
                   "legs": len(legs), "packings": len({leg["seed"] for leg in legs}),
                   "psi": float(psi), "size": self.size, "resample": self.resample,
                   "resolution": resolution(cfg),
                   "event_down_to": cfg.protocol.event_down_to
                   if cfg.protocol.stepper == "event" else 0.0,
                   "event_conditioning": cfg.protocol.event_conditioning
                   if cfg.protocol.stepper == "event" else None}
            # tables without the columns (participation and extent: granslip 0.3) give NaN
            sized = has_column(legs, size) and has_column(legs, ext)

            def boot(stat, legs=legs, sized=sized):
                return qs.bootstrap(legs, stat, self.samples, by=by) if sized else (NAN, None)

            row["per_leg"] = qs.bootstrap(legs, per_leg, self.samples, by=by)
            row["rearranging_per_leg"] = row["per_leg"] if self.rearranging else qs.bootstrap(
                rearranging(legs, cfg.slips.avalanche_length), per_leg, self.samples, by=by)
            row["rate_per_ln_p"] = [
                {"band": list(b), **dict(zip(("rate", "ci95"), qs.bootstrap(
                    legs, band_rate(b), self.samples, by=by)))}
                for b in BANDS]
            # a core holds at least slips.core_disks disks: the sizes start there
            s_min = max(self.s_min, cfg.slips.core_disks) if self.size == "cores" \
                else self.s_min
            row["s_min"] = s_min
            row["tau"] = boot(lambda ls, s_min=s_min: size_exponent(cat(ls, size), s_min,
                                                                    discrete))
            row["largest_grains"] = float(max((cat([leg], self.moved_column).max(initial=0)
                                               for leg in legs), default=0))
            row["largest"] = float(max((cat([leg], size).max(initial=0) for leg in legs),
                                       default=0)) if sized else NAN
            row["largest_per_leg"] = boot(lambda ls: largest(ls, size))
            row["d_s"] = boot(lambda ls, s_min=s_min: mass_extent(ls, size, ext, s_min))
            row["xi_slope"] = boot(lambda ls, s_min=s_min: xi_slope(ls, size, ext, s_min))
            slope = row["xi_slope"][0]
            nu = -psi * slope if np.isfinite(slope) else float("nan")
            d_s = row["d_s"][0]
            row["nu"] = nu
            row["x_predicted"] = nu * (2.0 - d_s) / psi if np.isfinite(nu) else float("nan")
            fit = aval_fit(legs, size, self.samples, by) if sized else None
            row["x_measured"] = (fit.x, fit.x_ci95) if fit else (NAN, None)
            row["a_measured"] = (fit.a, fit.a_ci95) if fit else (NAN, None)
            row["total_per_leg"] = boot(lambda ls: total(ls, size))
            row["largest_near_unjamming"] = boot(lambda ls: largest(ls, size, BANDS[-1]))
            row["energy_released_total"] = float(np.sum(cat(legs, "energy_released")))
            row["cpu_seconds"] = a.cpu_seconds
            row["fallbacks"] = (fallbacks(legs, cfg.protocol.event_down_to)
                                if cfg.protocol.stepper == "event" else None)
            row["_sizes"] = cat(legs, size)
            row["_legs"] = legs
            row["_periodic_width"] = (scaled_box(cfg.system.n, cfg.system.box)[0]
                                      if cfg.system.side_walls == "periodic" else None)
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
                common = _common([a, b])
                at = [self._at(r, per_leg, common) for r in (a, b)]
                bands = [[self._at(r, band_rate(band), common) for r in (a, b)]
                         for band in BANDS]
                self.convergence.append({
                    "group": list(key), "etas": [a["eta"], b["eta"]],
                    "per_leg_separation": qs.separation(a["per_leg"], b["per_leg"]),
                    # the same packings at both steps: the count per leg, leg by leg
                    "per_leg_paired": qs.paired_difference(a["_legs"], b["_legs"], count,
                                                           self.samples, relative=False),
                    "band_separations": [qs.separation((x["rate"], x["ci95"]),
                                                       (y["rate"], y["ci95"]))
                                         for x, y in zip(a["rate_per_ln_p"],
                                                         b["rate_per_ln_p"])],
                    "tau_separation": qs.separation(a["tau"], b["tau"]),
                    "common_resolution": common, "per_leg_common": at,
                    "per_leg_common_separation": qs.separation(*at),
                    "band_separations_common": [qs.separation(*x) for x in bands]})
        self.steppers = []  # relax against event at the same law, N and step
        by_step: dict = {}
        for r in rows:
            by_step.setdefault((r["law"], r["N"], r["eta"]), {})[r["stepper"]] = r
        for key, pair in by_step.items():
            if {"relax", "event"} <= set(pair):
                a, b = pair["relax"], pair["event"]
                common = _common([a, b])
                at = [self._at(r, per_leg, common) for r in (a, b)]
                # where the event point's steps below event_down_to were relax steps, the
                # steppers meet in the event range only
                low = b["event_down_to"]
                ranged = [qs.bootstrap(onsets_from(r["_legs"], low), per_leg, self.samples,
                                       by=self.by) for r in (a, b)]
                self.steppers.append({
                    "group": list(key), "per_leg": [a["per_leg"][0], b["per_leg"][0]],
                    "per_leg_separation": qs.separation(a["per_leg"], b["per_leg"]),
                    "largest": [a["largest"], b["largest"]],
                    "common_resolution": common, "per_leg_common": at,
                    "per_leg_common_separation": qs.separation(*at),
                    "event_down_to": low, "per_leg_event_range": ranged,
                    "per_leg_event_range_separation": qs.separation(*ranged),
                    "band_separations_event_range": [
                        qs.separation((x["rate"], x["ci95"]), (y["rate"], y["ci95"]))
                        for x, y in zip(a["rate_per_ln_p"], b["rate_per_ln_p"])
                        if x["band"][0] >= low],
                    # one state, two steppers: the same rearrangements? (cores have centres)
                    "first_legs_matched": first_legs_matched(a["_legs"], b["_legs"], low,
                                                             a["_periodic_width"])
                    if self.size == "cores" and b["event_conditioning"] is False else None})
        self.scaling = []
        by_n: dict = {}
        for r in rows:
            by_n.setdefault((r["law"], r["eta"], r["stepper"]), []).append(r)
        finest: dict = {}  # per law and stepper, each N's point of the finest resolution
        for r in rows:
            if np.isfinite(r["resolution"]):
                best = finest.setdefault((r["law"], "finest", r["stepper"]), {})
                if r["N"] not in best or r["resolution"] < best[r["N"]]["resolution"]:
                    best[r["N"]] = r
        for key, best in finest.items():
            rs = sorted(best.values(), key=lambda r: r["N"])
            if len({r["eta"] for r in rs}) > 1:  # else it is one of the groups of one eta
                by_n[key] = rs
        for key, rs in by_n.items():
            if len({r["N"] for r in rs}) >= 2:
                self.scaling.append(self._scaling(key, rs))
        return self

    def _above(self, legs, common: float):
        """The legs with only the avalanches that points of the common resolution
        ``common`` are compared on: drops of at least ``margin`` times it (`above`)."""
        return above(legs, self.margin * common)

    def _at(self, row, stat, common: float):
        """``stat`` of the point's legs compared at the common resolution ``common``
        (`_above`), and its interval."""
        return qs.bootstrap(self._above(row["_legs"], common), stat, self.samples, by=self.by)

    def _scaling(self, key, rs) -> dict:
        """Slopes against N of a group of points, each point with all its avalanches and, at
        the group's common resolution, with those every point resolves."""
        size, by = self.size_column, self.by
        common = _common(rs)

        def cut(stat):
            return lambda ls: stat(self._above(ls, common))

        return {
            "group": list(key), "N": [r["N"] for r in rs], "etas": [r["eta"] for r in rs],
            "per_leg_slope": n_slope(rs, per_leg, self.samples, by),
            "total_slope": n_slope(rs, lambda ls: total(ls, size), self.samples, by),
            "largest_slope": n_slope(rs, lambda ls: largest(ls, size), self.samples, by),
            "largest_unjamming_slope": n_slope(
                rs, lambda ls: largest(ls, size, BANDS[-1]), self.samples, by),
            "common_resolution": common,
            "per_leg_common": [per_leg(self._above(r["_legs"], common)) for r in rs],
            "per_leg_slope_common": n_slope(rs, cut(per_leg), self.samples, by),
            "total_slope_common": n_slope(rs, cut(lambda ls: total(ls, size)), self.samples,
                                          by)}

    def results(self) -> dict:
        return {"rows": [{k: v for k, v in r.items() if not k.startswith("_")}
                         for r in self.rows], "convergence": self.convergence,
                "steppers": self.steppers,
                "scaling_with_N": self.scaling}

    def table(self) -> tuple[list[str], list[list[str]]]:
        head = ["law, N", "η", "legs", "smallest drop detected (disks' worth)",
                "avalanches per leg", "of them rearranging (a disk moved ≥ "
                "slips.avalanche_length)"] + [
            f"rate per ln P, P/Pmax in [{lo:g}, {hi:g}]" for lo, hi in BANDS] + [
            f"τ ({self.size})", f"largest ({self.size})",
            "largest (disks of a core)" if self.size == "cores" else "largest (disks moved)",
            "d_s",
            "ν", "ψ", "x predicted", "x of N_aval", "A of N_aval", "N_aval per leg (end)",
            "largest near unjamming, per leg (P/Pmax < 0.03)",
            "event stepper's fallbacks per band: instability / numerical of the steps "
            "(+ steps where damped dynamics only finished a failed corrector)",
            "CPU time"]
        rows = []
        for r in self.rows:
            stepper = "" if r["stepper"] == "relax" else f", {r['stepper']}"
            rows.append([f"{r['law']}, {r['N']}{stepper}", f"{r['eta']:g}", str(r["legs"]),
                         _num(r["resolution"]), interval_text(r["per_leg"], 3),
                         interval_text(r["rearranging_per_leg"], 3)]
                        + [interval_text((b["rate"], b["ci95"]), 2) for b in r["rate_per_ln_p"]]
                        + [interval_text(r["tau"], 3), _num(r["largest"]),
                           f"{r['largest_grains']:.0f}",
                           interval_text(r["d_s"], 3),
                           _num(r["nu"]), _num(r["psi"]), _num(r["x_predicted"]),
                           interval_text(r["x_measured"], 2), interval_text(r["a_measured"], 3),
                           interval_text(r["total_per_leg"], 3),
                           interval_text(r["largest_near_unjamming"], 3),
                           fallback_text(r["fallbacks"]),
                           f"{int(r['cpu_seconds'] // 60)}m{int(r['cpu_seconds'] % 60):02d}s"])
        return head, rows

    def table_markdown(self) -> str:
        out = markdown_table(*self.table())

        def group(c):
            return ", ".join(map(str, c["group"]))

        m = f"{self.margin:g}"

        if self.convergence:
            out += [""] + markdown_table(
                ["law, N, stepper", "two smallest η", "change per leg, paired [95 %]",
                 "lower / higher in", "sign test p"],
                [[group(c), f"{c['etas'][0]:g}, {c['etas'][1]:g}"] + _paired_cells(
                    c["per_leg_paired"]) for c in self.convergence])
            out += [""] + markdown_table(
                ["law, N, stepper", "two smallest η", "per leg apart", "rate apart, by band",
                 "τ apart", "common resolution (disks' worth)", f"per leg above {m} × it",
                 "apart", "rate apart there, by band"],
                [[group(c), f"{c['etas'][0]:g}, {c['etas'][1]:g}",
                  _num(c["per_leg_separation"]),
                  ", ".join(_num(s) for s in c["band_separations"]), _num(c["tau_separation"]),
                  _num(c["common_resolution"]),
                  " / ".join(interval_text(x, 3) for x in c["per_leg_common"]),
                  _num(c["per_leg_common_separation"]),
                  ", ".join(_num(s) for s in c["band_separations_common"])]
                 for c in self.convergence])
        if self.steppers:
            out += [""] + markdown_table(
                ["law, N, η", "avalanches per leg, relax / event", "apart",
                 "largest, relax / event", f"per leg above {m} × the common resolution",
                 "apart",
                 "event steps at P/Pmax ≥", "per leg there, relax / event", "apart",
                 "rate apart there, by band", "cores from one state (first measured "
                 "legs, there): both / relax / event"],
                [[group(c), f"{_num(c['per_leg'][0])} / {_num(c['per_leg'][1])}",
                  _num(c["per_leg_separation"]),
                  f"{_num(c['largest'][0])} / {_num(c['largest'][1])}",
                  " / ".join(interval_text(x, 3) for x in c["per_leg_common"]),
                  _num(c["per_leg_common_separation"]), f"{c['event_down_to']:g}",
                  " / ".join(interval_text(x, 3) for x in c["per_leg_event_range"]),
                  _num(c["per_leg_event_range_separation"]),
                  ", ".join(_num(s) for s in c["band_separations_event_range"]),
                  " / ".join(map(str, c["first_legs_matched"] or ())) or "n/a"]
                 for c in self.steppers])
        if self.scaling:
            out += [""] + markdown_table(
                ["law, η, stepper", "N", "avalanches per leg ~ N^a: a",
                 "N_aval per leg (end) ~ N^c: c", "largest per leg ~ N^b: b",
                 "largest near unjamming ~ N^b: b", "common resolution (disks' worth)",
                 f"per leg above {m} × it", "a there", "c there"],
                [[group(c) if c["group"][1] != "finest" else
                  f"{c['group'][0]}, finest η per N ({', '.join(f'{e:g}' for e in c['etas'])}), "
                  f"{c['group'][2]}", ", ".join(map(str, c["N"])),
                  interval_text(c["per_leg_slope"], 2), interval_text(c["total_slope"], 2),
                  interval_text(c["largest_slope"], 2),
                  interval_text(c["largest_unjamming_slope"], 2),
                  _num(c["common_resolution"]), ", ".join(_num(v) for v in c["per_leg_common"]),
                  interval_text(c["per_leg_slope_common"], 2),
                  interval_text(c["total_slope_common"], 2)]
                 for c in self.scaling])
        return "\n".join(out) + "\n"

    def draw(self, ax_rate, ax_size, ax_drop=None) -> None:
        """The rate per unit ln P against P/Pmax, the sizes (avalanches per leg of at least
        s disks against s) and, on ``ax_drop``, avalanches per leg of at least a drop D
        (`avalanche_stats.drops`) against D from each point's resolution: where two steps'
        curves overlap they see the same avalanches."""
        if ax_drop is not None:
            self.draw_drops(ax_drop)
        for r, style in zip(self.rows, self._styles()):
            mids = [np.sqrt(b["band"][0] * b["band"][1]) for b in r["rate_per_ln_p"]]
            rate = [b["rate"] for b in r["rate_per_ln_p"]]
            ax_rate.plot(mids, rate, marker="o", ms=3, **style)
            sizes = np.sort(r.get("_sizes", np.zeros(0)))[::-1]
            sizes = sizes[sizes > 0]
            if len(sizes):  # a handful of events: their rank plot, not a binned density
                ax_size.loglog(sizes, np.arange(1, len(sizes) + 1) / r["legs"], marker="o",
                               ms=3, drawstyle="steps-post", **style)
        ax_rate.set_xscale("log")
        ax_rate.set_xlabel("P / Pmax at the onset")
        ax_rate.set_ylabel("avalanches per leg per unit ln P")
        ax_size.set_xlabel({"participation": "participation number, s",
                            "cores": "disks of a core, s"}.get(self.size,
                                                              "disks moved non-affinely, s"))
        ax_size.set_ylabel("avalanches per leg moving at least s")
        for ax in (ax_rate, ax_size):
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=6, frameon=False)

    def draw_drops(self, ax) -> None:
        for r, style in zip(self.rows, self._styles()):
            d = np.sort(cat(r["_legs"], "drop"))[::-1]
            d = d[d > 0]
            if len(d):
                ax.loglog(d, np.arange(1, len(d) + 1) / r["legs"], drawstyle="steps-post",
                          **style)
                if np.isfinite(r["resolution"]):
                    ax.axvline(r["resolution"], lw=0.5, ls=":", color=style["color"])
        ax.set_xlabel("own overlap drop D (disks' worth); dotted: resolutions")
        ax.set_ylabel("avalanches per leg of at least D")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6, frameon=False)

    def _styles(self) -> list[dict]:
        """A colour per law, N and stepper and a dash per step (solid the largest η), so
        that the steps of one packing size read as one family."""
        colors, dashes, out = {}, {}, []
        for r in self.rows:  # sorted by law, N, stepper, then η falling
            key = (r["law"], r["N"], r["stepper"])
            color = colors.setdefault(key, f"C{len(colors) % 10}")
            k = dashes[key] = dashes.get(key, -1) + 1
            stepper = "" if r["stepper"] == "relax" else f", {r['stepper']}"
            out.append({"color": color, "ls": ("-", "--", "-.", ":")[k % 4],
                        "label": f"{r['law']}, N = {r['N']}, η = {r['eta']:g}{stepper}"})
        return out


def _common(rows) -> float:
    """The coarsest resolution of ``rows`` (NaN where none has one: strain steps)."""
    res = [r["resolution"] for r in rows if np.isfinite(r["resolution"])]
    return max(res) if res else NAN


def _num(v) -> str:
    return "n/a" if v is None or not np.isfinite(v) else f"{v:.3g}"


def _paired_cells(p) -> list[str]:
    """A paired comparison's cells (`quasistatic.paired_difference`): change, counts, p."""
    if p is None:
        return ["n/a", "n/a", "n/a"]
    return [interval_text((p["change"], p["change_ci95"]), 2),
            f"{p['lower']} / {p['higher']} of {p['pairs']}", f"{p['sign_test_p']:.2g}"]

