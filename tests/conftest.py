import numpy as np
import pytest

from granslip.engine import Box, ContactLaw, Simulation, State
from granslip.testing import lammps_ref


def pytest_collection_modifyitems(config, items):
    if lammps_ref.available():
        return
    skip = pytest.mark.skip(reason="LAMMPS (pip install 'lammps[mpi]') is not installed")
    for item in items:
        if "lammps" in item.keywords:
            item.add_marker(skip)


def two_disks(r1=0.5, r2=0.7, gap=0.05, v_rel=1.0, m1=1.0, m2=1.0):
    """Two free disks on the x axis approaching head-on, in a large open box."""
    x = np.array([[0.0, 0.0], [r1 + r2 + gap, 0.0]])
    v = np.array([[0.5 * v_rel, 0.0], [-0.5 * v_rel, 0.0]])
    box = Box([-10, -10], [10, 10], (False, False))
    return State(x, [r1, r2], box, v=v, mass=[m1, m2])


@pytest.fixture
def make_sim():
    def make(state, pair, dt, **kw):
        return Simulation(state, ContactLaw.from_lammps(pair), dt, **kw)
    return make
