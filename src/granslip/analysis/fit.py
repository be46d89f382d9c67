r"""The fit :math:`\mathcal N_s/C = A\,[1 - (P/P_{\max})^x]` and the theory beside it.

Theory (the paper): :math:`x = \zeta(d - d_s) = \nu (d - d_s)/\psi` with :math:`\nu = 1`,
:math:`d = 2`, :math:`d_s = 1`, :math:`\psi = \alpha - 1` (:math:`\alpha` = 3/2 Hertz, 1 Hooke
in the exponent of the normal force, :math:`F_n \propto \Delta^{\alpha}`; the paper writes
:math:`\psi = \alpha - 1` for the exponent of the pair *potential*, :math:`\alpha` = 5/2 and 2),
so x = 2/3 (Hertz) and 1 (Hooke), and :math:`A \approx N (P_{\max}/P_0)^x`.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import curve_fit, minimize_scalar


def model(p, a, x, p_max):
    return a * (1.0 - (p / p_max) ** x)


def theory_exponent(alpha_force: float, nu: float = 1.0, d: int = 2, d_s: float = 1.0):
    psi = alpha_force  # psi = (potential exponent) - 1 = force exponent
    return nu * (d - d_s) / psi


def theory_amplitude(n: int, p_max: float, p0: float, x: float) -> float:
    return n * (p_max / p0) ** x


def log_slope(x, y) -> float:
    """The least-squares slope of log y against log x over the pairs where both are
    positive (NaN for fewer than 3, or without a spread in x)."""
    x, y = np.asarray(x), np.asarray(y)
    ok = (x > 0) & (y > 0)
    if ok.sum() < 3 or np.ptp(np.log(x[ok])) == 0:
        return float("nan")
    return float(np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)[0])


def size_exponent(sizes: np.ndarray, s_min: float = 2, discrete: bool = True) -> float:
    """tau of p(s) ~ s^-tau for sizes >= s_min, by maximum likelihood (Clauset et al.
    2009): for integer sizes (``discrete``) in its continuous approximation, else the
    continuous estimator; NaN with fewer than 5."""
    s = np.asarray(sizes, float)
    s = s[s >= s_min]
    if len(s) < 5:
        return float("nan")
    return float(1.0 + len(s) / np.sum(np.log(s / (s_min - 0.5 if discrete else s_min))))


class PowerLawFit:
    """Least-squares fit over a window of P/Pmax, with two kinds of interval.

    ``ci``: from the fit covariance, +-1.96 sigma. The points of a cumulative curve are
    strongly correlated, which this interval ignores, so it is too narrow (tested on
    synthetic data). ``boot_ci``: 2.5 and 97.5 percentiles over ``bootstrap`` resamplings
    of the legs with replacement; None, with the reason in ``boot_note``, when there are
    fewer than 2 legs to resample.
    """

    def __init__(self, window: tuple[float, float] = (0.0, 1.0), bootstrap: int = 200,
                 seed: int = 0):
        self.window = window
        self.bootstrap = bootstrap
        self.seed = seed

    def _fit_profile(self, p, y) -> tuple[float, float]:
        """Least squares by profiling: for a given x the best A is linear,
        A = sum(y b) / sum(b^2) with b = 1 - (P/Pmax)^x, so only x is searched (bounded, as
        `_fit`). The same minimum as `_fit` at a fraction of its cost: what the bootstrap
        uses."""
        u = p / self.p_max

        def cost(x):
            b = 1.0 - u**x
            bb = float(np.dot(b, b))
            a = float(np.dot(b, y)) / bb if bb > 0 else 0.0
            return float(np.sum((y - a * b) ** 2)), a

        res = minimize_scalar(lambda lx: cost(np.exp(lx))[0],
                              bounds=(np.log(1e-3), np.log(20.0)), method="bounded",
                              options={"xatol": 1e-6})
        x = float(np.exp(res.x))
        return max(cost(x)[1], 0.0), x

    def _fit(self, p, y, sigma=None):
        p_max = self.p_max

        def f(pp, a, x):
            return model(pp, a, x, p_max)

        a0 = max(float(np.max(y)), 1e-12)
        popt, pcov = curve_fit(f, p, y, p0=[a0, 0.7], sigma=sigma, absolute_sigma=False,
                               bounds=([0.0, 1e-3], [np.inf, 20.0]), maxfev=20000)
        return popt, pcov

    def compute(self, p: np.ndarray, y: np.ndarray, p_max: float, spread=None,
                per_leg: np.ndarray | None = None, weighted: bool = False) -> PowerLawFit:
        """Fit y(p); ``per_leg`` (legs x len(p)) enables the bootstrap over legs.

        Unweighted by default, as the paper's two-parameter least squares: weighting by the
        leg-to-leg spread, which vanishes at P = Pmax where every curve starts at zero, lets
        the first points dominate and destabilises the fit.
        """
        self.p_max = float(p_max)
        lo, hi = self.window
        sel = (p >= lo * p_max) & (p <= hi * p_max) & (p < p_max)
        self.p, self.y = p[sel], y[sel]
        sigma = None
        if weighted and spread is not None and np.all(spread[sel] > 0):
            sigma = spread[sel]
        popt, pcov = self._fit(self.p, self.y, sigma)
        self.a, self.x = float(popt[0]), float(popt[1])
        err = np.sqrt(np.diag(pcov))
        self.a_err, self.x_err = float(err[0]), float(err[1])
        self.a_ci = (self.a - 1.96 * self.a_err, self.a + 1.96 * self.a_err)
        self.x_ci = (self.x - 1.96 * self.x_err, self.x + 1.96 * self.x_err)
        self.a_boot_ci = self.x_boot_ci = None
        legs = 0 if per_leg is None else len(per_leg)
        self.boot_note = (f"needs >= 2 legs ({legs} measured)" if legs < 2 else
                          "bootstrap switched off" if self.bootstrap <= 0 else "")
        if not self.boot_note:
            rng = np.random.default_rng(self.seed)
            samples = []
            for _ in range(self.bootstrap):
                pick = rng.integers(0, len(per_leg), len(per_leg))
                samples.append(self._fit_profile(self.p, per_leg[pick].mean(axis=0)[sel]))
            if samples:
                s = np.array(samples)
                self.a_boot_ci = tuple(float(v) for v in np.percentile(s[:, 0], [2.5, 97.5]))
                self.x_boot_ci = tuple(float(v) for v in np.percentile(s[:, 1], [2.5, 97.5]))
            else:
                self.boot_note = "no bootstrap resampling could be fitted"
        return self

    def predict(self, p):
        return model(np.asarray(p), self.a, self.x, self.p_max)

    def as_dict(self) -> dict:
        def interval(ci):
            return None if ci is None else list(ci)

        out = {"A": self.a, "x": self.x, "A_ci95_cov": list(self.a_ci),
               "x_ci95_cov": list(self.x_ci), "A_ci95_bootstrap": interval(self.a_boot_ci),
               "x_ci95_bootstrap": interval(self.x_boot_ci),
               "window_p_over_pmax": list(self.window), "points": int(len(self.p))}
        if self.boot_note:
            out["bootstrap_note"] = self.boot_note
        return out
