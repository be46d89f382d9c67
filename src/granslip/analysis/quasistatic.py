r"""How quasistatic a decompression was, and what its slip count means in the limit.

Per leg (`decompression_legs`):

* the **pressure exponent** :math:`\psi` of
  :math:`P = c\,(\varepsilon - \varepsilon_{\rm end})^\psi` (:math:`\varepsilon` the
  compressive strain, which falls on decompression; the fit has c, :math:`\psi` and
  :math:`\varepsilon_{\rm end}` free) over the fit window of P/Pmax;
* the **rate per unit strain** of a slip measure, :math:`dN_s/d\varepsilon` per step (its slips
  over its strain), against P: :math:`dN_s/d\varepsilon \propto P^\gamma`.

* the **local exponent** :math:`x_{\rm loc}` of the rate per unit ln P,
  :math:`dN_s/d\ln P \propto P^{x_{\rm loc}}` (what :math:`N_s \propto P_{\max}^x - P^x`
  means locally: the fit of the whole cumulative curve weighs the steps near Pmax most, where
  the rate bends, and equals :math:`x_{\rm loc}` only for a single power law).

They tie the exponent x of :math:`N_s \propto P_{\max}^x - P^x` to the protocol:
:math:`dN_s/d\ln P \propto P^x` and :math:`d\ln P/d\varepsilon = \psi/(\varepsilon -
\varepsilon_{\rm end}) \propto P^{-1/\psi}` give :math:`x = 1/\psi + \gamma`. With
:math:`\gamma = 0` (as many slips per unit strain at every pressure) x is 2/3 for Hertz
(:math:`\psi = 3/2`) and 1 for Hooke: the theory's values, and what uniform strain steps that
each trigger the same number of slips would give.

Intervals are 95 % bootstrap over legs.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import curve_fit

WINDOW = (0.05, 0.9)  # the study's fit window of P / Pmax


def _in_window(leg, window):
    u = leg["pressure"] / leg["p_max"]
    return (u > window[0]) & (u < window[1])


def pressure_exponent(leg: dict, window=WINDOW) -> float:
    """psi of one leg (NaN when the window holds fewer than 5 steps)."""
    sel = _in_window(leg, window)
    eps, p = leg["strain"][sel], leg["pressure"][sel]
    if len(p) < 5:
        return float("nan")
    span = eps.max() - eps.min()

    def f(e, logc, psi, e_end):
        return logc + psi * np.log(np.maximum(e - e_end, 1e-300))

    best = None
    for guess in (0.05, 0.3, 1.0, 3.0):  # of (eps_min - eps_end) / span
        try:
            popt, _ = curve_fit(f, eps, np.log(p),
                                p0=[np.log(p.max()), 1.5, eps.min() - guess * span],
                                bounds=([-np.inf, 0.1, -np.inf], [np.inf, 10.0,
                                                                  eps.min() - 1e-12]),
                                maxfev=20000)
        except (RuntimeError, ValueError):
            continue
        cost = float(np.sum((f(eps, *popt) - np.log(p)) ** 2))
        if best is None or cost < best[0]:
            best = (cost, popt)
    return float(best[1][1]) if best else float("nan")


def strain_rates(legs: list[dict], measure: str = "contacts", window=WINDOW):
    """Per leg, the steps' rate per unit strain of ``measure`` and their pressures (the
    geometric middle of the pressure interval each step crossed)."""
    return _rates(legs, measure, window, per="strain")


def ln_pressure_rates(legs: list[dict], measure: str = "contacts", window=WINDOW):
    """Per leg, the steps' rate per unit of ln P lost (steps in which P fell) and their
    pressures, as `strain_rates`."""
    return _rates(legs, measure, window, per="ln_pressure")


def _rates(legs, measure, window, per):
    out = []
    for leg in legs:
        if "strain_step" not in leg:
            continue
        p_prev = np.clip(np.concatenate([[leg["p_max"]], leg["pressure"][:-1]]), 1e-300, None)
        p = np.clip(leg["pressure"], 1e-300, None)
        mid = np.sqrt(p_prev * p)
        sel = _in_window({"pressure": mid, "p_max": leg["p_max"]}, window)
        if per == "strain":
            denom = np.abs(leg["strain_step"])
        else:
            denom = np.log(p_prev) - np.log(p)
            sel &= denom > 0
        out.append((mid[sel], leg["measures"][measure][sel] / denom[sel]))
    return out


def rate_exponent(rates, bins: int = 8) -> float:
    """gamma from the log-binned mean rate against P (least squares of the log)."""
    p = np.concatenate([r[0] for r in rates]) if rates else np.zeros(0)
    y = np.concatenate([r[1] for r in rates]) if rates else np.zeros(0)
    ok = (p > 0) & (y > 0)
    if ok.sum() < 4 or np.ptp(np.log(p[ok])) == 0:
        return float("nan")
    edges = np.geomspace(p[ok].min(), p[ok].max() * (1 + 1e-12), bins + 1)
    idx = np.digitize(p[ok], edges) - 1
    cx, cy = [], []
    for b in range(bins):
        m = idx == b
        if m.sum():
            cx.append(np.sqrt(edges[b] * edges[b + 1]))
            cy.append(np.mean(y[ok][m]))
    if len(cx) < 3:
        return float("nan")
    return float(np.polyfit(np.log(cx), np.log(cy), 1)[0])


def resample(rng, n: int, groups=None) -> np.ndarray:
    """Indices of one bootstrap resample of ``n`` legs: legs drawn with replacement, or with
    ``groups`` (a label per leg, its packing) whole groups drawn with replacement, each with
    all its legs (the legs of one packing share its structure: they are not independent)."""
    if groups is None:
        return rng.integers(0, n, n)
    labels, inverse = np.unique(np.asarray(groups), return_inverse=True)
    members = [np.flatnonzero(inverse == k) for k in range(len(labels))]
    return np.concatenate([members[k] for k in rng.integers(0, len(labels), len(labels))])


def leg_groups(legs: list[dict], by: str | None):
    """The ``groups`` of `resample` for ``legs``: each leg's value of the key ``by`` (such as
    "seed", its packing); None (legs resampled one by one) without a key."""
    return [leg[by] for leg in legs] if by else None


def bootstrap(legs: list[dict], stat, samples: int = 200, seed: int = 0, by: str | None = None):
    """(value, 95 % interval or None) of ``stat(legs)``, resampling legs with replacement
    (with ``by``, a key of the legs such as "seed": whole groups of the legs that share its
    value, `resample`)."""
    value = stat(legs)
    groups = leg_groups(legs, by)
    if len(legs) < 2 or (groups is not None and len(set(groups)) < 2):
        return value, None
    rng = np.random.default_rng(seed)
    vals = [stat([legs[k] for k in resample(rng, len(legs), groups)]) for _ in range(samples)]
    vals = np.array([v for v in vals if np.isfinite(v)])
    if len(vals) < samples // 2:
        return value, None
    return value, [float(v) for v in np.percentile(vals, [2.5, 97.5])]


def exponents(legs: list[dict], x: float, measure: str = "contacts",
              samples: int = 200) -> dict:
    """psi (mean over legs: fitted once per leg, the legs' values resampled), gamma of
    ``measure``, and the check x = 1/psi + gamma."""
    psi_legs = [pressure_exponent(leg) for leg in legs]
    finite = np.array([v for v in psi_legs if np.isfinite(v)])
    psi, psi_ci = mean_interval(finite, samples) if len(finite) else (float("nan"), None)
    gamma, gamma_ci = bootstrap_stat(legs, measure, samples)
    x_local, x_local_ci = bootstrap_stat(legs, measure, samples, ln_pressure_rates)
    return {"psi": psi, "psi_ci95_bootstrap": psi_ci, "psi_per_leg": psi_legs,
            "gamma": gamma, "gamma_ci95_bootstrap": gamma_ci, "measure": measure,
            "x_from_psi_gamma": 1.0 / psi + gamma if np.isfinite(psi) and psi > 0 else None,
            "x_local": x_local, "x_local_ci95_bootstrap": x_local_ci,
            "x_fit": x, "window_p_over_pmax": list(WINDOW)}


def slipped_fraction_in_window(legs: list[dict], window=WINDOW) -> float:
    """The largest slipped fraction of a step (slipped contacts / contacts) in the window."""
    vals = [leg["slipped_fraction"][_in_window(leg, window)] for leg in legs
            if "slipped_fraction" in leg]
    vals = [v for v in vals if len(v)]
    return float(max(v.max() for v in vals)) if vals else float("nan")


def steps_beyond(legs: list[dict], fraction: float, window=WINDOW) -> tuple[float, float]:
    """The steps in the window whose slipped fraction exceeds ``fraction``: their share of
    the window's steps, and the largest P/Pmax at which one occurs (NaN without any)."""
    share, where, total = 0, [], 0
    for leg in legs:
        if "slipped_fraction" not in leg:
            continue
        sel = _in_window(leg, window)
        beyond = sel & (leg["slipped_fraction"] > fraction)
        total += int(sel.sum())
        share += int(beyond.sum())
        where.extend((leg["pressure"][beyond] / leg["p_max"]).tolist())
    return (share / total if total else float("nan"),
            float(max(where)) if where else float("nan"))


# -- the convergence study over a sweep ---------------------------------------------------------

MEASURES = ("contacts", "onsets", "new", "moved", "repeated", "slip_distance", "friction_work")


def leg_totals(legs: list[dict], measure: str, u: float | None = None) -> np.ndarray:
    """Per leg, the measure summed from Pmax down to P = u Pmax (the end of the leg when u
    is None)."""
    out = []
    for leg in legs:
        values = leg["measures"][measure]
        if u is None:
            out.append(float(values.sum()))
        else:
            out.append(float(values[leg["pressure"] >= u * leg["p_max"]].sum()))
    return np.array(out)


def leg_ns_over_c(leg: dict) -> float:
    """One leg's N_s/C: its slipped contacts over its number of steps (the value its pair
    comparisons read, `paired_difference`)."""
    return float(leg["cumulative"][-1]) / leg["steps"]


def ns_over_c(legs: list[dict], u: float | None = None) -> tuple[float, list | None]:
    """The paper's quantity per leg, N_s (slipped contacts from Pmax down to P = u Pmax, or
    the whole leg) over the leg's number of steps C: its mean over legs and 95 % interval."""
    c = np.array([leg["steps"] for leg in legs], float)
    return mean_interval(leg_totals(legs, "contacts", u) / c)


def mean_interval(values: np.ndarray, samples: int = 1000, seed: int = 0):
    """Mean over legs and its 95 % bootstrap interval (None with fewer than 2 legs)."""
    mean = float(np.mean(values))
    if len(values) < 2:
        return mean, None
    rng = np.random.default_rng(seed)
    boots = values[rng.integers(0, len(values), (samples, len(values)))].mean(axis=1)
    return mean, [float(v) for v in np.percentile(boots, [2.5, 97.5])]


def separation(a, b) -> float | None:
    """|a - b| in units of their combined half-width ((mean, interval) pairs): below 1 the
    two are indistinguishable at 95 %."""
    (ma, ia), (mb, ib) = a, b
    if ia is None or ib is None:
        return None
    half = np.hypot(0.5 * (ia[1] - ia[0]), 0.5 * (ib[1] - ib[0]))
    return float(abs(ma - mb) / half) if half > 0 else None


def paired_difference(legs_a: list[dict], legs_b: list[dict], value, samples: int = 1000,
                      seed: int = 0, relative: bool = True) -> dict | None:
    """The paired comparison of two points run on the same packings: legs matched by packing
    and cycle (the same seed and cycle), per pair the change value(b) - value(a), relative to
    value(a) with ``relative`` (counts that may be zero: absolute). Returns the mean change
    (``change``) with its 95 % bootstrap interval over the pairs, the pairs, how many fell
    (b < a) and rose, and the two-sided sign test's p (exact binomial, ties left out); None
    without two pairs. The pairs of one packing share its structure, so the interval over
    pairs is narrower than one over packings would be."""
    a = {(leg["seed"], leg["cycle"]): value(leg) for leg in legs_a}
    pairs = [(a[k], value(leg)) for leg in legs_b if (k := (leg["seed"], leg["cycle"])) in a]
    if len(pairs) < 2:
        return None
    va, vb = np.array(pairs, float).T
    change = (vb - va) / va if relative else vb - va
    mean, ci = mean_interval(change, samples, seed)
    lower, higher = int(np.sum(vb < va)), int(np.sum(vb > va))
    k, m = min(lower, higher), lower + higher
    p = min(1.0, 2.0 * sum(math.comb(m, j) for j in range(k + 1)) / 2.0 ** m) if m else 1.0
    return {"pairs": len(change), "lower": lower, "higher": higher, "relative": relative,
            "change": mean, "change_ci95": ci, "sign_test_p": float(p),
            "differ": bool(ci is not None and (ci[0] > 0 or ci[1] < 0))}


def step_scaling(etas, values) -> float | None:
    """The exponent beta of value ~ eta^beta over the points (least squares of the logs):
    0 for a measure that has a limit, -1 for one that counts steps."""
    etas, values = np.asarray(etas, float), np.asarray(values, float)
    ok = (etas > 0) & (values > 0)
    if ok.sum() < 2:
        return None
    return float(np.polyfit(np.log(etas[ok]), np.log(values[ok]), 1)[0])


def rate_per_ln_overlap(legs: list[dict], measure: str, bins: int = 10):
    """The measure per unit of ln(overlap) lost, against P: per step, the measure over the
    step's relative overlap change, averaged in logarithmic bins of P (over all legs)."""
    p = np.concatenate([leg["pressure"] for leg in legs])
    rate = np.concatenate([leg["measures"][measure] / np.maximum(leg["overlap_change"], 1e-12)
                           for leg in legs])
    ok = (p > 0) & np.isfinite(rate) & (np.concatenate([leg["overlap_change"]
                                                         for leg in legs]) > 0)
    if ok.sum() < 3:
        return np.zeros(0), np.zeros(0)
    edges = np.geomspace(p[ok].min(), p[ok].max() * (1 + 1e-12), bins + 1)
    idx = np.digitize(p[ok], edges) - 1
    centres = np.sqrt(edges[1:] * edges[:-1])
    means = np.array([rate[ok][idx == b].mean() if np.any(idx == b) else np.nan
                      for b in range(bins)])
    keep = np.isfinite(means)
    return centres[keep], means[keep]


def with_measure(legs: list[dict], measure: str) -> list[dict]:
    """The legs with ``measure`` as their slips (cumulative recomputed)."""
    out = []
    for leg in legs:
        s = leg["measures"][measure]
        out.append({**leg, "slips": s, "cumulative": np.cumsum(s)})
    return out


def measure_fit(legs: list[dict], measure: str, bootstrap: int = 200) -> dict:
    """x of the cumulative ``measure`` (N_s = A [1 - (P/Pmax)^x]) with its bootstrap
    interval, gamma of its rate per unit strain and x_local of its rate per unit ln P."""
    from granslip.analysis.fit import PowerLawFit
    from granslip.analysis.slips import SlipCurve

    mlegs = with_measure(legs, measure)
    curve = SlipCurve().compute(mlegs)
    if not np.any(curve.ns > 0):
        return {"x": None, "x_ci95_bootstrap": None, "A_of_N_s": None, "gamma": None,
                "gamma_ci95_bootstrap": None, "x_local": None, "x_local_ci95_bootstrap": None}
    fit = PowerLawFit(bootstrap=bootstrap).compute(curve.pressure, curve.ns, curve.p_max,
                                                   per_leg=curve.per_leg)
    gamma, gamma_ci = bootstrap_stat(mlegs, measure, bootstrap)
    x_local, x_local_ci = bootstrap_stat(mlegs, measure, bootstrap, ln_pressure_rates)
    return {"x": fit.x, "x_ci95_bootstrap": fit.x_boot_ci, "A_of_N_s": fit.a,
            "gamma": gamma, "gamma_ci95_bootstrap": gamma_ci,
            "x_local": x_local, "x_local_ci95_bootstrap": x_local_ci}


def bootstrap_stat(legs, measure, samples, rates=strain_rates):
    """The exponent of ``rates`` (per unit strain: gamma; per unit ln P: x_local) of
    ``measure`` against P, with its bootstrap interval over legs."""
    return bootstrap(legs, lambda sub: rate_exponent(rates(sub, measure)), samples)
