"""Coulomb stick/slip of one disk dragged over a fixed disk, and the shear history."""

import math

import numpy as np
import pytest

from granslip.engine import Box, ContactLaw, Simulation, State, measure
from granslip.engine.state import TRUNCATED


def dragged_pair(model, overlap=0.01, v_drag=0.01):
    """A fixed wall disk at the origin; a very heavy free disk pressed onto it from above and
    moving tangentially at constant speed (its inertia makes the contact forces negligible
    for its motion, so the kinematics are prescribed)."""
    r = 0.5
    x = np.array([[0.0, 0.0], [0.0, 2 * r - overlap]])
    v = np.array([[0.0, 0.0], [v_drag, 0.0]])
    st = State(x, r, Box([-5, -5], [5, 5], (False, False)), v=v, mass=[1.0, 1e15],
               wall=[0, -1])
    law = ContactLaw(model, kn=1.0e4, kt=3.0e3, gamman=0.0, gammat=0.0, xmu=0.3)
    return st, Simulation(st, law, dt=1e-3, skin=0.5)


@pytest.mark.parametrize("model", ["hooke", "hertz"])
def test_stick_then_slide_at_mu_fn(model):
    st, sim = dragged_pair(model)
    sim.setup()
    kt = sim.law.kt_value
    moving = int(np.flatnonzero(st.wall < 0)[0])
    x0 = st.x[moving, 0]
    stuck, slid = 0, 0
    for _ in range(1500):
        sim.run(1)
        con = measure.contacts(sim)
        assert len(con) == 1
        ft, mufn = con.ft_norm[0], con.mu_fn[0]
        # tangential spring stiffness of the law at this overlap
        reff = 0.25
        k = kt if model == "hooke" else kt * math.sqrt(reff * con.overlap[0])
        elastic = k * np.linalg.norm(con.shear[0])
        if con.truncated[0]:
            slid += 1
            assert ft == pytest.approx(mufn, rel=1e-12)
        else:
            stuck += 1
            assert ft < mufn
            # sticking: F_t is the spring force of the accumulated displacement
            assert ft == pytest.approx(elastic, rel=1e-9)
            if stuck > 1:
                drag = st.x[moving, 0] - x0
                assert np.linalg.norm(con.shear[0]) == pytest.approx(drag, rel=2e-2)
    assert stuck > 50 and slid > 50
    # the onset happened once: one stick-to-slip transition
    counts = st.slip_counts()
    assert (counts["contacts"], counts["onsets"]) == (1, 1)


def test_sliding_force_opposes_motion():
    st, sim = dragged_pair("hooke")
    sim.run(2000)
    con = measure.contacts(sim)
    assert con.truncated[0]
    # force on the fixed disk (i=wall) from the dragged one points along the drag;
    # on the dragged disk it is opposite to its velocity
    f_on_moving = con.ft[0] if st.wall[con.i[0]] < 0 else -con.ft[0]
    moving = int(np.flatnonzero(st.wall < 0)[0])
    assert np.dot(f_on_moving, st.v[moving]) < 0


def test_history_resets_when_contact_opens():
    st, sim = dragged_pair("hooke", overlap=0.002, v_drag=0.0)
    moving = int(np.flatnonzero(st.wall < 0)[0])
    st.v[moving] = [0.02, 0.0]
    sim.run(200)
    c = st.pairs
    assert np.linalg.norm(c.shear[0]) > 0
    st.v[moving] = [0.0, 0.05]  # lift off
    sim.run(200)
    assert np.all(st.pairs.shear == 0.0)
    assert not np.any(st.pairs.flags & TRUNCATED)
    st.v[moving] = [0.0, -0.05]  # come back: a new contact starts from zero history
    for _ in range(400):
        sim.run(1)
        con = measure.contacts(sim)
        if len(con):
            break
    assert len(con) == 1
    # only one step of (normal) approach was accumulated: no tangential memory
    assert np.linalg.norm(con.shear[0]) < 1e-5
