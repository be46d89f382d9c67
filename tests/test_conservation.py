"""Energy and momentum conservation of the undamped, sticking dynamics."""

import numpy as np
import pytest

from granslip.engine import Box, ContactLaw, Simulation, State, measure

LAW = ContactLaw("hooke", kn=1.0e3, kt=300.0, gamman=0.0, xmu=100.0)


@pytest.fixture(scope="module")
def packing():
    """A compressed triangular crystal (every disk has six persistent contacts, overlap 1%),
    given small random velocities and spins."""
    nx, ny, d = 10, 10, 0.99
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny))
    x = np.column_stack([(ix + 0.5 * (iy % 2)).ravel() * d,
                         iy.ravel() * d * np.sqrt(3) / 2])
    box = Box([-0.25, -0.25], [nx * d - 0.25, ny * d * np.sqrt(3) / 2 - 0.25])
    rng = np.random.default_rng(2)
    return State(x, 0.5, box, v=rng.normal(0, 2e-3, x.shape), omega=rng.normal(0, 4e-3, nx * ny))


def energy_drift(st0, dt, t_total):
    st = st0.copy()
    sim = Simulation(st, LAW, dt, skin=0.3)
    sim.setup()

    def total():
        kt, kr = measure.kinetic_energy(st)
        return kt + kr + measure.elastic_energy(sim)

    e0 = total()
    ncon0 = len(measure.contacts(sim))
    worst = 0.0
    for _ in range(20):
        sim.run(int(round(t_total / dt / 20)))
        worst = max(worst, abs(total() - e0))
    assert len(measure.contacts(sim)) == ncon0  # persistent contacts: no opening losses
    counts = st.slip_counts()
    assert counts["contacts"] == counts["onsets"] == 0  # all contacts stuck
    return worst / e0, st


def test_energy_conserved_to_second_order(packing):
    tc = np.pi * np.sqrt(0.5 / 1.0e3)
    d1, _ = energy_drift(packing, tc / 50, 20 * tc)
    d2, _ = energy_drift(packing, tc / 100, 20 * tc)
    assert d1 < 1e-6  # measured 3.7e-8
    # velocity Verlet: the energy error scales as dt^2
    assert 3.0 < d1 / d2 < 5.5


def test_momentum_conserved(packing):
    _, st = energy_drift(packing, 1e-3, 0.2)
    p0 = np.sum(packing.mass[:, None] * packing.v, axis=0)
    p1 = np.sum(st.mass[:, None] * st.v, axis=0)
    assert np.allclose(p0, p1, atol=1e-13)


# -- the energy bookkeeping: dissipation booked in the kernel and the kicks ----------------------

def strained_relaxation(law, dt, damping):
    """The crystal at rest, kicked out of equilibrium by an imposed move (`displace`, which
    books its work), relaxed back to rest by damped dynamics; returns (the balance's residual
    imposed work - d(elastic + kinetic) - dissipated, dissipated (dashpots, damping,
    sliding), slipped contacts)."""
    nx, ny, d = 10, 10, 0.99
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny))
    x = np.column_stack([(ix + 0.5 * (iy % 2)).ravel() * d,
                         iy.ravel() * d * np.sqrt(3) / 2])
    st = State(x, 0.5, Box([-0.25, -0.25], [nx * d - 0.25, ny * d * np.sqrt(3) / 2 - 0.25]))
    sim = Simulation(st, law, dt, skin=0.3, damping=damping)
    sim.setup()
    tc = np.pi * np.sqrt(0.5 / law.kn)
    sim.run(int(round(20 * tc / dt)))  # the crystal settles
    st.reset_slip_marks()

    def total():
        return measure.elastic_energy(sim) + sum(measure.kinetic_energy(st))

    e0 = total()
    sim.displace(np.random.default_rng(4).normal(0, 2e-3, (st.n, 2)))
    sim.run(int(round(30 * tc / dt)))
    assert sum(measure.kinetic_energy(st)) < 1e-9  # at rest again
    dissipated = st.energy[:, :3].sum(axis=0)
    return (st.imposed_work - (total() - e0) - dissipated.sum(), dissipated,
            st.slip_counts()["contacts"])


