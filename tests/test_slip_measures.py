"""The slip measures of a step on a case whose answer is known: one disk dragged over a fixed
disk at the Coulomb limit by a known distance (see `State.slip_counts`)."""

import numpy as np
import pytest
from test_friction import dragged_pair

from granslip.engine import measure

V_DRAG, DT = 0.01, 1e-4


def drag(model, steps, mobilized=None):
    """Drag a heavy disk (prescribed velocity V_DRAG) over a fixed one; mu = 0.05 and a
    1 % overlap, so the spring saturates at mu kn delta / kt = 1.7e-3 and the overlap changes
    by only 0.1 % over the 5e-3 drag."""
    st, sim = dragged_pair(model, overlap=0.01, v_drag=V_DRAG)
    sim.law = type(sim.law)(model, kn=1.0e4, kt=3.0e3, gamman=0.0, gammat=0.0, xmu=0.05)
    sim.dt = DT
    sim.setup()
    fn0 = float(measure.contacts(sim).fn[0])
    st.reset_slip_marks(mobilized)
    sim.run(steps)
    return st, sim, fn0


@pytest.mark.parametrize("model", ["hooke", "hertz"])
def test_plastic_slip_and_friction_work_of_a_dragged_disk(model):
    steps = 5000  # drag distance 5e-3, about three times the elastic range
    st, sim, fn0 = drag(model, steps)
    con = measure.contacts(sim)
    assert con.truncated[0]  # sliding at the end
    law = sim.law
    # the spring holds mu F_n at the end: |t| = mu kn delta / kt (Hooke and Hertz alike);
    # everything dragged beyond it slid
    elastic = law.xmu * law.kn * con.overlap[0] / law.kt_value
    assert np.linalg.norm(con.shear[0]) == pytest.approx(elastic, rel=1e-9)
    dragged = V_DRAG * DT * steps
    counts = st.slip_counts(moved_length=1e-4)
    assert counts["slip_distance"] == pytest.approx(dragged - elastic, rel=2e-4)
    # friction work: mu F_n times the slip, F_n falling slightly (0.1 %) during the drag
    fn1 = float(con.fn[0])
    assert fn1 < fn0
    w = counts["friction_work"]
    assert law.xmu * fn1 * counts["slip_distance"] < w < law.xmu * fn0 * counts["slip_distance"]
    # one contact reached the limit, it was not mobilized at the start, and it slid far
    assert counts["contacts"] == counts["new"] == counts["moved"] == counts["onsets"] == 1
    assert st.slip_counts(moved_length=1.0)["moved"] == 0


def test_a_contact_mobilized_at_the_start_is_not_a_new_slip():
    st, sim, _ = drag("hooke", 5000)  # the contact now slides at the limit
    sliding = measure.contacts(sim).pair
    st.reset_slip_marks(sliding)  # the next step starts from a mobilized contact
    sim.run(500)
    counts = st.slip_counts()
    assert counts["contacts"] == 1 and counts["new"] == 0
    assert counts["slip_distance"] == pytest.approx(V_DRAG * DT * 500, rel=1e-3)
    st.reset_slip_marks()  # not marked: the same slide is a new slip
    sim.run(500)
    assert st.slip_counts()["new"] == 1


def test_the_marks_survive_a_contact_that_opens():
    """A pair that slipped and then opened keeps its marks. Lifting the disk off shrinks the
    Coulomb cap to zero, so the spring's whole stored length slides back: the slip grows by
    exactly that length, and the contact stays one, not new, slip."""
    st, sim, _ = drag("hooke", 5000)
    sliding = measure.contacts(sim).pair
    st.reset_slip_marks(sliding)
    sim.run(200)
    before = st.slip_counts()
    stored = float(np.linalg.norm(st.pairs.shear[sliding[0]]))
    moving = int(np.flatnonzero(st.wall < 0)[0])
    fixed = 1 - moving
    normal = st.x[moving] - st.x[fixed]
    st.v[moving] = 0.5 * normal / np.linalg.norm(normal)  # lift off along the normal
    sim.run(400)
    assert len(measure.contacts(sim)) == 0
    after = st.slip_counts()
    assert after["contacts"] == 1 and after["new"] == 0
    # all but the spring left at the last touching timestep (overlap < v dt), which the
    # opening resets (LAMMPS) rather than slides
    law = sim.law
    left = law.xmu * law.kn * (0.5 * DT) / law.kt_value
    grown = after["slip_distance"] - before["slip_distance"]
    assert stored - left <= grown <= stored
