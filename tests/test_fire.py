"""Fast relaxation: FIRE reaches the same kind of static state as damped dynamics, faster;
the adaptive timestep is stable up to its configured limit; the quick convergence test
reads the same residuals as the full check."""

import subprocess
import sys

import numpy as np
import pytest

from granslip.engine import ContactLaw, Simulation, measure
from granslip.engine.damping import Damping
from granslip.engine.fire import Fire
from granslip.protocol.packing import periodic_packing

LAW = ContactLaw.from_lammps("gran/hertz/history 1e4 NULL 50 NULL 0.3 1")


def residual(sim):
    con = measure.contacts(sim)
    _, ft = sim.contact_forces()
    return measure.residuals(sim.state, ft, con)


@pytest.mark.slow
def test_fire_relaxes_a_compressed_packing_faster_than_damped_md():
    base = periodic_packing(300, 0.86, seed=7, max_overlap=0.05)
    steps = {}
    for method in ("damped", "fire"):
        st = base.copy()
        sim = Simulation(st, LAW, 2e-3, viscous=0.5)
        fire = Fire(sim) if method == "fire" else None
        n = 0
        while n < 200_000:
            (fire.run if fire else sim.run)(200)
            n += 200
            fres, tres = residual(sim)
            if fres < 1e-4 and tres < 1e-4:
                break
        steps[method] = n
        assert fres < 1e-4 and tres < 1e-4
        # a static frictional packing: every contact inside the Coulomb cone
        con = measure.contacts(sim)
        assert np.all(con.ft_norm <= con.mu_fn * (1 + 1e-9))
    assert steps["fire"] * 5 <= steps["damped"]


