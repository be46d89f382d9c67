"""Avalanches of the quasistatic path: the non-affine displacement, the records of a run, and
the size exponent's estimator."""

import os

import numpy as np
import pytest
from conftest import tiny

from granslip.analysis.avalanche_snapshots import write_cores_from_snapshots
from granslip.analysis.avalanche_stats import above, drops, per_leg, resolution
from granslip.analysis.avalanches import AvalancheStudy
from granslip.analysis.fit import size_exponent
from granslip.analysis.report import Analysis
from granslip.io import lammps
from granslip.io.rundir import read_table
from granslip.protocol import experiment
from granslip.protocol.avalanche import (
    d2min,
    extent,
    neighbour_pairs,
    nonaffine_cores,
    nonaffine_displacement,
    participation,
)
from granslip.protocol.record import AVALANCHE_COLUMNS, CORE_COLUMNS


def test_affine_motion_has_no_nonaffine_part():
    rng = np.random.default_rng(1)
    x0 = rng.uniform(0, 10, (50, 2))
    free = np.ones(50, bool)
    free[:5] = False
    gap0, gap1 = (0.0, 10.0), (0.2, 9.5)  # bottom wall up by 0.2, gap to 9.5
    x1 = x0.copy()
    x1[:, 1] = 0.2 + x0[:, 1] * 0.95
    assert np.max(nonaffine_displacement(x0, x1, free, gap0, gap1)) < 1e-12
    x1[7] += [0.03, -0.04]  # one disk moved on top of the affine map
    d = nonaffine_displacement(x0, x1, free, gap0, gap1)
    assert d[7] == pytest.approx(0.05) and np.max(np.delete(d, 7)) < 1e-12
    x1[2] += [1.0, 0.0]  # a wall particle is not counted
    assert nonaffine_displacement(x0, x1, free, gap0, gap1)[2] == 0.0


def test_participation_counts_the_disks_that_share_the_motion():
    assert participation(np.full(50, 0.3)) == pytest.approx(50)
    assert participation(np.r_[1.0, np.zeros(49)]) == pytest.approx(1)
    # one disk moving and its 1/r elastic far field: few disks, however far the field goes
    r = np.arange(1.0, 2000.0)
    assert participation(np.r_[10.0, 1.0 / r]) < 2.5
    assert participation(np.zeros(5)) == 0.0


def _point_source(half: int, core: float):
    """A disk at the origin moving by ``core`` and the 1/r elastic far field on a square
    lattice of half-width ``half``."""
    g = np.arange(-half, half + 1.0)
    pos = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    r = np.hypot(pos[:, 0], pos[:, 1])
    return pos, np.where(r > 0, 1.0 / np.maximum(r, 1.0), core)


def test_extent_measures_the_core_not_the_far_field():
    pos = np.array([[0.0, 0.0], [2.0, 0.0], [7.0, 3.0]])
    assert extent(pos, np.array([0.1, 0.1, 0.0])) == pytest.approx(1.0)
    assert extent(pos, np.array([0.0, 0.0, 0.3])) == 0.0
    assert extent(pos, np.zeros(3)) == 0.0
    # a 1/r far field adds only logarithmically in the box size L with the d^4 weight (a d^2
    # weight would grow as L / sqrt(ln L))
    small, large = _point_source(25, 1.0), _point_source(250, 1.0)
    assert extent(*large) / extent(*small) < 1.3
    assert extent(*large) < 5.0

    def d2_weighted(pos, d):
        return extent(pos, np.sqrt(d))  # d^4 of sqrt(d) is d^2

    assert d2_weighted(*large) / d2_weighted(*small) > 5.0


def _square_lattice(nx: int, ny: int):
    """Touching disks of diameter 1 on a square lattice: each has the 4 nearest as its first
    shell (the diagonal ones are sqrt(2) - 1 apart, beyond the shell's gap)."""
    g = np.stack(np.meshgrid(np.arange(nx, dtype=float), np.arange(ny, dtype=float)),
                 axis=-1).reshape(-1, 2)
    return g, np.full(len(g), 0.5)


