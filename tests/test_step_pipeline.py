"""The fast step pipeline: compiled measurements give numpy's numbers to the bit, the quick
checks inside the compiled loop change nothing, and a step's bookkeeping does not grow with
the leg."""

import json

import numpy as np
import pytest
from conftest import compressed_walled_packing, tiny
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from granslip.engine import measure
from granslip.engine.state import SLIPPED, TRUNCATED
from granslip.io.rundir import Table
from granslip.protocol.measurements import start_step
from granslip.protocol.step_policies import LegHistory, step_policy
from granslip.protocol.steppers import RelaxStepper


@pytest.fixture(scope="module")
def slipping_packing():
    """A walled packing after a decompression step: slip marks, rattlers, wall contacts."""
    cfg = tiny()
    sim, walls = compressed_walled_packing(cfg, 0.3, n=160)
    start_step(sim, cfg)
    RelaxStepper(sim, walls, cfg).advance(-2e-4, None)
    assert np.count_nonzero(sim.state.pairs.flags & SLIPPED) > 5
    return sim, walls, cfg


def reference_contacts(sim):
    """The touching contacts by numpy fancy indexing (granslip 0.2's `contacts_and_forces`)."""
    s = sim.state
    rec, contact_ft = sim.contact_forces()
    c = s.pairs
    branch = s.x[c.i] - (s.x[c.j] + c.shift)
    r = np.linalg.norm(branch, axis=1)
    touch = s.radius[c.i] + s.radius[c.j] - r > 0
    b = branch[touch]
    n = b / np.linalg.norm(b, axis=1)[:, None]
    return {"pair": np.flatnonzero(touch), "i": c.i[touch], "j": c.j[touch], "branch": b,
            "overlap": (s.radius[c.i] + s.radius[c.j] - r)[touch], "fn": rec[touch, 0],
            "ft": rec[touch, 1:3], "shear": c.shear[touch],
            "truncated": (c.flags[touch] & TRUNCATED) > 0,
            "force": rec[touch, 0][:, None] * n + rec[touch, 1:3]}, contact_ft


def reference_coordination(state, i, j, rattler_contacts=2):
    n = state.n
    free = state.wall < 0
    active = np.ones(len(i), bool)
    alive = free.copy()
    while True:
        counts = np.zeros(n, np.int64)
        np.add.at(counts, i[active], 1)
        np.add.at(counts, j[active], 1)
        ratt = alive & (counts < rattler_contacts)
        if not ratt.any():
            break
        alive &= ~ratt
        active &= (alive[i] | ~free[i]) & (alive[j] | ~free[j])
    return float(counts[alive].sum() / alive.sum()), free & ~alive, active


@pytest.mark.slow
def test_contacts_equal_numpy_indexing_to_the_bit(slipping_packing):
    sim = slipping_packing[0]
    con, ft = measure.contacts_and_forces(sim)
    ref, ft_ref = reference_contacts(sim)
    for name, value in ref.items():
        assert np.array_equal(getattr(con, name), value), name
    assert np.array_equal(ft, ft_ref)


def test_equilibrium_and_coordination_equal_numpy_to_the_bit(slipping_packing):
    sim, walls, _ = slipping_packing
    st = sim.state
    ref, contact_ft = reference_contacts(sim)
    free = st.wall < 0
    fmean = float(np.mean(np.linalg.norm(ref["force"], axis=1)))
    sigma = np.einsum("ca,cb->ab", ref["branch"], ref["force"]) / walls.area
    z, rattler, active = reference_coordination(st, ref["i"], ref["j"])
    eq = measure.equilibrium(sim, walls.area)
    assert eq.ke == 0.5 * float(np.sum(st.mass[free, None] * st.v[free] ** 2))
    assert eq.mean_force == fmean
    fmax = float(np.max(np.hypot(contact_ft[free, 0], contact_ft[free, 1])))
    assert eq.force_residual == fmax / fmean
    rmean = float(np.mean(st.radius[free]))
    assert eq.torque_residual == float(np.max(np.abs(contact_ft[free, 2]))) / (fmean * rmean)
    assert eq.pressure == float(np.trace(sigma) / 2)
    assert eq.z == z
    coord = measure.coordination(st, measure.contacts(sim))
    assert coord["z"] == z and np.array_equal(coord["rattler"], rattler)
    assert np.array_equal(coord["load_bearing"], active) and coord["rattlers"] > 0


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 127, 128, 129, 300, 1000, 4097, 100003])
def test_pairwise_sum_is_numpys(n):
    rng = np.random.default_rng(n)
    a = rng.standard_normal(n) * np.exp(rng.uniform(-20.0, 20.0, n))
    assert 0.0 + measure.pairwise_sum(a, 0, n) == float(np.sum(a))