def test_fire_first_call_in_a_fresh_process(tmp_path):
    """FIRE as the very first kernel of a process, on a resumed checkpoint (a sweep rerun in
    the main process once crashed here)."""
    st = periodic_packing(100, 0.8, seed=1)
    Simulation(st, LAW, 1e-4).setup()
    np.savez(tmp_path / "state.npz", **st.to_arrays())
    code = ("import numpy as np;"
            "from granslip.engine import ContactLaw, Simulation, State;"
            "from granslip.engine.fire import Fire;"
            f"st = State.from_arrays(np.load({str(tmp_path / 'state.npz')!r}));"
            "sim = Simulation(st, ContactLaw(kn=1e4), 1e-4); sim.resume();"
            "Fire(sim).run(50); print('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0 and "ok" in out.stdout, out.stderr[-2000:]


def test_critical_damping_schedule_follows_the_stiffness():
    from conftest import tiny

    from granslip.protocol.packing import Walls
    from granslip.protocol.relaxation import make_relaxer

    walls = Walls(20.0, 0.0, 30.0, 0.5, False)
    out = {}
    for model in ("hooke", "hertz"):
        cfg = tiny(contact={"model": model},
                   relax={"viscous_schedule": "critical", "critical_fraction": 0.5})
        for phi in (0.86, 0.90):
            st = periodic_packing(200, phi, seed=2, max_overlap=0.2)
            sim = Simulation(st, cfg.contact.law(), cfg.dt)
            sim.setup()
            r = make_relaxer(sim, cfg)
            r.start(walls)
            out[model, phi] = sim.viscous
    # Hooke: 0.5 * 2 m pi sqrt(kn / m) / H whatever the compression
    expected = 0.5 * 2 * np.pi * np.sqrt(1e4) / 30.0
    assert out["hooke", 0.86] == out["hooke", 0.90] == pytest.approx(expected)
    # Hertz: stiffer, so more damping, when more compressed
    assert out["hertz", 0.90] > out["hertz", 0.86]


def test_adaptive_timestep_depends_on_the_state_only():
    """Regression: the adaptive step once ratcheted up from the previous relaxation's value
    (hidden state: a resumed run then differed)."""
    from granslip.engine.fire import adaptive_timestep

    st = periodic_packing(200, 0.88, seed=3, max_overlap=0.2)
    sim = Simulation(st, LAW, 1e-4)
    sim.setup()
    dense = adaptive_timestep(sim, 0.1, 1e-4)
    sim.dt = 10.0  # whatever the simulation ran with last
    assert adaptive_timestep(sim, 0.1, 1e-4) == dense
    loose = periodic_packing(200, 0.6, seed=3)
    sim2 = Simulation(loose, LAW, 1e-4)
    sim2.setup()
    # softer (smaller overlaps) -> longer step, bounded by the 1e-3 overlap floor
    assert dense < adaptive_timestep(sim2, 0.1, 1e-4) < 1.0


@pytest.mark.parametrize("damping", [
    Damping(viscous=0.8), Damping(viscous=0.8, viscous_rotation=0.3),
    Damping(cundall_linear=0.7, cundall_angular=0.6),
    Damping(viscous=0.2, viscous_rotation=0.1, cundall_linear=0.3, cundall_angular=0.3)])
def test_quick_test_reads_the_residuals_of_a_full_check(damping):
    """`step_residuals` recovers the net contact force and torque from what a damped timestep
    left (every post-force damping term undone at the half-step velocities). Without contact
    damping the read-only evaluation sees the same contact forces, so both must agree to
    round-off."""
    law = ContactLaw.from_lammps("gran/hertz/history 1e4 NULL 0 NULL 0.3 1")
    st = periodic_packing(200, 0.87, seed=5, max_overlap=0.05)
    rng = np.random.default_rng(1)
    st.v[:] = rng.normal(0, 0.05, st.v.shape)
    st.omega[:] = rng.normal(0, 0.05, st.n)
    sim = Simulation(st, law, 2e-3, damping=damping)
    sim.run(100)
    ke_q, fmax_q, tmax_q = measure.step_residuals(st.v, st.omega, st.force_torque, st.mass,
                                                  st.moment, st.wall, damping.array(), sim.dt)
    con, contact_ft = measure.contacts_and_forces(sim)
    fres, tres = measure.residuals(st, contact_ft, con)
    fmean = np.mean(np.linalg.norm(con.force, axis=1))
    rmean = np.mean(st.radius)
    assert ke_q == pytest.approx(measure.kinetic_energy(st)[0], rel=1e-12)
    assert fmax_q == pytest.approx(fres * fmean, rel=1e-9)
    assert tmax_q == pytest.approx(tres * fmean * rmean, rel=1e-9)
    # without undoing the damping the agreement would fail (so the test can see it)
    naive_f = np.max(np.hypot(st.force_torque[:, 0], st.force_torque[:, 1]))
    naive_t = np.max(np.abs(st.force_torque[:, 2]))
    assert abs(naive_f - fmax_q) > 1e-4 * fmax_q
    if damping.viscous_rotation or damping.cundall_angular:
        assert abs(naive_t - tmax_q) > 1e-4 * tmax_q


HOOKE = ContactLaw.from_lammps("gran/hooke/history 1e4 NULL 50 NULL 0.3 1")


@pytest.mark.parametrize("law, fraction, stable", [(LAW, 0.3, True), (LAW, 0.6, False),
                                                   (HOOKE, 0.3, True)])
def test_adaptive_timestep_is_stable_up_to_its_limit(law, fraction, stable):
    """0.3 is the largest `relax.dt_fraction` the config allows; a compressed packing stays
    stable there (its kinetic energy decays under damping), while 0.6 is beyond the Verlet
    limit of the stiffest Hertz modes. The strongly damped Hooke contacts (gamman = 50) need
    the damping-time bound: 0.3 of their contact time alone is unstable."""
    from granslip.engine.fire import adaptive_timestep

    st = periodic_packing(300, 0.86, seed=7, max_overlap=0.05)
    rng = np.random.default_rng(2)
    st.v[:] = rng.normal(0, 1e-3, st.v.shape)
    sim = Simulation(st, law, 1e-4, viscous=0.5)
    sim.setup()
    sim.dt = adaptive_timestep(sim, fraction, 1e-4)
    ke0 = measure.kinetic_energy(st)[0]
    with np.errstate(all="ignore"):
        try:
            sim.run(3000)
            ke = measure.kinetic_energy(st)[0]
        except Exception:  # a blown-up run fails in the neighbor build
            ke = np.inf
    assert (np.isfinite(ke) and ke < ke0) == stable