def test_d2min_vanishes_for_an_affine_field_and_has_its_value_around_a_moved_disk():
    pos, rad = _square_lattice(12, 10)
    pairs, sep = neighbour_pairs(pos, rad)
    assert len(pairs) == 11 * 10 + 12 * 9  # the 4 nearest, no diagonal
    jac = np.array([[0.013, -0.021], [0.007, 0.018]])
    affine = pos @ jac.T + [0.3, -0.1]
    assert np.max(d2min(affine, pairs, sep)) < 1e-24
    # one disk moved by u, its 4 neighbours at rest: no affine map absorbs it, D2min = 4 u^2;
    # a neighbour's best map takes half of it on each of two bonds: u^2 / 2
    u = np.array([0.03, -0.04])
    k = 5 * 12 + 6
    disp = affine.copy()
    disp[k] += u
    dsq = d2min(disp, pairs, sep)
    assert dsq[k] == pytest.approx(4 * u @ u, rel=1e-12)
    for nb in (k - 1, k + 1, k - 12, k + 12):
        assert dsq[nb] == pytest.approx(u @ u / 2, rel=1e-12)
    assert np.max(np.delete(dsq, [k, k - 1, k + 1, k - 12, k + 12])) < 1e-24


def _turning_pairs(shape, pairs):
    """Disks of a square lattice at rest but for pairs of neighbours turning: ``pairs`` of
    (first disk, amplitude), the first moving up and its right neighbour down."""
    pos, rad = _square_lattice(*shape)
    disp = np.zeros_like(pos)
    for k, u in pairs:
        disp[k], disp[k + 1] = [0, u], [0, -u]
    return pos, rad, disp


def test_two_distant_rearrangements_are_two_cores():
    a, b, lone = 10 * 60 + 10, 10 * 60 + 45, 3 * 60 + 40  # a and b 35 diameters apart
    pos, rad, disp = _turning_pairs((60, 20), [(a, 0.1), (b, 0.06)])
    disp[lone] = [0, 0.05]
    # D2min: 0.065 on the strong pair's disks, at most 0.077 of it on their neighbours; the
    # same shape 0.36 times as high on the weak pair; the lone disk's 4 u^2 = 0.15 of it
    q = d2min(disp, *neighbour_pairs(pos, rad))
    cores = nonaffine_cores(pos, rad, disp, threshold=0.1, min_disks=2)
    assert len(cores) == 2 and list(cores.disks) == [2, 2]
    assert cores.rg == pytest.approx([0.5, 0.5], rel=1e-12)
    assert cores.d2min == pytest.approx([q[a], 0.36 * q[a]], rel=1e-12)
    assert cores.peak == pytest.approx([0.1, 0.06], rel=1e-12)
    assert cores.centre == pytest.approx(np.array([[10.5, 10.0], [45.5, 10.0]]))
    assert list(np.flatnonzero(cores.core >= 0)) == [a, a + 1, b, b + 1]
    assert cores.core[a] == 0 and cores.core[b] == 1
    # a lone disk is found where a core may be one disk, and then holds its neighbours
    # (D2min u^2 / 2, an eighth of its own, above the threshold share of it)
    three = nonaffine_cores(pos, rad, disp, threshold=0.1, min_disks=1)
    assert len(three) == 3 and three.disks[2] == 5
    assert three.rg[2] == pytest.approx(np.sqrt(4 / 5), rel=1e-12)
    # the weaker core under a higher threshold share, and nothing without motion
    assert len(nonaffine_cores(pos, rad, disp, threshold=0.5, min_disks=2)) == 1
    assert len(nonaffine_cores(pos, rad, disp, threshold=0.5, min_disks=3)) == 0
    assert len(nonaffine_cores(pos, rad, np.zeros_like(disp), 0.1, 1)) == 0


