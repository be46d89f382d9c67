"""A contact law added in one file (tests/toy_law.py) runs through the whole engine: its
tangential factor p_t = 2 must act exactly as Hooke's law with kt and gammat doubled (the
factor 2 scales without rounding, so the two runs agree to the bit), in the force kernel,
the Coulomb cap, the history, the energy bookkeeping and the Python-side physics."""

import numpy as np
import pytest
import toy_law

from granslip.config import Config
from granslip.engine import Box, ContactLaw, Simulation, State, measure
from granslip.engine.tangent import contact_rates
from granslip.engine.timestep import contact_time, damping_time

PARAMS = dict(kn=1.0e4, kt=2.0e3, gamman=20.0, gammat=8.0, xmu=0.3)


def sliding_gas(law):
    """40 disks in a periodic box, dense enough to collide and slide, with random
    velocities and spins, damped by their contacts only."""
    rng = np.random.default_rng(3)
    side = 9.0
    g = np.linspace(0.6, side - 0.6, 7)
    x = np.array([(a, b) for a in g for b in g])[:40] + rng.uniform(-0.05, 0.05, (40, 2))
    radius = np.where(np.arange(40) % 2, 0.5, 0.7)
    st = State(x, radius, Box([0, 0], [side, side], (True, True)),
               v=rng.normal(0.0, 2.0, (40, 2)), omega=rng.normal(0.0, 2.0, 40))
    return st, Simulation(st, law, dt=2e-4, skin=0.4)


@pytest.mark.slow
def test_toy_law_is_hooke_with_a_doubled_tangential_spring():
    toy = ContactLaw(toy_law.TOY.name, **PARAMS)
    hooke = ContactLaw("hooke", **{**PARAMS, "kt": 2 * PARAMS["kt"],
                                   "gammat": 2 * PARAMS["gammat"]})
    runs = []
    for law in (toy, hooke):
        st, sim = sliding_gas(law)
        sim.run(3000)
        runs.append((st, sim))
    (a, sa), (b, sb) = runs
    assert a.pairs.slip.sum() > 0 and (a.pairs.onsets > 0).sum() > 5  # it slid
    for name in ("x", "v", "omega", "energy"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for name in ("shear", "slip", "work", "flags", "onsets"):
        assert np.array_equal(getattr(a.pairs, name), getattr(b.pairs, name)), name
    assert measure.elastic_energies(sa) == measure.elastic_energies(sb)
    # the Python side of the law: the event stepper's rates and the timescales
    ca, cb = measure.contacts(sa), measure.contacts(sb)
    assert len(ca) > 0
    ra, rb = contact_rates(sa, ca), contact_rates(sb, cb)
    assert np.array_equal(ra.kt, rb.kt) and np.array_equal(ra.dfn, rb.dfn)
    assert contact_time(toy, 0.01) == contact_time(hooke, 0.01)
    assert damping_time(toy, 0.01) == damping_time(hooke, 0.01)


def test_toy_law_is_known_to_the_config_and_not_to_lammps():
    cfg = Config.model_validate({"contact": {"model": "toy-linear"}})
    assert cfg.contact.law().contact_model is toy_law.TOY
    with pytest.raises(ValueError, match="no LAMMPS pair style"):
        cfg.contact.law().to_lammps()
    with pytest.raises(ValueError, match="not a contact law.*'toy-linear'"):
        Config.model_validate({"contact": {"model": "hertzian"}})


def test_a_process_without_the_toy_law_reads_the_kernels_cache():
    """The compiled kernels' disk cache now holds entries for the toy law's type; a process
    that never imports the toy law must still load the cache (and run)."""
    import subprocess
    import sys

    sliding_gas(ContactLaw(toy_law.TOY.name, **PARAMS))[1].run(10)  # the toy's entries
    code = ("import numpy as np; from granslip.engine import Box, ContactLaw, Simulation, "
            "State; st = State(np.array([[1.0, 1.0], [1.9, 1.0]]), 0.5, "
            "Box([0, 0], [4, 4], (True, True)), v=np.array([[1.0, 0.0], [0.0, 0.0]])); "
            "sim = Simulation(st, ContactLaw('hooke', kn=1e4), 1e-4); sim.run(20); "
            "print(sim.state.x[0, 0] > 1.0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd="/")
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "True"
