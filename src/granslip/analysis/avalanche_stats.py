r"""Statistics over the measured legs of a point's avalanches (`granslip.analysis.avalanches`).

A leg is a dict of its step-table columns (`analysis.report.Analysis.legs`) with ``"aval"``,
its rows of ``avalanches.csv`` as columns (and ``"drop"``, `drops`); every statistic takes a
list of legs, so that `quasistatic.bootstrap` can resample them.
"""

from __future__ import annotations

import numpy as np

from granslip.analysis import quasistatic as qs
from granslip.analysis.fit import log_slope
from granslip.analysis.schedules import SignedPowerLawFit

BANDS = ((0.3, 1.0), (0.1, 0.3), (0.03, 0.1), (0.001, 0.03))  # of P/Pmax at the onset


def drops(aval: dict, pc, n: int) -> np.ndarray:
    """Each avalanche's own drop, in disks' worth: N times the relative fall of the total
    overlap (``overlap`` steps; of P for ``pressure`` steps) in its step beyond the step's
    smooth part. The last refinement's strain is the planned one halved
    ``jump_refinements`` times, so its smooth part is about eta / 2^r. A rearrangement of a
    fixed number of contacts lowers the packing's total overlap by a share ~ 1/N: N times
    it is what does not depend on the packing's size."""
    jump = np.asarray(aval.get("jump_size", []), float)  # the step's change over eta
    return n * (jump - _smooth(pc)) * pc.step_fraction


def _smooth(pc) -> float:
    """The smooth part of a jump's last refinement over eta: the planned step halved
    ``jump_refinements`` times."""
    return 2.0 ** -pc.jump_refinements


def resolution(cfg) -> float:
    """The smallest drop (`drops`) a jump can hold: a step is a jump where its change stays
    beyond (1 + band) eta after r halvings (with either stepper), so its own drop passes
    (1 + band - 2^-r) eta; N times that. It grows with N at a fixed eta: the same
    avalanche is a smaller share of a larger packing. NaN for strain steps (no band)."""
    pc = cfg.protocol
    if pc.decompress_step not in ("overlap", "pressure"):
        return float("nan")
    return cfg.system.n * (1.0 + pc.step_fraction_band - _smooth(pc)) * pc.step_fraction


def _keeping(legs, keep):
    """The legs with only the avalanches where ``keep(leg, aval)`` is True (a mask; None
    keeps them all)."""
    out = []
    for leg in legs:
        aval = leg["aval"]
        mask = keep(leg, aval) if aval else None
        if mask is not None:
            aval = {k: v[mask] for k, v in aval.items()}
        out.append({**leg, "aval": aval})
    return out


def above(legs, drop_min: float):
    """The legs with only their avalanches of at least ``drop_min`` (`drops`): what a
    point whose resolution is ``drop_min`` would have seen of them; all of them where
    ``drop_min`` is NaN (no resolution to compare at)."""
    if not np.isfinite(drop_min):
        return legs
    return _keeping(legs, lambda leg, aval: aval["drop"] >= drop_min if "drop" in aval
                    else None)


def rearranging(legs, length: float):
    """The legs with only their avalanches that moved a free disk non-affinely by at least
    ``length`` (``slips.avalanche_length``): a jump of the path that moved none is a
    relaxation's lag released, not a rearrangement (as the event stepper's dynamics that
    only finish a corrector). Tables without the column keep them all."""
    return _keeping(legs, lambda leg, aval: aval["max_nonaffine"] >= length
                    if "max_nonaffine" in aval else None)


def onsets_from(legs, u_min: float):
    """The legs with only their avalanches whose onset lies at P/Pmax >= ``u_min``: the
    part of a leg an event point with ``protocol.event_down_to`` = ``u_min`` stepped with
    the event stepper."""
    return _keeping(legs, lambda leg, aval: aval["p_start"] / leg["p_max"] >= u_min)


def has_column(legs, column: str) -> bool:
    return any(column in leg["aval"] for leg in legs)


def fallbacks(legs, event_down_to: float = 0.0) -> list[dict]:
    """Per band of P/Pmax (a step's pressure over its leg's turnaround), the event stepper's
    steps, those it left to damped dynamics by kind (`EventStepper.classify`), and those
    where damped dynamics finished a failed corrector without leaving the path. Steps that
    start below P = ``event_down_to`` * Pmax (``protocol.event_down_to``) are the relax
    stepper's and not counted."""
    out = []
    for lo, hi in BANDS:
        steps = instab = numer = finished = 0
        for leg in legs:
            if "fallback" not in leg:
                continue
            u = leg["pressure"] / leg["p_max"]
            start = np.concatenate([[1.0], u[:-1]])  # P/Pmax each step started at
            sel = (u >= lo) & (u < hi) & (start >= event_down_to)
            kinds = np.asarray(leg["fallback"][sel], str)
            steps += int(sel.sum())
            instab += int(np.char.startswith(kinds, "instability").sum())
            numer += int(np.char.startswith(kinds, "numerical").sum())
            if "dynamics_corrections" in leg:
                finished += int(np.count_nonzero(leg["dynamics_corrections"][sel] > 0))
        out.append({"band": [lo, hi], "steps": steps, "instability": instab,
                    "numerical": numer, "finished_by_dynamics": finished})
    return out


def per_leg(legs) -> float:
    return float(np.mean([count(leg) for leg in legs]))