def test_wall_particles_are_neighbours_but_never_in_a_core():
    pos, rad = _square_lattice(20, 10)
    free = pos[:, 1] > 0  # the bottom row is a wall
    disp = np.zeros_like(pos)
    k = 1 * 20 + 8  # a disk on the wall, sliding along it
    u = np.array([0.05, 0.0])
    disp[k] = u
    cores = nonaffine_cores(pos, rad, disp, 0.1, 3, free=free)
    # the wall below holds still with its neighbours: no affine map absorbs the slide
    assert len(cores) == 1 and cores.d2min[0] == pytest.approx(4 * u @ u, rel=1e-12)
    assert np.all(cores.core[~free] == -1) and cores.core[k] == 0
    assert cores.disks[0] == 4  # the disk and its free neighbours (u^2 / 2 each)


def test_a_weak_core_that_reaches_a_strong_one_is_one_rearrangement_with_it():
    a = 15 * 40 + 10
    # a weaker pair one row up and two disks along: apart at the step's threshold, joined
    # through the strong pair's neighbours at its own
    pos, rad, disp = _turning_pairs((40, 30), [(a, 0.1), (a + 40 + 2, 0.05)])
    q = d2min(disp, *neighbour_pairs(pos, rad))
    assert q[a + 40 + 2] > 0.1 * q.max()  # found as a core at the step's threshold
    cores = nonaffine_cores(pos, rad, disp, threshold=0.1, min_disks=2)
    assert len(cores) == 1 and cores.core[a] == 0 and cores.core[a + 42] == -1
    far = nonaffine_cores(*_turning_pairs((40, 30), [(a, 0.1), (a + 40 + 20, 0.05)]), 0.1, 2)
    assert len(far) == 2


def test_a_core_across_a_periodic_seam_is_as_compact_as_inside():
    width = 30.0
    pos, rad = _square_lattice(30, 8)
    disp = np.zeros_like(pos)
    row = 4 * 30
    inside, seam = [row + 14, row + 15], [row + 29, row]  # x = 29 and x = 0 touch in x
    pairs, _ = neighbour_pairs(pos, rad, width)
    assert {tuple(p) for p in pairs.tolist()} >= {(row, row + 29)}
    for pair in (inside, seam):
        disp[:] = 0.0
        disp[pair[0]], disp[pair[1]] = [0, 0.1], [0, -0.1]
        d = np.hypot(disp[:, 0], disp[:, 1])
        assert extent(pos, d, width) == pytest.approx(0.5, rel=1e-12)
        cores = nonaffine_cores(pos, rad, disp, 0.1, 2, width)
        assert len(cores) == 1 and cores.rg[0] == pytest.approx(0.5, rel=1e-12)
    assert extent(pos, d) > 14  # without the seam's image: across the box
    assert cores.centre[0, 0] % width == pytest.approx(29.5)


def test_size_exponent_recovers_a_power_law():
    rng = np.random.default_rng(3)
    tau = 1.8
    # integer sizes >= 2 from the continuous law rounded: p(s) ~ s^-tau
    s = np.floor((1.5) * (1 - rng.random(20000)) ** (-1 / (tau - 1)) + 0.5)
    assert size_exponent(s, 2) == pytest.approx(tau, abs=0.05)
    assert np.isnan(size_exponent(np.array([2, 3]), 2))


