"""Do the event and relax steppers agree? N_s(P), the fitted x and the converged measures of
two sets of runs of the same system, with 95 % bootstrap intervals over legs.

    python benchmarks/event_agreement.py --relax RUN_DIR... --event RUN_DIR...

(issue "Event-driven quasistatic stepping": at N = 500, >= 4 legs, Hertz, mu = 0.1, at the
quasistatic study's smallest step; `examples/event_agreement.toml` makes the runs). For the
slip count of the runs' config (``slips.count``), the plastic slip and the friction work:
the cumulative value from Pmax down to P/Pmax = u, averaged over legs, at several u, and the
fit's x; each with its interval, and whether each value lies inside the other stepper's
interval. Then the cost per band of P/Pmax: the wall time of each set, and relaxation's
timesteps per event of the event stepper, the most any exact event stepper could gain (it
evaluates the forces at least once per event, and one evaluation costs about one timestep).
Either set may be any run set of the same system (e.g. relaxation at another damping).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from granslip import Analysis
from granslip.analysis.quasistatic import bootstrap_stat, ln_pressure_rates

FRACTIONS = (0.9, 0.7, 0.5, 0.3, 0.1)
MEASURES = {"slips": None, "plastic slip": "slip_distance", "friction work": "friction_work"}
# (None: the runs' slip count)
SAMPLES = 2000
X_BOUND = 1e-3  # the fit's lower bound on x (`granslip.analysis.fit`)
BANDS = (1.0, 0.8, 0.6, 0.4, 0.2, 0.0)  # of P/Pmax, for the cost


def legs(analysis: Analysis, measure: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per measured decompression leg of ``analysis``: (P over its first step's P, the
    cumulative ``measure`` from there), P falling."""
    return [(leg["pressure"] / leg["pressure"][0], np.cumsum(leg["measures"][measure]))
            for leg in analysis.legs]


def at_fractions(leg_curves) -> np.ndarray:
    """(legs, fractions): each leg's cumulative value where P/Pmax first falls to u."""
    rows = []
    for u_leg, cum in leg_curves:
        rows.append([np.interp(-u, -u_leg, cum) for u in FRACTIONS])
    return np.array(rows)


def interval(per_leg: np.ndarray, rng) -> tuple[np.ndarray, np.ndarray]:
    """Leg mean and its 95 % bootstrap interval (resampling legs), per column."""
    picks = rng.integers(0, len(per_leg), (SAMPLES, len(per_leg)))
    means = per_leg[picks].mean(axis=1)
    return per_leg.mean(axis=0), np.percentile(means, [2.5, 97.5], axis=0)


def inside(value, ci) -> bool:
    slack = 1e-9 * max(abs(ci[0]), abs(ci[1]), 1e-300)
    return bool(ci[0] - slack <= value <= ci[1] + slack)


def row(name, u, a, ca, b, cb) -> bool:
    if ca is None or cb is None:
        print(f"{name:>16} {u:>6} {a:9.4g} {'(no interval)':>18} {b:9.4g}")
        return False
    ok = inside(b, ca) and inside(a, cb)
    print(f"{name:>16} {u:>6} {a:9.4g} [{ca[0]:8.4g}, {ca[1]:8.4g}] "
          f"{b:9.4g} [{cb[0]:8.4g}, {cb[1]:8.4g}] {'yes' if ok else 'NO':>13}")
    return ok


def band_sums(analysis: Analysis, key: str) -> np.ndarray:
    """Per band of P/Pmax (``BANDS``), the sum of the per-step column ``key`` over the
    measured legs (0 where the runs lack it)."""
    sums = np.zeros(len(BANDS) - 1)
    for leg in analysis.legs:
        if key not in leg:
            continue
        u = leg["pressure"] / leg["p_max"]
        band = np.clip(np.searchsorted(-np.array(BANDS), -u) - 1, 0, len(sums) - 1)
        np.add.at(sums, band, leg[key])
    return sums


