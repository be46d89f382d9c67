"""Relaxations that settle, and say why when they do not: the deck of a LAMMPS user with
undamped contacts (gamman = 0, dampflag = 0) and only fix viscous, at small N."""

import os

import numpy as np
import pytest

from granslip import config
from granslip.io.rundir import read_table
from granslip.protocol import experiment


def undamped_contacts(viscous_rotation, max_steps):
    return config.from_dict({
        "seeds": [2], "system": {"n": 120, "side_walls": "periodic"},
        "contact": {"kn": 2e5, "gamman": 0.0, "dampflag": 0}, "integration": {"dt": 7e-4},
        "relax": {"viscous": 3.0, "viscous_rotation": viscous_rotation,
                  "max_steps": max_steps},
        "protocol": {"p_max": 10.0, "cycles": 2, "discard_cycles": 1},
        "output": {"report": False, "snapshot_every": 0}})


def run(cfg, out):
    experiment.run(cfg, out, stream=open(os.devnull, "w"), workers=1)
    return read_table(out / "steps.csv")


@pytest.mark.slow
def test_spin_left_undamped_is_named_as_the_cause(tmp_path):
    t = run(undamped_contacts(0.0, 20_000), tmp_path / "undamped")
    miss = t["miss_cause"] != ""
    assert miss.sum() >= 5
    spin = t["miss_cause"] == "spin"
    assert spin.any()
    # the diagnosis is what the table shows: rotational KE well above translational
    assert np.all(t["ke_rot"][spin] > 10 * t["ke"][spin])
    log = (tmp_path / "undamped" / "log.txt").read_text()
    assert "rotational KE" in log and "set relax.viscous_rotation" in log
    assert "largest residual on particle" in log and "contacts sliding" in log


def test_rotational_damping_settles_every_relaxation(tmp_path):
    t = run(undamped_contacts(0.5, 100_000), tmp_path / "damped")
    assert np.count_nonzero(t["miss_cause"] != "") == 0
    assert np.median(t["relax_steps"]) < 1000
    comp = t["direction"] == "compress"
    for cycle in (0, 1):
        p_turn = t["pressure"][comp & (t["cycle"] == cycle)][-1]
        assert 10.0 <= p_turn <= 10.5


@pytest.mark.parametrize("key, value", [("viscous_rotation", -1.0), ("cundall_linear", 1.0)])
def test_damping_keys_are_validated(key, value):
    with pytest.raises(config.ConfigError, match=f"relax.{key}"):
        config.from_dict({"relax": {key: value}})