@pytest.mark.slow
def test_avalanche_records_of_a_run(tmp_path):
    """Relative steps with a narrow band mark jumps: each is a row of avalanches.csv whose
    released energy (work of the strain less the elastic energy gained) is what sliding and
    damping dissipated, for Hooke contacts."""
    # a length between this run's largest non-affine displacements (1.1e-5 to 3.4e-5)
    cfg = tiny(contact={"model": "hooke"},
               protocol={"p_max": 2.0, "decompress_step": "overlap", "step_fraction": 0.01,
                         "step_fraction_band": 0.02, "affine_shear": True},
               slips={"avalanche_length": 1.5e-5})
    with open(os.devnull, "w") as devnull:
        experiment.run(cfg, tmp_path / "run", stream=devnull)
    aval = read_table(tmp_path / "run" / "avalanches.csv")
    steps = read_table(tmp_path / "run" / "steps.csv")
    jumps = (steps["direction"] == "decompress") & (steps["jump"] == 1)
    assert jumps.sum() > 0 and len(aval["step"]) == jumps.sum()
    assert list(aval) == list(AVALANCHE_COLUMNS)
    assert np.all(aval["jump_size"] > 1.02)  # beyond the band, by definition
    # so every jump's own drop passes the resolution the band and refinements give
    assert np.all(drops(aval, cfg.protocol, cfg.system.n) > resolution(cfg))
    assert resolution(cfg) == pytest.approx(cfg.system.n * 0.02 * 0.01)
    # the released energy is a small difference of the strain's work and the elastic
    # energy's change: known to the balance's residual, a few per cent of the smallest
    row = {(s, c, k): n for n, (s, c, k) in enumerate(zip(steps["seed"], steps["cycle"],
                                                          steps["step"]))
           if steps["direction"][n] == "decompress"}
    at = np.array([row[key] for key in zip(aval["seed"], aval["cycle"], aval["step"])])
    settled = (steps["converged"][at] == 1) & (steps["converged"][at - 1] == 1)
    assert settled.sum() >= 3
    dissipated = aval["energy_truncated"] + aval["energy_damped"]
    gap = (np.abs(aval["energy_released"] - dissipated) / dissipated)[settled]
    assert np.max(gap) < 0.1 and np.median(gap) < 0.03  # measured 0.057, 0.0026
    assert np.all(aval["grains"] >= aval["largest_cluster"])
    assert np.all((aval["extent"] >= 0) & (aval["extent"] < cfg.system.box[1]))
    assert np.all((aval["opened"] >= 0) & (aval["closed"] >= 0))
    assert np.all(aval["p_start"] >= aval["pressure"])
    # each avalanche's snapshot holds the non-affine field its row was measured from
    length = cfg.slips.avalanche_length
    for k in range(len(aval["step"])):
        snap = (tmp_path / "run" / "seeds" / f"seed_{int(aval['seed'][k])}" / "snapshots"
                / f"{aval['snapshot'][k]}.particles.dump")
        part = lammps.read_dump(snap)[0]
        mag = np.hypot(part["dxna"], part["dyna"])
        assert mag.max() == pytest.approx(aval["max_nonaffine"][k], rel=1e-12)
        assert np.count_nonzero(mag > length) == aval["grains"][k]
        assert participation(mag[part["type"] < 3]) == pytest.approx(
            aval["participation"][k], rel=1e-9)
    # each avalanche's cores, in cores.csv, measured from the field its snapshot shows
    cores = read_table(tmp_path / "run" / "cores.csv")
    assert list(cores) == list(CORE_COLUMNS) and np.all(aval["cores"] >= 1)
    assert len(cores["core"]) == aval["cores"].sum()
    assert np.all(cores["disks"] >= cfg.slips.core_disks)
    for k in range(len(aval["step"])):
        mine = (cores["seed"] == aval["seed"][k]) & (cores["cycle"] == aval["cycle"][k]) \
            & (cores["step"] == aval["step"][k])
        assert np.all(cores["p_start"][mine] == aval["p_start"][k])
        assert np.all(cores["max_nonaffine"][mine] <= aval["max_nonaffine"][k])
        assert list(cores["core"][mine]) == list(range(int(aval["cores"][k])))
    # a run before the table gets it from its snapshots: the same cores
    made = tmp_path / "run" / "cores.csv"
    with pytest.raises(FileExistsError, match="exists"):
        write_cores_from_snapshots(tmp_path / "run")
    made.rename(tmp_path / "run_cores.csv")
    assert write_cores_from_snapshots(tmp_path / "run") == len(cores["core"])
    again = read_table(made)
    for c in ("seed", "cycle", "step", "core", "disks", "p_start", "jump_size"):
        assert np.array_equal(again[c], cores[c]), c
    for c in ("rg", "d2min", "max_nonaffine", "x", "y"):
        assert again[c] == pytest.approx(cores[c], rel=1e-12, abs=1e-15), c
    # and the report shows the largest of the measured legs
    a = Analysis([tmp_path / "run"]).compute()
    row, _ = a.largest_avalanche()
    measured = aval["cycle"] >= cfg.protocol.discard_cycles
    assert row["participation"] == aval["participation"][measured].max()
    assert ("largest_avalanche" in a.figures()) == (row["participation"] > 0)
    # the table counts the avalanches that moved a disk by the length apart
    study = AvalancheStudy(samples=20).compute([("run", tmp_path / "run", a)])
    moved = np.count_nonzero(measured & (aval["max_nonaffine"] >= length))
    assert 0 < moved < np.count_nonzero(measured)
    assert study.rows[0]["rearranging_per_leg"][0] == pytest.approx(moved / len(a.legs))
    only = AvalancheStudy(samples=20, rearranging=True).compute([("run", tmp_path / "run", a)])
    assert only.rows[0]["per_leg"][0] == study.rows[0]["rearranging_per_leg"][0]


