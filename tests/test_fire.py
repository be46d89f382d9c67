"""FIRE relaxation reaches the same kind of static state as damped dynamics, faster."""

import subprocess
import sys

import numpy as np
import pytest

from granslip.engine import ContactLaw, Simulation, measure
from granslip.engine.fire import Fire
from granslip.protocol.packing import periodic_packing

LAW = ContactLaw.from_lammps("gran/hertz/history 1e4 NULL 50 NULL 0.3 1")


def residual(sim):
    con = measure.contacts(sim)
    _, ft = sim.contact_forces()
    return measure.residuals(sim.state, ft, con)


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
    from granslip.protocol.quasistatic import Relaxer

    walls = Walls(20.0, 0.0, 30.0, 0.5, False)
    out = {}
    for model in ("hooke", "hertz"):
        cfg = tiny(contact={"model": model},
                   relax={"viscous_schedule": "critical", "critical_fraction": 0.5})
        for phi in (0.86, 0.90):
            st = periodic_packing(200, phi, seed=2, max_overlap=0.2)
            sim = Simulation(st, cfg.contact.law(), cfg.dt)
            sim.setup()
            r = Relaxer(sim, cfg)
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