def test_largest_overlap_is_the_arrays_max(slipping_packing):
    st = slipping_packing[0].state
    assert measure.largest_overlap(st) == float(measure.pair_overlaps(st).max(initial=0.0))


def reference_clusters(state):
    """granslip 0.2's slip clusters (scipy's connected components)."""
    c = state.pairs
    sl = (c.flags & SLIPPED) > 0
    i, j = c.i[sl], c.j[sl]
    free_i, free_j = state.wall[i] < 0, state.wall[j] < 0
    both = free_i & free_j
    adj = coo_matrix((np.ones(both.sum()), (i[both], j[both])), shape=(state.n, state.n))
    _, label = connected_components(adj, directed=False)
    lab = label[np.where(free_i, i, j)]
    branch = state.x[i] - (state.x[j] + c.shift[sl])
    ri, rj = state.radius[i], state.radius[j]
    point = state.x[i] - branch * (ri / (ri + rj))[:, None]
    uniq, first, inv = np.unique(lab, return_index=True, return_inverse=True)
    k = len(uniq)
    size = np.bincount(inv, minlength=k)
    rel = point - point[first[inv]]
    mean = np.stack([np.bincount(inv, rel[:, d], k) for d in range(2)], axis=1) / size[:, None]
    rg = np.sqrt(np.bincount(inv, np.sum((rel - mean[inv]) ** 2, axis=1), k) / size)
    parts = np.unique(np.concatenate([i[free_i], j[free_j]]))
    nparts = np.bincount(np.searchsorted(uniq, label[parts]), minlength=k)
    return size, nparts, rg, mean + point[first]


def test_slip_clusters_equal_connected_components(slipping_packing):
    st = slipping_packing[0].state
    got = measure.slip_clusters(st)
    size, nparts, rg, centre = reference_clusters(st)
    assert len(got) > 1
    assert np.array_equal(got.size, size) and np.array_equal(got.particles, nparts)
    assert np.array_equal(got.rg, rg) and np.array_equal(got.centre, centre)


def test_checks_inside_the_loop_change_nothing(slipping_packing):
    """`run_checked` gives the state of separate runs with the quick test between them."""
    sim0, walls, cfg = slipping_packing
    RelaxStepper(sim0, walls, cfg).apply_strain(-1e-3)
    st = sim0.state
    free = st.wall < 0
    twin = sim0.state.copy()
    tol = np.array([free.sum(), 1e-3, float(np.mean(st.radius[free])), 1e-30, 1e-30, 1e-30])
    runs, settled = sim0.run_checked(8, 25, tol)
    assert runs == 8 and not settled
    from granslip.engine import Simulation

    sim1 = Simulation(twin, sim0.law, sim0.dt, skin=sim0.skin, damping=sim0.damping)
    sim1.resume()
    for _ in range(8):
        sim1.run(25)
    for name in ("x", "v", "omega", "force_torque"):
        assert np.array_equal(getattr(st, name), getattr(twin, name)), name
    assert np.array_equal(st.pairs.shear, twin.pairs.shear) and st.time == twin.time
    # a loose tolerance stops at the first check that passes, as the relaxation's loop does
    runs, settled = sim0.run_checked(8, 25, np.array([free.sum(), 1.0, 1.0, 1e30, 1e30, 1e30]))
    assert (runs, settled) == (1, True)