def test_intervals_over_packings_carry_their_correlation():
    """Legs of one packing that all give its value: resampling legs sees 16 independent
    values, resampling packings 4, so the interval of the mean is sqrt(4) = 2 times wider
    (the standard error of 4 values against 16), and each resample keeps whole packings."""
    from granslip.analysis.quasistatic import bootstrap, resample

    value = {1: 0.0, 2: 1.0, 3: 3.0, 4: 6.0}
    legs = [{"seed": s, "cycle": c, "v": value[s]} for s in value for c in range(4)]
    groups = [leg["seed"] for leg in legs]
    rng = np.random.default_rng(1)
    for _ in range(20):
        pick = resample(rng, len(legs), groups)
        drawn = np.bincount(np.asarray(groups)[pick], minlength=5)
        assert len(pick) == len(legs) and np.all(drawn % 4 == 0)

    def mean(ls):
        return float(np.mean([leg["v"] for leg in ls]))

    m_legs, ci_legs = bootstrap(legs, mean, 4000)
    m_pack, ci_pack = bootstrap(legs, mean, 4000, by="seed")
    assert m_legs == m_pack == 2.5
    ratio = (ci_pack[1] - ci_pack[0]) / (ci_legs[1] - ci_legs[0])
    assert 1.6 < ratio < 2.4, ratio
    # one packing: nothing to resample
    assert bootstrap(legs[:4], mean, 100, by="seed")[1] is None


def test_fallbacks_per_band_count_departures_and_finishes_apart():
    """Per band of P/Pmax: the steps, their fallbacks by kind, and the steps where damped
    dynamics only finished a failed corrector (tables before that column: none counted;
    the marker -1 of a step measured before it is no finish)."""
    from granslip.analysis.avalanche_stats import BANDS, fallbacks

    u = np.array([0.9, 0.5, 0.2, 0.2, 0.05, 0.05, 0.01, 0.01])
    kinds = np.array(["instability:unstable", "", "numerical:corrector", "", "",
                      "instability:vanishing", "", ""])
    leg = {"pressure": 2.0 * u, "p_max": 2.0, "fallback": kinds,
           "dynamics_corrections": np.array([0, 2, 1, 0, 3, 1, -1, 1])}
    got = fallbacks([leg])
    assert [f["band"] for f in got] == [list(b) for b in BANDS]
    assert [f["steps"] for f in got] == [2, 2, 2, 2]
    assert [f["instability"] for f in got] == [1, 0, 1, 0]
    assert [f["numerical"] for f in got] == [0, 1, 0, 0]
    assert [f["finished_by_dynamics"] for f in got] == [1, 1, 2, 1]
    old = {k: v for k, v in leg.items() if k != "dynamics_corrections"}
    assert [f["finished_by_dynamics"] for f in fallbacks([old])] == [0, 0, 0, 0]
    # with event_down_to = 0.1 the steps that start below P/Pmax = 0.1 were relax steps:
    # the step from 0.2 to 0.05 counts, the vanishing mode of the step from 0.05 does not
    ranged = fallbacks([leg], 0.1)
    assert [f["steps"] for f in ranged] == [2, 2, 1, 0]
    assert [f["instability"] for f in ranged] == [1, 0, 0, 0]
    assert [f["numerical"] for f in ranged] == [0, 1, 0, 0]
    assert [f["finished_by_dynamics"] for f in ranged] == [1, 1, 1, 0]


