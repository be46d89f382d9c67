r"""Cumulative slip counts of decompression legs (freud style: ``compute()``, then read).

For a decompression leg with turnaround pressure :math:`P_{\max}` and steps k = 0, 1, ...
ending at pressures :math:`P_k` with :math:`s_k` slips, the cumulative count is
:math:`\mathcal N_s(P_k) = \sum_{i \le k} s_i`, the paper's Eq. (1) from :math:`P_{\max}` down
to :math:`P_k` (with :math:`\mathcal N_s(P_{\max}) = 0`). Which slips are counted is the
config's ``slips.count``: distinct contacts that slipped in the step (default) or stick-slip
onsets.

``C``, the paper's "constant of the order of the number of decompression steps", is taken
here as exactly that: the mean number of decompression steps per leg. It depends on the
strain step, which is why the report also shows :math:`\mathcal N_s` itself.
"""

from __future__ import annotations

import numpy as np

from granslip.protocol.record import leg_ends

COUNT_COLUMNS = {"contacts": "slips_contacts", "onsets": "slips_onsets",
                 "new": "slips_new", "moved": "slips_moved"}
# every slip measure of a step, by name (`granslip.config.Slips`): the counts and the two
# continuous measures
MEASURE_COLUMNS = {**COUNT_COLUMNS, "repeated": "slips_repeated", "slip_distance": "slip_distance",
                   "friction_work": "friction_work"}


def decompression_legs(table: dict, count: str = "contacts", run: str = "") -> list[dict]:
    """Measured decompression legs of a per-step table, each with its turnaround pressure,
    the slips of ``count`` (a key of `MEASURE_COLUMNS`), and every other measure in
    ``measures`` (those a table of an older version lacks are left out). ``whole`` says
    whether the leg and the compression before it reached their targets (`leg_ends`; legs of
    tables that do not record it count as whole), ``cut`` why not ('' where whole)."""
    col = MEASURE_COLUMNS[count]
    ends = leg_ends(table)
    ended = {(e.seed, e.cycle, e.direction): e for e in ends or []}
    legs = []
    seeds = np.unique(table["seed"])
    for seed in seeds:
        for cycle in np.unique(table["cycle"][table["seed"] == seed]):
            base = (table["seed"] == seed) & (table["cycle"] == cycle)
            dec = base & (table["direction"] == "decompress")
            comp = base & (table["direction"] == "compress")
            if not dec.any() or not comp.any() or not table["measured"][dec][0]:
                continue
            order = np.argsort(table["step"][dec])
            p = table["pressure"][dec][order]
            s = table[col][dec][order]
            leg = {
                "run": run, "seed": int(seed), "cycle": int(cycle),
                "p_max": float(table["pressure"][comp][np.argmax(table["step"][comp])]),
                "pressure": p, "slips": s, "cumulative": np.cumsum(s),
                "measures": {name: table[c][dec][order] for name, c in MEASURE_COLUMNS.items()
                             if c in table},
                "steps": int(dec.sum()),
                "whole": True, "cut": "",
            }
            if ends is not None:
                for direction in ("compress", "decompress"):
                    e = ended[(int(seed), int(cycle), direction)]
                    if not e.reached:
                        leg.update(whole=False, cut=e.sentence())
                        break
            for key in ("phi", "z", "mobilized", "contacts", "rattlers", "strain",
                        "strain_step", "mean_overlap", "overlap_change", "slipped_fraction",
                        "wall_time", "relax_steps", "events", "linear_solves",
                        "sliding_end", "started_sliding", "stopped_sliding", "fallback",
                        "dynamics_corrections"):
                if key in table:
                    leg[key] = table[key][dec][order]
            legs.append(leg)
    return legs


class SlipCurve:
    """Cumulative slips against pressure, per leg and averaged on a common grid.

    Legs turn around at slightly different Pmax, so they are averaged at equal
    u = P / Pmax (of each leg), on a grid from the largest u any leg's end reaches up to 1,
    and ``pressure`` is u times the mean Pmax (the paper's "Pmax averaged over these
    legs"). Each leg's N_s is interpolated linearly (N_s is piecewise constant between
    steps; the interpolation spreads a step's slips over its pressure drop). The spread is
    the standard deviation between legs.
    """

    def __init__(self, grid_points: int = 60):
        self.grid_points = grid_points

    def compute(self, legs: list[dict]) -> SlipCurve:
        if not legs:
            raise ValueError("no measured decompression legs in the run(s): run more cycles "
                             "than protocol.discard_cycles")
        self.legs = legs
        self.p_max = float(np.mean([leg["p_max"] for leg in legs]))
        u_lo = max(max(leg["pressure"].min(), 0.0) / leg["p_max"] for leg in legs)
        u = np.linspace(u_lo, 1.0, self.grid_points)
        self.pressure = u * self.p_max
        curves = []
        for leg in legs:
            # prepend the turnaround (N_s = 0 at P = Pmax); P decreases along the leg
            uleg = np.concatenate([[1.0], leg["pressure"] / leg["p_max"]])
            n = np.concatenate([[0.0], leg["cumulative"]])
            # a relaxation can end slightly above the previous step's P: keep P monotone
            uleg = np.minimum.accumulate(uleg)
            curves.append(np.interp(u, uleg[::-1], n[::-1]))
        self.per_leg = np.array(curves)
        self.ns = self.per_leg.mean(axis=0)
        self.ns_spread = self.per_leg.std(axis=0, ddof=1) if len(legs) > 1 else np.zeros_like(
            self.ns)
        self.c = float(np.mean([leg["steps"] for leg in legs]))
        self.n_legs = len(legs)
        return self

    def density(self, bins: int = 12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Slip density n(P) = -dN_s/dP in logarithmic pressure bins, averaged over legs:
        (bin centres, n, spread between legs)."""
        lo = max(min(leg["pressure"][leg["pressure"] > 0].min() for leg in self.legs), 1e-300)
        edges = np.geomspace(lo, self.p_max, bins + 1)
        per_leg = []
        for leg in self.legs:
            p_prev = np.concatenate([[leg["p_max"]], leg["pressure"][:-1]])
            # each step's slips belong to the pressure interval it crossed; bin by its middle
            mid = np.sqrt(np.clip(p_prev, lo, None) * np.clip(leg["pressure"], lo, None))
            counts, _ = np.histogram(mid, bins=edges, weights=leg["slips"])
            per_leg.append(counts / np.diff(edges))
        per_leg = np.array(per_leg)
        centres = np.sqrt(edges[1:] * edges[:-1])
        spread = per_leg.std(axis=0, ddof=1) if len(per_leg) > 1 else np.zeros(bins)
        return centres, per_leg.mean(axis=0), spread


def local_slope(p: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """d log n / d log P by centred differences (where n > 0)."""
    ok = (n > 0) & (p > 0)
    lp, ln = np.log(p[ok]), np.log(n[ok])
    if len(lp) < 3:
        return np.zeros(0), np.zeros(0)
    return np.exp(0.5 * (lp[1:] + lp[:-1])), np.diff(ln) / np.diff(lp)