class FullHistory:
    """granslip 0.2's history: every step of the leg."""

    def __init__(self, p_turn, rate):
        self.p_turn, self.affine_overlap_rate = p_turn, rate
        self.strain_steps, self.overlap_change, self.pressure = [], [], []

    def record(self, e, c, p):
        self.strain_steps.append(e)
        self.overlap_change.append(c)
        self.pressure.append(p)


@pytest.mark.parametrize("mode", ["overlap", "pressure"])
def test_a_bounded_history_chooses_the_same_steps(mode):
    pc = tiny(protocol={"decompress_step": mode, "step_fraction": 0.01}).protocol
    policy = step_policy(pc, 1.5)
    rng = np.random.default_rng(1)
    short, full = LegHistory(2.0, 3.0), FullHistory(2.0, 3.0)
    p = 2.0
    for _ in range(400):
        strain = policy.next_strain(short)
        # the same choice as from the whole leg, rebuilt as 0.2 held it
        whole = LegHistory.from_json({"p_turn": 2.0, "affine_overlap_rate": 3.0,
                                      "strain_steps": full.strain_steps,
                                      "overlap_change": full.overlap_change,
                                      "pressure": full.pressure})
        assert strain == policy.next_strain(whole)
        p *= 1 - 0.01 * rng.uniform(0.5, 1.5)
        change = 0.01 * rng.uniform(-0.2, 1.5)
        short.record(strain, change, p)
        full.record(strain, change, p)
        assert policy.accepts(short, {"overlap_change": change, "pressure": p * 0.99}) == \
            policy.accepts(whole, {"overlap_change": change, "pressure": p * 0.99})


def test_the_cursor_does_not_grow_with_the_leg():
    h = LegHistory(2.0, 3.0)
    sizes = {}
    for k in range(1, 5001):
        h.record(1e-4, 0.01, 2.0 - 1e-4 * k)
        if k in (100, 5000):
            sizes[k] = len(json.dumps(h.to_json()))
    assert h.steps == 5000
    assert abs(sizes[5000] - sizes[100]) <= 2  # the step counter's digits


def test_table_rows_reach_the_disk_at_flush(tmp_path):
    t = Table(tmp_path / "t.csv", ["a", "b"])
    for k in range(5):
        t.append({"a": k, "b": 0.1 * k})
    assert not t.path.exists() and t.rows() == 5
    t.flush()
    t.append_columns({"b": np.array([1.5, 2.5])}, shared={"a": 7})
    assert t.path.read_text().splitlines()[-1] == "4,0.4" and t.rows() == 7
    t.flush()
    assert t.path.read_text().splitlines()[-2:] == ["7,1.5", "7,2.5"]
    again = Table(tmp_path / "t.csv", ["a", "b"])
    assert again.rows() == 7
    again.truncate(3)
    assert again.rows() == 3 and len(again.path.read_text().splitlines()) == 4