def test_points_of_two_resolutions_agree_above_twice_the_coarser():
    """The same avalanches (drops from one power law, a Poisson number per leg) seen by two
    steps, each of which sees only 30 % of the drops within twice its resolution (as the
    avalanche study measured): the finer resolution counts more per leg, many half-widths
    apart; above the coarser resolution the coarser step's deficit still shows; above twice
    it (`AvalancheStudy(margin=2)`) the two count the same."""
    from granslip.analysis.quasistatic import bootstrap, separation
    from granslip.config import from_dict

    rng = np.random.default_rng(3)

    def point(eta):
        cfg = from_dict({"protocol": {"decompress_step": "overlap", "step_fraction": eta,
                                      "jump_refinements": 2}})
        res = resolution(cfg)
        legs = []
        for k in range(256):
            d = 0.5 * (1.0 - rng.random(rng.poisson(6.0))) ** (-1.0 / 0.8)  # p(D) ~ D^-1.8
            d = d[(d >= 2 * res) | ((d >= res) & (rng.random(len(d)) < 0.3))]
            legs.append({"seed": k, "cycle": 1, "aval": {"drop": d, "step": np.arange(len(d))}})
        return legs, res

    fine, r_fine = point(0.0015)
    coarse, r_coarse = point(0.006)
    assert r_coarse == pytest.approx(4 * r_fine)

    def apart(drop_min):
        return separation(bootstrap(above(fine, drop_min), per_leg, 1000),
                          bootstrap(above(coarse, drop_min), per_leg, 1000))

    assert apart(0.0) > 3
    common = max(r_fine, r_coarse)
    assert all(np.all(leg["aval"]["drop"] >= common) for leg in above(fine, common))
    assert apart(common) > 1.5
    assert apart(AvalancheStudy(margin=2).margin * common) < 1
    with pytest.raises(ValueError, match="margin"):
        AvalancheStudy(margin=0.5)
    # strain steps have no band, hence no resolution of this kind
    assert np.isnan(resolution(from_dict({})))


def test_rearranging_keeps_the_avalanches_that_moved_a_disk_by_the_length():
    """A jump that moved no free disk by ``slips.avalanche_length`` (a relaxation's lag
    released) is left out; every leg stays (one without avalanches counts as none), and a
    table without the column keeps all of its avalanches."""
    from granslip.analysis.avalanche_stats import rearranging

    legs = [{"seed": 1, "cycle": 1,
             "aval": {"max_nonaffine": np.array([0.2, 5e-4, 1e-3, 1e-5]),
                      "drop": np.array([9.0, 0.2, 0.5, 0.15]), "step": np.arange(4)}},
            {"seed": 2, "cycle": 1, "aval": {}},
            {"seed": 3, "cycle": 1, "aval": {"drop": np.array([1.0]), "step": np.array([3])}}]
    kept = rearranging(legs, 1e-3)
    assert list(kept[0]["aval"]["drop"]) == [9.0, 0.5]
    assert kept[1]["aval"] == {} and list(kept[2]["aval"]["drop"]) == [1.0]
    assert per_leg(kept) == 1.0 and per_leg(legs) == pytest.approx(5 / 3)


def test_the_event_range_keeps_the_avalanches_with_onsets_above_event_down_to():
    """An event point with ``event_down_to`` stepped its legs with the event stepper above
    P/Pmax = event_down_to only: the comparison keeps the avalanches with onsets there, of
    every column, and every leg (a leg without one counts as none)."""
    from granslip.analysis.avalanche_stats import band_rate, onsets_from

    legs = [{"seed": 1, "cycle": 1, "p_max": 2.0,
             "aval": {"p_start": np.array([1.9, 0.5, 0.2, 0.19, 0.02]),
                      "step": np.arange(5), "drop": np.array([5.0, 4.0, 3.0, 2.0, 1.0])}},
            {"seed": 2, "cycle": 1, "p_max": 1.0, "aval": {}},
            {"seed": 3, "cycle": 1, "p_max": 1.0,
             "aval": {"p_start": np.array([0.05]), "step": np.array([7]),
                      "drop": np.array([9.0])}}]
    kept = onsets_from(legs, 0.1)
    assert len(kept) == 3
    assert list(kept[0]["aval"]["drop"]) == [5.0, 4.0, 3.0]  # 0.19 / 2 < 0.1
    assert kept[1]["aval"] == {} and len(kept[2]["aval"]["step"]) == 0
    assert per_leg(kept) == 1.0 and per_leg(legs) == 2.0
    # the rates of the bands above are those of all the avalanches
    assert band_rate((0.3, 1.0))(kept) == band_rate((0.3, 1.0))(legs)
    assert onsets_from(legs, 0.0)[0]["aval"]["drop"].tolist() == [5.0, 4.0, 3.0, 2.0, 1.0]


