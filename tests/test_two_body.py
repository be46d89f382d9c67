"""Two-disk collisions against the analytic damped-oscillator and Hertz results."""

import math

import numpy as np
import pytest
from conftest import two_disks
from scipy.integrate import solve_ivp
from scipy.special import gamma as Gamma

from granslip.engine import ContactLaw, Simulation


def collide(law: ContactLaw, dt: float, v_rel=1.0, m1=1.0, m2=1.0):
    """Run a head-on collision; return (contact duration, restitution) measured from the
    steps in contact, with the start and end interpolated linearly within a step."""
    st = two_disks(v_rel=v_rel, m1=m1, m2=m2)
    sim = Simulation(st, law, dt, skin=0.2)
    rsum = st.radius.sum()

    def overlap():
        return rsum - (st.x[1, 0] - st.x[0, 0])

    prev = overlap()
    t_in = t_out = None
    for _ in range(10_000_000):
        sim.run(1)
        ov = overlap()
        if t_in is None and ov > 0:
            t_in = st.time - dt * ov / (ov - prev)
        elif t_in is not None and ov <= 0:
            t_out = st.time - dt * ov / (ov - prev)
            break
        prev = ov
    v_after = st.v[1, 0] - st.v[0, 0]
    return t_out - t_in, v_after / v_rel


def test_hooke_contact_time_and_restitution():
    kn, gn = 2.0e5, 300.0
    law = ContactLaw("hooke", kn=kn, gamman=gn, xmu=0.0, kt=0.0)
    meff = 0.5
    w0 = math.sqrt(kn / meff)
    wd = math.sqrt(w0**2 - gn**2 / 4)
    tc = math.pi / wd
    e = math.exp(-gn * tc / 2)
    t_meas, e_meas = collide(law, dt=tc / 4000)
    assert abs(t_meas - tc) / tc < 1e-3
    assert abs(e_meas - e) / e < 1e-3
    # and the restitution really depends on the damping (the test can fail)
    assert e < 0.9


def hertz_reference(kn, gn, reff, meff, v0):
    """Integrate meff d'' = -sqrt(reff d) (kn d + meff gn d') to high precision."""
    def rhs(t, y):
        d, dv = y
        return [dv, -math.sqrt(reff * max(d, 0.0)) * (kn * d / meff + gn * dv)]

    def out(t, y):
        return y[0] if t > 1e-12 else 1.0
    out.terminal = True
    out.direction = -1
    sol = solve_ivp(rhs, (0, 10), [0.0, v0], events=out, rtol=1e-12, atol=1e-15,
                    method="DOP853", max_step=1e-4)
    return sol.t_events[0][0], -sol.y_events[0][0][1] / v0


def test_hertz_undamped_contact_time_is_hertz_theory():
    kn = 2.0e5
    law = ContactLaw("hertz", kn=kn, gamman=0.0, xmu=0.0, kt=0.0)
    reff, meff, v0 = 0.5 * 0.7 / 1.2, 0.5, 1.0
    k = kn * math.sqrt(reff)
    dmax = (5 * meff * v0**2 / (4 * k)) ** 0.4
    tc = 2 * dmax / v0 * math.sqrt(math.pi) * Gamma(1.4) / Gamma(0.9)  # 2.9432 dmax / v0
    t_meas, e_meas = collide(law, dt=tc / 4000, v_rel=v0)
    assert abs(t_meas - tc) / tc < 1e-3
    assert abs(e_meas - 1.0) < 1e-3


@pytest.mark.parametrize("v0", [0.3, 3.0])
def test_hertz_damped_against_ode(v0):
    kn, gn = 2.0e5, 200.0
    law = ContactLaw("hertz", kn=kn, gamman=gn, xmu=0.0, kt=0.0)
    reff, meff = 0.5 * 0.7 / 1.2, 0.5
    tc, e = hertz_reference(kn, gn, reff, meff, v0)
    t_meas, e_meas = collide(law, dt=tc / 4000, v_rel=v0)
    assert abs(t_meas - tc) / tc < 1e-3
    assert abs(e_meas - e) / e < 1e-3
    assert e < 0.95  # damping is active


def test_unequal_masses_use_effective_mass():
    kn = 1.0e4
    law = ContactLaw("hooke", kn=kn, gamman=0.0, xmu=0.0, kt=0.0)
    m1, m2 = 1.0, 3.0
    tc = math.pi * math.sqrt(m1 * m2 / (m1 + m2) / kn)
    t_meas, e_meas = collide(law, dt=tc / 4000, m1=m1, m2=m2)
    assert abs(t_meas - tc) / tc < 1e-3
    assert np.isclose(e_meas, 1.0, atol=1e-3)
