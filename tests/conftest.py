import os

import numpy as np
import pytest

from granslip import config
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


TINY = {
    "seeds": [3],
    "system": {"n": 120},
    "protocol": {"p_max": 1.0, "compress_strain_step": 1e-3, "decompress_strain_step": 4e-4,
                 "cycles": 2, "discard_cycles": 1},
    "relax": {"max_steps": 60000, "check_every": 200},
    "output": {"snapshot_every": 5, "checkpoint_seconds": 0.0, "report": False},
}


def tiny(**over):
    """A 120-disk config whose two cycles run in seconds."""
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in TINY.items()}
    for k, v in over.items():
        if isinstance(v, dict):
            data.setdefault(k, {}).update(v)
        else:
            data[k] = v
    return config.from_dict(data)


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """A real run of the tiny config (shared by the protocol and analysis tests)."""
    from granslip.protocol import experiment

    out = tmp_path_factory.mktemp("tiny") / "run"
    with open(os.devnull, "w") as devnull:
        experiment.run(tiny(), out, stream=devnull)
    return out


@pytest.fixture(scope="session")
def tiny_ensemble(tmp_path_factory):
    """Three seeds of the tiny config: an ensemble of legs for the analysis."""
    from granslip.protocol import experiment

    out = tmp_path_factory.mktemp("tiny3") / "run"
    with open(os.devnull, "w") as devnull:
        experiment.run(tiny(seeds=[3, 4, 5]), out, stream=devnull)
    return out


def compressed_walled_packing(cfg, p_min, n=120, seed=5, stepper_cfg=None):
    """A walled packing compressed in 2e-3 steps until a relaxation converges above
    ``p_min``: (simulation, walls). ``stepper_cfg`` is the config of the compression steps
    (default ``cfg``)."""
    from granslip.engine import Simulation, measure
    from granslip.protocol.packing import walled_packing
    from granslip.protocol.steppers import RelaxStepper

    st, walls = walled_packing(n, seed=seed, phi_init=0.78)
    sim = Simulation(st, cfg.contact.law(), cfg.dt, damping=cfg.relax.damping())
    stepper = RelaxStepper(sim, walls, stepper_cfg or cfg)
    for _ in range(200):
        res = stepper.advance(2e-3, None).relax
        p = measure.pressure(measure.stress_tensor(measure.contacts(sim), walls.area))
        if res.converged and p > p_min:
            return sim, walls
    raise AssertionError(f"no static packing above P = {p_min}")