def test_cores_of_two_runs_match_where_they_are_one_rearrangement():
    """The same rearrangement met by two runs: centres within r_max and onsets within a
    factor p_ratio, closest first, each core once; across a periodic seam too."""
    from granslip.analysis.avalanche_stats import matched_cores

    a = {"p_start": np.array([1.0, 0.5, 0.2, 0.05]), "x": np.array([5.0, 20.0, 30.0, 49.5]),
         "y": np.array([5.0, 20.0, 30.0, 10.0])}
    b = {"p_start": np.array([0.8, 0.45, 0.05, 0.04, 0.3]),
         "x": np.array([5.5, 21.0, 30.0, 0.5, 20.5]), "y": np.array([5.0, 20.0, 30.0, 10.0,
                                                                     20.0])}
    # b's core 2 is where a's core 2 was, but 4x later in P: another rearrangement; a's
    # core 1 has two candidates, the closer (b's 4) wins
    assert sorted(matched_cores(a, b)) == [(0, 0), (1, 4)]
    assert sorted(matched_cores(a, b, width=50.0)) == [(0, 0), (1, 4), (3, 3)]
    assert sorted(matched_cores(a, b, p_ratio=5.0)) == [(0, 0), (1, 4), (2, 2)]
    assert matched_cores(a, b, r_max=0.1) == []
    assert matched_cores(a, {"p_start": np.zeros(0), "x": np.zeros(0), "y": np.zeros(0)}) == []


def test_first_measured_legs_count_the_cores_both_runs_met():
    """Per packing only its first measured leg counts (the later ones have parted), only
    onsets at P/Pmax >= u_min, and only packings both points hold."""
    from granslip.analysis.avalanche_stats import first_legs_matched

    def leg(seed, cycle, p, x):
        p, x = np.asarray(p, float), np.asarray(x, float)
        return {"seed": seed, "cycle": cycle, "p_max": 1.0,
                "aval": {"p_start": p, "x": x, "y": np.zeros_like(x),
                         "step": np.arange(len(p))}}

    relax = [leg(1, 1, [0.9, 0.5, 0.05], [0.0, 10.0, 20.0]), leg(1, 2, [0.8], [30.0]),
             leg(2, 1, [0.6], [5.0]), leg(3, 1, [0.7], [0.0])]
    event = [leg(1, 2, [0.8], [30.0]), leg(1, 1, [0.85, 0.3, 0.05], [0.5, 40.0, 20.0]),
             leg(2, 1, [0.55, 0.2], [5.5, 9.0])]
    # packing 1: 0.9 ~ 0.85 (0.05 is below u_min); packing 2: 0.6 ~ 0.55; packing 3: relax only
    assert first_legs_matched(relax, event, 0.1) == (2, 3, 4)
    assert first_legs_matched(relax, event, 0.0) == (3, 4, 5)
    # across a periodic seam: x = 49.8 and 0.3 are 0.5 apart in a box 50 wide
    seam_a, seam_b = [leg(4, 1, [0.5], [49.8])], [leg(4, 1, [0.5], [0.3])]
    assert first_legs_matched(seam_a, seam_b, 0.1) == (0, 1, 1)
    assert first_legs_matched(seam_a, seam_b, 0.1, width=50.0) == (1, 1, 1)
