"""Neighbor rebuilds keep the shear history exactly; checkpoints continue bit-for-bit."""

import numpy as np
import pytest

from granslip.engine import Box, ContactLaw, Simulation, State, measure
from granslip.engine.neighbor import NeighborError, rebuild
from granslip.protocol.packing import periodic_packing

LAW = ContactLaw.from_lammps("gran/hertz/history 2e4 NULL 50 NULL 0.3 1")


@pytest.fixture(scope="module")
def moving_packing():
    st = periodic_packing(300, 0.85, seed=4)
    rng = np.random.default_rng(9)
    st.v[:] = rng.normal(0, 0.5, st.v.shape)
    st.omega[:] = rng.normal(0, 1.0, st.n)
    return st


def history_by_tags(st: State):
    c = st.pairs
    touching = (c.flags & 1) > 0
    ti, tj = st.tag[c.i[touching]], st.tag[c.j[touching]]
    sh = c.shear[touching].copy()
    flip = ti > tj
    sh[flip] *= -1
    key = np.where(flip, tj * 10**6 + ti, ti * 10**6 + tj)
    o = np.argsort(key)
    return key[o], sh[o]


def test_history_survives_rebuilds(moving_packing):
    runs = {}
    for skin in (0.02, 1.0):
        st = moving_packing.copy()
        sim = Simulation(st, LAW, 1e-3, skin=skin)
        sim.run(1000)
        runs[skin] = (st, sim.neighbor_builds)
    (a, builds_a), (b, builds_b) = runs[0.02], runs[1.0]
    assert builds_a > 50 and builds_b <= 3  # the small skin rebuilt (and re-sorted) often
    ka, sa = history_by_tags(a)
    kb, sb = history_by_tags(b)
    assert np.array_equal(ka, kb)
    assert np.abs(sa).max() > 1e-4  # there is history to keep
    assert np.allclose(sa, sb, rtol=0, atol=1e-12)
    oa, ob = np.argsort(a.tag), np.argsort(b.tag)
    assert np.allclose(a.unwrapped()[oa], b.unwrapped()[ob], rtol=0, atol=1e-12)
    ca, cb = a.slip_counts(1e-6), b.slip_counts(1e-6)
    assert ca["contacts"] > 0 and ca["slip_distance"] > 0
    for key in ("contacts", "onsets", "new", "moved"):  # the skin changes no count
        assert ca[key] == cb[key], key
    for key in ("slip_distance", "friction_work"):  # summed in another order
        assert ca[key] == pytest.approx(cb[key], rel=1e-12), key


def test_checkpoint_continues_bit_for_bit(moving_packing):
    st = moving_packing.copy()
    sim = Simulation(st, LAW, 1e-3, skin=0.1, viscous=0.2)
    sim.run(300)
    saved = {k: np.copy(v) for k, v in st.to_arrays().items()}
    sim.run(300)
    restored = State.from_arrays(saved)
    sim2 = Simulation(restored, LAW, 1e-3, skin=0.1, viscous=0.2)
    sim2.resume()
    sim2.run(300)
    for name in ("x", "v", "omega", "force_torque"):
        assert np.array_equal(getattr(st, name), getattr(restored, name)), name
    assert np.array_equal(st.pairs.shear, restored.pairs.shear)
    assert st.slip_counts() == restored.slip_counts()


def test_too_small_periodic_box_is_refused():
    rng = np.random.default_rng(0)
    st = State(rng.uniform(0, 3, (8, 2)), 0.5, Box([0, 0], [3.0, 40.0]))
    with pytest.raises(NeighborError, match="shorter than 3"):
        rebuild(st, skin=0.3)


def test_contacts_dataclass_is_consistent(moving_packing):
    st = moving_packing.copy()
    sim = Simulation(st, LAW, 1e-3)
    sim.run(10)
    con = measure.contacts(sim)
    assert np.all(con.overlap > 0)
    assert np.all(con.ft_norm <= con.mu_fn * (1 + 1e-12))