def test_many_rows_at_once_are_the_csv_writers_rows(tmp_path):
    """`Table.append_columns` (one %-formatting of all rows) writes what the csv module writes
    row by row, a shared text with a % and a comma included."""
    import csv

    rng = np.random.default_rng(3)
    cols = {"n": rng.integers(-5, 90, 40), "x": rng.normal(0, 1e3, 40) ** 3,
            "y": np.r_[0.0, -0.0, 1e-300, np.inf, rng.random(36)]}
    shared = {"tag": "a%s,b", "p": 0.1 + 0.2}
    t = Table(tmp_path / "t.csv", ["tag", "p", "n", "x", "y"])
    t.append_columns(cols, shared=shared)
    t.flush()
    with open(tmp_path / "r.csv", "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["tag", "p", "n", "x", "y"])
        for k in range(40):
            w.writerow([shared["tag"], repr(shared["p"]), int(cols["n"][k]),
                        repr(float(cols["x"][k])), repr(float(cols["y"][k]))])
    assert t.path.read_text() == (tmp_path / "r.csv").read_text()


def test_overlap_change_on_the_same_list_is_the_key_lookups(slipping_packing):
    """A step's overlap change through the start's pair indices (no rebuild since) equals the
    lookup of the start's contacts by key, to the bit."""
    from dataclasses import replace

    sim, walls, cfg = slipping_packing
    saved = sim.state.copy()
    try:
        st = sim.state
        start = start_step(sim, cfg, walls)
        free = st.wall < 0
        st.x[free] += np.random.default_rng(4).normal(0, 2e-4, (np.count_nonzero(free), 2))
        assert start.pairs is st.pairs
        by_key = replace(start, pairs=None, pair_index=None)
        assert start.overlap_change(st) == by_key.overlap_change(st) != 0.0
    finally:
        sim.state.assign(saved)


def test_reset_slip_marks_is_the_flag_arithmetic(slipping_packing):
    """The compiled reset equals the bit operations it replaces (granslip 0.3's numpy)."""
    from granslip.engine.state import MOBILIZED0, SLIPPED_BEFORE, TOUCHED, TOUCHING

    st = slipping_packing[0].state.copy()
    c = st.pairs
    rng = np.random.default_rng(5)
    c.flags[:] = rng.integers(0, 64, len(c.flags)).astype(np.uint8)
    mobilized = np.flatnonzero(rng.random(len(c.flags)) < 0.2)
    want = c.flags.copy()
    before = (want & SLIPPED) > 0
    want &= np.uint8(~(SLIPPED | MOBILIZED0 | TOUCHED | SLIPPED_BEFORE) & 0xFF)
    want[before] |= SLIPPED_BEFORE
    want[(want & TOUCHING) > 0] |= TOUCHED
    want[mobilized] |= MOBILIZED0
    st.energy[:] = 1.0
    st.reset_slip_marks(mobilized)
    assert np.array_equal(c.flags, want)
    assert not c.slip.any() and not c.work.any() and not c.onsets.any()
    assert not st.energy[:, :3].any() and (st.energy[:, 3:] == 1.0).all()


def test_slip_counts_are_the_flag_arithmetic(slipping_packing):
    """The compiled tallies equal the numpy expressions they replace (granslip 0.3's), the
    pairs that left the list included."""
    from granslip.engine.state import MOBILIZED0, SLIPPED_BEFORE, TOUCHED, LostPairs

    st = slipping_packing[0].state.copy()
    c = st.pairs
    rng = np.random.default_rng(7)
    c.flags[:] = rng.integers(0, 64, len(c.flags)).astype(np.uint8)
    c.slip[:] = rng.random(len(c.slip)) * (rng.random(len(c.slip)) < 0.3) * 1e-3
    m = 9
    st.lost = LostPairs(np.arange(m), rng.random(m) < 0.5, rng.random(m) * 1e-3,
                        rng.random(m), rng.random(m) < 0.5, rng.random(m) < 0.5)
    lost, moved = st.lost, 2e-4
    slipped = (c.flags & SLIPPED) > 0
    want = {
        "touched": int(np.count_nonzero(c.flags & TOUCHED)) + m,
        "contacts": int(np.count_nonzero(slipped)) + int(np.count_nonzero(lost.slipped)),
        "repeated": int(np.count_nonzero(slipped & ((c.flags & SLIPPED_BEFORE) > 0)))
        + int(np.count_nonzero(lost.slipped & lost.before)),
        "onsets": int(c.onsets.sum()) + st.lost_onsets,
        "new": int(np.count_nonzero(slipped & ((c.flags & MOBILIZED0) == 0)))
        + int(np.count_nonzero(lost.slipped & ~lost.mobilized)),
        "moved": int(np.count_nonzero(c.slip > moved)) + int(np.count_nonzero(lost.slip > moved)),
        "slip_distance": float(c.slip.sum() + lost.slip.sum()),
        "friction_work": float(c.work.sum() + lost.work.sum()),
    }
    assert st.slip_counts(moved) == want
    assert want["new"] > 0 and want["repeated"] > 0 and want["moved"] > 0


def test_kinetic_energy_and_worst_particle_are_numpys(slipping_packing):
    sim = slipping_packing[0]
    st = sim.state.copy()
    rng = np.random.default_rng(3)
    st.v[:] = rng.standard_normal(st.v.shape) * 1e-3
    st.omega[:] = rng.standard_normal(st.n) * 1e-3
    free = st.wall < 0
    assert measure.kinetic_energy(st) == (
        0.5 * float(np.sum(st.mass[free, None] * st.v[free] ** 2)),
        0.5 * float(np.sum(st.moment[free] * st.omega[free] ** 2)))
    _, contact_ft = sim.contact_forces()
    ft = contact_ft.copy()
    ft[np.flatnonzero(free)[:40]] = ft[np.flatnonzero(free)[40]]  # ties: the first one wins
    unit, ftol, ttol = 0.7, 1e-3, 2e-3
    rel = np.maximum(np.hypot(ft[:, 0], ft[:, 1]) / (unit * ftol),
                     np.abs(ft[:, 2]) / (unit * float(np.mean(st.radius[free])) * ttol))
    worst = np.flatnonzero(free)[np.argmax(rel[free])]
    assert measure.worst_particle(sim, unit, ftol, ttol, contact_ft=ft)[2] == worst
    tiny = 1e-158  # squares underflow: the square root's margin must not skip hypot
    assert measure.worst_particle(sim, unit * tiny, ftol, ttol, contact_ft=ft * tiny)[2] \
        == worst


def test_largest_overlap_near_ties_is_numpys():
    """The largest overlap skips hypot only where it cannot change the maximum: pairs a few
    ulp apart, and exact ties, still give numpy's value."""
    from granslip.engine.measure.contacts import max_pair_overlap

    rng = np.random.default_rng(11)
    n = 400
    x = rng.random((n, 2)) * 20
    radius = np.full(n, 0.5)
    pi, pj = np.arange(0, n - 1), np.arange(1, n)
    x[pj] = x[pi] + 0.99 * np.column_stack([np.cos(t := rng.random(n - 1) * 6.3), np.sin(t)])
    shift = np.zeros((n - 1, 2))
    d = x[pi] - x[pj]
    want = float((1.0 - np.hypot(d[:, 0], d[:, 1])).max(initial=0.0))
    assert max_pair_overlap(x, radius, pi, pj, shift) == want


def test_strain_displacement_is_the_masked_assignments(slipping_packing):
    from granslip.protocol.packing import BOTTOM, TOP
    from granslip.protocol.steppers.base import strain_displacement

    sim, walls, _ = slipping_packing
    st = sim.state
    for mode, moving in [("affine", "top"), ("affine", "both"), ("walls", "both")]:
        h, y0, strain = walls.height, walls.y_bottom, 3e-4
        dh = -strain * h
        db, dt = (0.0, dh) if moving == "top" else (-0.5 * dh, 0.5 * dh)
        want = np.zeros((st.n, 2))
        if mode == "affine":
            free = st.wall < 0
            y = st.x[free, 1]
            want[free, 1] = (y0 + db) + (y - y0) * ((h + dh) / h) - y
        want[st.wall == TOP, 1] = dt
        want[st.wall == BOTTOM, 1] = db
        saved = walls.to_array()
        got = strain_displacement(st, walls, strain, mode, moving)
        walls.assign(saved)
        assert np.array_equal(got, want)


def test_a_relaxation_hands_on_the_evaluation_of_its_end(slipping_packing):
    """The step's end is measured from its relaxation's last check: that evaluation is of
    the very state the relaxation left (it saves the measurement one)."""
    sim, walls, cfg = slipping_packing
    saved, wall_saved = sim.state.copy(), walls.to_array()
    start_step(sim, cfg)
    out = RelaxStepper(sim, walls, cfg).advance(-2e-4, None)
    assert out.end_evaluation is not None
    fresh = measure.packing(sim, walls.area)
    handed = measure.packing(sim, walls.area, evaluation=out.end_evaluation)
    assert fresh.pressure == handed.pressure and np.array_equal(fresh.sigma, handed.sigma)
    assert np.array_equal(out.end_evaluation[1], sim.contact_forces()[1])
    sim.state.assign(saved)
    walls.assign(wall_saved)
