"""The tangent stiffness is the force kernel, linearized: its columns match central finite
differences of the kernel's own forces, for sticking and sliding contacts, Hooke and Hertz."""

import numpy as np
import pytest

from granslip.engine import Box, ContactLaw, Simulation, State, measure
from granslip.engine.tangent import assemble, contact_rates
from granslip.protocol.packing import periodic_packing


def generalized_forces(sim):
    """(fx, fy, torque) per particle of the contact forces, read-only."""
    return sim.contact_forces()[1].copy()


def finite_difference(sim, particle, component, eps):
    """Central difference of every particle's contact force/torque by one coordinate of
    one particle (x, y or the spin angle), moved as the kernel integrates motion."""
    out = []
    for sign in (1.0, -1.0):
        st = sim.state.copy()
        s2 = Simulation(st, sim.law, sim.dt, skin=sim.skin)
        s2.resume()
        du = np.zeros((st.n, 2))
        dth = np.zeros(st.n)
        if component < 2:
            du[particle, component] = sign * eps
        else:
            dth[particle] = sign * eps
        s2.displace(du, dth)
        out.append(generalized_forces(s2))
    return (out[0] - out[1]) / (2 * eps)


@pytest.mark.parametrize("model", ["hooke", "hertz"])
def test_sticking_jacobian_matches_the_kernel(model):
    law = ContactLaw(model, kn=1e4, gamman=0.0, xmu=1e6)  # nothing can slide
    st = periodic_packing(60, 0.87, seed=4, max_overlap=0.08)
    rng = np.random.default_rng(3)
    st.pairs.shear[:] = 0.0
    sim = Simulation(st, law, 1e-4, skin=0.3)
    sim.setup()
    # load the springs with a random motion so that F_t != 0 everywhere
    sim.displace(rng.normal(0, 2e-3, (st.n, 2)), rng.normal(0, 4e-3, st.n))
    con = measure.contacts(sim)
    c = contact_rates(sim, con)
    assert np.abs(c.ft).max() > 1e-3 * np.abs(c.fn).max()
    sys = assemble(c, np.zeros(len(con), bool), np.zeros(len(con)), law.xmu,
                   np.ones(st.n, bool), np.zeros((st.n, 2)))
    jac = sys.jff.toarray()
    scale = np.abs(jac).max()
    for particle in rng.choice(st.n, 6, replace=False):
        for comp in range(3):
            fd = finite_difference(sim, particle, comp, 1e-7).ravel()
            col = jac[:, 3 * particle + comp]
            assert np.abs(fd - col).max() < 1e-5 * scale, (particle, comp)


@pytest.mark.parametrize("model", ["hooke", "hertz"])
def test_sliding_jacobian_matches_the_kernel(model):
    """A free disk sliding on a fixed one: the tangential force follows mu F_n, in the
    direction the disk slides."""
    law = ContactLaw(model, kn=1e4, kt=3e3, gamman=0.0, gammat=0.0, xmu=0.3)
    x = np.array([[0.0, 0.0], [0.0, 0.99]])
    st = State(x, 0.5, Box([-5, -5], [5, 5], (False, False)), wall=[0, -1])
    sim = Simulation(st, law, 1e-4, skin=0.5)
    sim.setup()
    sim.displace(np.array([[0.0, 0.0], [0.01, 0.0]]))  # dragged beyond the elastic range
    con = measure.contacts(sim)
    assert con.truncated[0]
    c = contact_rates(sim, con)
    sigma = np.sign(c.ft)
    sys = assemble(c, np.ones(1, bool), sigma, law.xmu, st.wall < 0, np.zeros((2, 2)))
    jac = sys.jff.toarray()
    moving = int(np.flatnonzero(st.wall < 0)[0])
    # push on along the sliding direction (so it keeps sliding) and press normally: a
    # relative motion du_i - du_j along -sigma t loads the spring further
    slide = sigma[0] * c.t[0] * (1.0 if con.j[0] == moving else -1.0)
    for direction in (slide, slide + 0.5 * (c.n[0] if con.j[0] == moving else -c.n[0])):
        fd_plus = []
        for sign in (1.0, 0.0):
            s2 = Simulation(st.copy(), law, 1e-4, skin=0.5)
            s2.resume()
            du = np.zeros((2, 2))
            du[moving] = sign * 1e-7 * direction
            s2.displace(du)
            fd_plus.append(generalized_forces(s2)[moving])
        fd = (fd_plus[0] - fd_plus[1]) / 1e-7
        lin = jac[:, 0:2] @ direction
        assert np.abs(fd - lin).max() < 1e-4 * np.abs(jac).max(), (fd, lin)