def test_energy_balance_of_a_sticking_relaxation_is_second_order():
    """Dashpots, viscous and Cundall damping, all contacts stuck, from rest to rest: what is
    left is velocity Verlet's O(dt^2) error of the springs' work (the dashpots' power, taken
    at the half-step velocities, errs by a boundary term that vanishes at rest)."""
    from granslip.engine.damping import Damping

    law = ContactLaw("hooke", kn=1.0e3, kt=300.0, gamman=5.0, xmu=100.0)
    damping = Damping(viscous=0.5, cundall_linear=0.3)
    tc = np.pi * np.sqrt(0.5 / 1.0e3)
    r1, dis1, slips = strained_relaxation(law, tc / 50, damping)
    r2, _, _ = strained_relaxation(law, tc / 100, damping)
    assert slips == 0 and dis1[0] > 0 and dis1[1] > 0  # dashpots and damping both work
    assert abs(r1) / dis1.sum() < 2e-3  # measured 1.2e-3
    assert 3.5 < r1 / r2 < 4.5  # measured 4.0


def test_energy_balance_with_sliding_contacts_converges():
    """At mu = 0.05 the kicked crystal slides and sticks in turn as it relaxes: a sliding
    contact's dissipation is the work done on it less what its spring stored, exact while it
    slides; each stick-slip switch leaves an O(dt) share (LAMMPS' history update is first
    order there)."""
    from granslip.engine.damping import Damping

    law = ContactLaw("hooke", kn=1.0e3, kt=300.0, gamman=5.0, xmu=0.05)
    damping = Damping(viscous=0.5, cundall_linear=0.3)
    tc = np.pi * np.sqrt(0.5 / 1.0e3)
    r1, dis1, slips = strained_relaxation(law, tc / 50, damping)
    r2, _, _ = strained_relaxation(law, tc / 100, damping)
    assert slips > 100 and dis1[2] > 0.2 * dis1.sum()  # sliding dissipates a good share
    assert abs(r1) / dis1.sum() < 5e-3  # measured 3.4e-3
    assert 1.8 < r1 / r2 < 2.8  # measured 2.4


def test_oblique_collision_books_the_kinetic_energy_lost():
    """Two spinning disks in an oblique collision slide, stick, and part: the kinetic energy
    they lose is what the dashpots and the sliding dissipated (a Hooke spring that opens
    loaded gives its energy up too), to first order in dt (they meet and part moving)."""
    law = ContactLaw("hooke", kn=1.0e4, kt=2.0e3, gamman=20.0, xmu=0.3)
    x = np.array([[0.0, 0.0], [1.15, 0.35]])
    st0 = State(x, [0.5, 0.7], Box([-10, -10], [10, 10], (False, False)),
                v=[[0.5, 0.0], [-0.5, 0.0]], omega=[3.0, -1.0])
    tc = np.pi * np.sqrt(0.5 / 1.0e4)
    out = []
    for dt in (tc / 50, tc / 100):
        st = st0.copy()
        sim = Simulation(st, law, dt, skin=0.3)
        sim.setup()
        st.reset_slip_marks()
        k0 = sum(measure.kinetic_energy(st))
        sim.run(int(round(1.0 / dt)))
        assert measure.elastic_energy(sim) == 0.0  # parted
        lost = k0 - sum(measure.kinetic_energy(st))
        dissipated = st.energy[:, :3].sum(axis=0)
        out.append((lost - dissipated.sum()) / lost)
        assert st.slip_counts()["contacts"] == 1 and dissipated[2] > 0  # it slid
    assert abs(out[0]) < 1.5e-2  # measured 8.7e-3
    assert 1.6 < out[0] / out[1] < 2.6  # measured 2.2