def cost(analyses: dict) -> None:
    """Wall time per band, and relaxation's timesteps per event (see the module docstring)."""
    wall = {k: band_sums(a, "wall_time") for k, a in analyses.items()}
    timesteps = band_sums(analyses["relax"], "relax_steps")
    events = band_sums(analyses["event"], "events")
    print(f"{'P/Pmax':>9} {'relax s':>8} {'event s':>8} {'relax/event':>11} "
          f"{'relax timesteps/event':>21}")
    for n in range(len(BANDS) - 1):
        per_event = f"{timesteps[n] / events[n]:21.3g}" if events[n] else f"{'-':>21}"
        ratio = wall["relax"][n] / wall["event"][n] if wall["event"][n] else math.nan
        print(f"{BANDS[n]:4.1f}-{BANDS[n + 1]:3.1f} {wall['relax'][n]:8.0f} "
              f"{wall['event'][n]:8.0f} {ratio:11.3g} {per_event}")
    if events.sum():
        print(f"{'all':>9} {wall['relax'].sum():8.0f} {wall['event'].sum():8.0f} "
              f"{wall['relax'].sum() / wall['event'].sum():11.3g} "
              f"{timesteps.sum() / events.sum():21.3g}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--relax", nargs="+", required=True)
    ap.add_argument("--event", nargs="+", required=True)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    runs = {"relax": args.relax, "event": args.event}
    analyses = {k: Analysis(v).compute() for k, v in runs.items()}
    count = analyses["relax"].count
    print(f"count = {count!r}; legs: relax {analyses['relax'].curve.n_legs}, "
          f"event {analyses['event'].curve.n_legs}; 95 % bootstrap intervals over legs")
    print(f"{'measure':>16} {'P/Pmax':>6} {'relax':>28} {'event':>28} {'each in other':>13}")
    agree_all = True
    for name, measure in MEASURES.items():
        values = {k: interval(at_fractions(legs(a, measure or count)), rng)
                  for k, a in analyses.items()}
        (mr, cr), (me, ce) = values["relax"], values["event"]
        for n, u in enumerate(FRACTIONS):
            agree_all &= row(name, f"{u:.1f}", mr[n], cr[:, n], me[n], ce[:, n])
    ar, ae = analyses["relax"], analyses["event"]
    if max(ar.x, ae.x, *ar.x_interval, *ae.x_interval) < 1.01 * X_BOUND:
        print(f"{'fit x (' + count + ')':>16} {'':>6} both at the fit's lower bound "
              f"{X_BOUND}: N_s ~ ln(Pmax/P), no power law to compare")
    else:
        agree_all &= row(f"fit x ({count})", "", ar.x, ar.x_interval, ae.x, ae.x_interval)
    agree_all &= row("psi", "", ar.psi, ar.exponents["psi_ci95_bootstrap"], ae.psi,
                     ae.exponents["psi_ci95_bootstrap"])
    for name, key in (("slips", count), ("plastic slip", "slip_distance"),
                      ("friction work", "friction_work")):
        xs = [bootstrap_stat(a.legs, key, 400, ln_pressure_rates) for a in (ar, ae)]
        agree_all &= row(f"x_loc {name}", "", *xs[0], *xs[1])
    print("x: the fit N_s/C = A [1 - (P/Pmax)^x]; x_loc: the local exponent of "
          "dN/dln P ~ P^x_loc for P/Pmax in [0.05, 0.9]; psi: P ~ (strain - end)^psi")
    for k, a in analyses.items():
        d = a.results["cost"]["decompress"]
        print(f"{k}: decompression {d['legs']} legs, {d['quasistatic_steps']} steps, "
              f"{d['timesteps']} timesteps, {d['seconds']:.0f} s")
    print("all within each other's intervals" if agree_all else
          "NOT all within each other's intervals")
    print("measured legs, by P/Pmax: wall time, and relaxation's timesteps per event")
    cost(analyses)


if __name__ == "__main__":
    main()
