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
