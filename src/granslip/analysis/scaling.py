r"""The finite-size scaling study over a sweep, and slip avalanches.

Amplitude and exponent per point come from `Analysis` (the fit N_s/C = A[1 - (P/Pmax)^x]).
Across points: A against N at fixed Pmax (the theory: A ~ N), A against Pmax at fixed N
(A ~ Pmax^x), x against mu and contact law, and the collapse of N_s / (N Pmax^x) against
P / Pmax.

Avalanches (per decompression step, `granslip.engine.measure.slip_clusters`): the
cluster-size distribution, the mass-extent relation size ~ R_g^{d_s} (the theory assumes
d_s = 1 in 2D), and the mean extent against pressure, xi(P) ~ (P/P0)^{-zeta} with the
theory's zeta = nu/psi (2/3 Hertz, 1 Hooke).
"""

from __future__ import annotations

import numpy as np

MAX_FIT_POINTS = 20_000  # a random subset of this many for fits over more points


def power_fit(xv, yv, bootstrap: int = 500, seed: int = 0) -> dict:
    """Least squares of log y on log x: slope, prefactor, 95% intervals (covariance and
    bootstrap over points). Over more than MAX_FIT_POINTS points (the clusters of a long
    study) a fixed random subset of that many is fitted: the slope's interval is then
    already far below the scatter of the points."""
    xv, yv = np.asarray(xv, float), np.asarray(yv, float)
    ok = (xv > 0) & (yv > 0)
    lx, ly = np.log(xv[ok]), np.log(yv[ok])
    if len(lx) > MAX_FIT_POINTS:
        keep = np.random.default_rng(seed).choice(len(lx), MAX_FIT_POINTS, replace=False)
        lx, ly = lx[keep], ly[keep]
    if len(lx) < 2 or np.ptp(lx) == 0:
        return {"slope": float("nan"), "points": int(len(lx))}
    if len(lx) > 2:
        coef, cov = np.polyfit(lx, ly, 1, cov=True)
        err = float(np.sqrt(cov[0, 0]))
    else:
        coef, err = np.polyfit(lx, ly, 1), float("nan")
    with np.errstate(over="ignore"):  # a steep fit over a narrow range: inf, not a warning
        prefactor = float(np.exp(coef[1]))
    out = {"slope": float(coef[0]), "prefactor": prefactor,
           "slope_ci95_cov": [float(coef[0] - 1.96 * err), float(coef[0] + 1.96 * err)],
           "points": int(len(lx))}
    if bootstrap and len(lx) > 2:
        rng = np.random.default_rng(seed)
        slopes = []
        for _ in range(bootstrap):
            k = rng.integers(0, len(lx), len(lx))
            if np.ptp(lx[k]) > 0:
                slopes.append(np.polyfit(lx[k], ly[k], 1)[0])
        out["slope_ci95_bootstrap"] = [float(v) for v in np.percentile(slopes, [2.5, 97.5])]
    return out


class ClusterTally:
    """A clusters table taken in chunks (``add``) and reduced to what its statistics read:
    the count of each size, the range of the pressure, and the clusters of two or more
    contacts in table order (the extent statistics use only those). A long study's table of
    10^8 rows is never held whole."""

    def __init__(self):
        self.counts = np.zeros(1, np.int64)  # clusters per size
        self.p_range = [np.inf, -np.inf]  # of the positive pressures
        self.positive = 0
        self._parts: list[tuple] = []

    def add(self, clusters: dict) -> ClusterTally:
        size = np.asarray(clusters["size"], float)
        p = np.asarray(clusters["pressure"], float)
        rg = np.asarray(clusters["rg"], float)
        if len(size):
            bc = np.bincount(size.astype(np.int64))
            if len(bc) > len(self.counts):
                self.counts = np.pad(self.counts, (0, len(bc) - len(self.counts)))
            self.counts[:len(bc)] += bc
        pos = p > 0
        if pos.any():
            self.p_range = [min(self.p_range[0], p[pos].min()), max(self.p_range[1], p[pos].max())]
            self.positive += int(pos.sum())
        keep = size >= 2
        self._parts.append((p[keep], size[keep], rg[keep]))
        return self

    def extended(self) -> dict:
        """The clusters of two or more contacts: pressure, size, rg."""
        if len(self._parts) != 1:  # joined once, kept joined
            parts = self._parts or [(np.zeros(0),) * 3]
            self._parts = [tuple(np.concatenate([part[i] for part in parts]) for i in range(3))]
        return dict(zip(("pressure", "size", "rg"), self._parts[0], strict=True))

    def stats(self, p0: float, min_size: int = 3, bins: int = 10) -> dict:
        """The statistics of the clusters added (all measured decompression steps)."""
        if min_size < 2:
            raise ValueError("min_size: the tally keeps the clusters of two or more contacts")
        ext = self.extended()
        size, rg, p = ext["size"], ext["rg"], ext["pressure"]
        total = int(self.counts.sum())
        sizes = np.arange(len(self.counts))
        largest = int(sizes[self.counts > 0].max(initial=0))
        big = (size >= min_size) & (rg > 0)
        mass_extent = power_fit(rg[big], size[big])
        mean = float(np.dot(sizes, self.counts)) / total if total else 0.0
        out = {"clusters": total, "mean_size": mean, "largest": largest, "d_s": mass_extent}
        # xi(P): mean extent of the clusters of a step, binned in pressure
        if self.positive > 2 and big.any():
            edges = np.geomspace(self.p_range[0], self.p_range[1] * (1 + 1e-12), bins + 1)
            idx = np.digitize(p, edges) - 1
            centres, xi = [], []
            for b in range(bins):
                m = idx == b
                if m.sum() >= 3:
                    centres.append(np.sqrt(edges[b] * edges[b + 1]))
                    xi.append(float(np.average(rg[m], weights=size[m])))
            out["xi_pressure"] = centres
            out["xi"] = xi
            fit = power_fit(np.array(centres) / p0, xi)
            out["zeta"] = {**fit, "zeta": -fit["slope"]}
            if "slope_ci95_cov" in fit:
                out["zeta"]["zeta_ci95_cov"] = sorted(-v for v in fit["slope_ci95_cov"])
            if "slope_ci95_bootstrap" in fit:
                out["zeta"]["zeta_ci95_bootstrap"] = sorted(-v for v in fit["slope_ci95_bootstrap"])
        hist_edges = np.unique(np.geomspace(1, max(largest, 1, 2) + 1, 15).astype(int))
        counts, _ = np.histogram(sizes, bins=hist_edges, weights=self.counts)
        out["size_hist"] = {"edges": hist_edges.tolist(), "counts": counts.tolist()}
        return out
