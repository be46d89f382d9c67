"""The schedule test's pieces against analytic legs: a leg with P = c (strain - end)^psi and
n_sl = n0 P^gamma slips per step, decompressed with each schedule, has the exponent the
theory gives for that schedule."""

import numpy as np
import pytest

from granslip.analysis import quasistatic as qs
from granslip.analysis.schedules import (
    SignedPowerLawFit,
    predicted_exponent,
    step_count_exponent,
)
from granslip.analysis.slips import SlipCurve

PSI, END, C0 = 1.5, 0.01, 40.0


def analytic_leg(schedule: str, gamma: float, steps: int = 3000) -> dict:
    p_max = 1.0
    eps_max = END + (p_max / C0) ** (1 / PSI)
    if schedule == "strain":
        eps = eps_max - np.arange(1, steps + 1) * (eps_max - END) / (steps + 1)
        p = C0 * (eps - END) ** PSI
    elif schedule == "pressure_drop":
        p = p_max - np.arange(1, steps + 1) * p_max / (steps + 1)
    else:  # uniform relative steps down to P = 1e-4 Pmax
        p = p_max * np.exp(-np.arange(1, steps + 1) * np.log(1e4) / steps)
    eps = END + (p / C0) ** (1 / PSI)
    keep = p > 1e-4 * p_max
    p, eps = p[keep], eps[keep]
    p_prev = np.concatenate([[p_max], p[:-1]])
    slips = 100.0 * np.sqrt(p_prev * p) ** gamma  # n_sl at the step's pressure
    return {"pressure": p, "p_max": p_max, "slips": slips, "cumulative": np.cumsum(slips),
            "steps": len(p), "strain": eps, "strain_step": -np.diff(np.concatenate(
                [[eps_max], eps]))}


@pytest.mark.parametrize("schedule", ["strain", "pressure_drop", "overlap"])
@pytest.mark.parametrize("gamma", [-0.2, 0.3])
def test_fitted_exponent_is_the_schedules_prediction(schedule, gamma):
    legs = [analytic_leg(schedule, gamma)]
    assert qs.pressure_exponent(legs[0]) == pytest.approx(PSI, abs=0.02)
    assert step_count_exponent(legs[0]) == pytest.approx(gamma, abs=0.02)
    curve = SlipCurve(grid_points=200).compute(legs)
    fit = SignedPowerLawFit(bootstrap=0).compute(curve.pressure, curve.ns / curve.c,
                                                 curve.p_max)
    expected = {"strain": 1 / PSI + gamma, "pressure_drop": 1 + gamma, "overlap": gamma}
    assert predicted_exponent(schedule, PSI, gamma) == pytest.approx(expected[schedule])
    assert fit.x == pytest.approx(expected[schedule], abs=0.03)


def test_signed_fit_reaches_zero_and_negative_exponents():
    """x = 0 is N_s = B ln(Pmax/P); x < 0 a count growing faster than that; the windowed
    fit (free offset) finds the same x from the middle of the curve only."""
    u = np.geomspace(1e-3, 0.999, 200)
    for x in (0.0, -0.4, 0.7):
        y = 5.0 * (np.log(1 / u) if x == 0 else (1 - u ** x) / x)
        fit = SignedPowerLawFit(bootstrap=0).compute(u, y, 1.0)
        assert fit.x == pytest.approx(x, abs=1e-4)
        assert fit.b == pytest.approx(5.0, rel=1e-4)
        local = SignedPowerLawFit(bootstrap=0, window=(0.05, 0.9)).compute(u, y + 3.0, 1.0)
        assert local.x == pytest.approx(x, abs=1e-3)