def total(legs, size: str) -> float:
    """The mean over ``legs`` of the sizes of a leg's avalanches summed (N_aval at its end)."""
    return float(np.mean([cat([leg], size).sum() for leg in legs]))


def largest(legs, size: str, band=None) -> float:
    """The mean over ``legs`` of each leg's largest avalanche (0 for a leg without), of
    those with onsets in ``band`` of P/Pmax if given."""
    out = []
    for leg in legs:
        s = cat([leg], size)
        if band is not None and len(s):
            u = leg["aval"]["p_start"] / leg["p_max"]
            s = s[(u >= band[0]) & (u < band[1])]
        out.append(s.max(initial=0))
    return float(np.mean(out))


def n_slope(rows, stat, samples, by=None, seed=0):
    """The slope of log(stat) against log N over points, and its 95 % interval resampling
    each point's legs (with ``by``, its packings: `quasistatic.resample`; NaN where a stat
    is 0)."""
    n = np.array([r["N"] for r in rows], float)

    def slope(values):
        v = np.asarray(values, float)
        # rounded: equal values give 0, not a least-squares residue of 1e-16
        return round(float(np.polyfit(np.log(n), np.log(v), 1)[0]), 12) \
            if np.all(v > 0) else np.nan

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


def count(leg) -> int:
    return len(leg["aval"].get("step", []))


def cat(legs, key) -> np.ndarray:
    parts = [leg["aval"][key] for leg in legs if leg["aval"] and key in leg["aval"]]
    return np.concatenate(parts) if parts else np.zeros(0)


def band_rate(band):
    lo, hi = band

    def stat(legs):
        n = 0
        for leg in legs:
            if leg["aval"]:
                u = leg["aval"]["p_start"] / leg["p_max"]
                n += int(np.count_nonzero((u >= lo) & (u < hi)))
        return n / (len(legs) * np.log(hi / lo))
    return stat


def mass_extent(legs, size: str, ext: str, s_min: float) -> float:
    """d_s of s ~ R^d_s over the avalanches of at least ``s_min``."""
    s, rg = cat(legs, size), cat(legs, ext)
    keep = s >= s_min
    return log_slope(rg[keep], s[keep])


def xi_slope(legs, size: str, ext: str, s_min: float) -> float:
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


def aval_fit(legs, size: str, samples, by=None) -> SignedPowerLawFit | None:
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


def matched_cores(a: dict, b: dict, r_max: float = 3.0, p_ratio: float = 2.0,
                  width: float | None = None) -> list[tuple[int, int]]:
    """The cores of one leg that two runs from the same state both met (their
    ``cores.csv`` rows, ``a`` and ``b``: p_start, x, y): pairs (i, j) whose centres lie
    within ``r_max`` diameters (x periodic of ``width`` if given) and whose onsets lie
    within a factor ``p_ratio`` in P, closest first, each core in one pair at most. Two
    steppers' paths part by round-off and the same instability comes at a pressure of
    either path, so the onsets need not agree."""
    if not len(a.get("x", [])) or not len(b.get("x", [])):
        return []
    dx = a["x"][:, None] - b["x"][None, :]
    if width is not None:
        dx -= width * np.round(dx / width)
    dist = np.hypot(dx, a["y"][:, None] - b["y"][None, :])
    ratio = np.abs(np.log(a["p_start"][:, None] / b["p_start"][None, :]))
    dist[(dist > r_max) | (ratio > np.log(p_ratio))] = np.inf
    pairs, used_a, used_b = [], set(), set()
    for k in np.argsort(dist, axis=None, kind="stable"):
        i, j = divmod(int(k), dist.shape[1])
        if not np.isfinite(dist[i, j]):
            break
        if i not in used_a and j not in used_b:
            pairs.append((i, j))
            used_a.add(i)
            used_b.add(j)
    return pairs


def first_legs_matched(legs_a, legs_b, u_min: float,
                       width: float | None = None) -> tuple[int, int, int]:
    """Over the packings two points share, the cores of each packing's first measured leg
    with onsets at P/Pmax >= ``u_min`` (legs of ``cores.csv`` rows): (met by both, by a, by
    b), paired by `matched_cores` (x periodic of ``width`` if given). A comparison of one
    rearrangement with itself where both legs start from one state (an event point with
    ``protocol.event_conditioning = false`` against a relax point)."""
    def first(legs):
        out = {}
        for leg in legs:
            if leg["seed"] not in out or leg["cycle"] < out[leg["seed"]]["cycle"]:
                out[leg["seed"]] = leg
        return out

    fa, fb = first(onsets_from(legs_a, u_min)), first(onsets_from(legs_b, u_min))
    both = in_a = in_b = 0
    for seed in sorted(fa.keys() & fb.keys()):
        in_a += count(fa[seed])
        in_b += count(fb[seed])
        both += len(matched_cores(fa[seed]["aval"], fb[seed]["aval"], width=width))
    return both, in_a, in_b


def fallback_text(fallbacks) -> str:
    """The event stepper's fallbacks per band (`fallbacks`) as table text."""
    if fallbacks is None:
        return "n/a (relax)"
    return "; ".join("no event steps" if not f["steps"] else
                     f"{f['instability']}/{f['numerical']} of {f['steps']}"
                     + (f" (+{f['finished_by_dynamics']})" if f["finished_by_dynamics"] else "")
                     for f in fallbacks)
