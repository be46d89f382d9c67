"""mu = 0 as a first-class case: the rattler rule follows the friction, a frictionless packing
compressed and decompressed with 3-contact rattlers relaxes every step to equilibrium down to
unjamming, and a compression that would turn around unrelaxed is an error, not a result."""

import io

import numpy as np
import pytest
from conftest import tiny

from granslip import config
from granslip.io.rundir import read_table
from granslip.protocol import experiment
from granslip.protocol.relaxation import Unjamming


def test_the_rattler_rule_follows_the_friction():
    """d + 1 = 3 contacts hold a frictionless disk, 2 a frictional one; a rule set by hand is
    kept; configs that differ only by 'auto' against its value run the same physics."""
    quick = config.preset("quick")
    assert quick.slips.rattler_contacts == "auto" and quick.rattler_contacts == 2
    frictionless = quick.with_changes({"contact.xmu": 0.0})
    assert frictionless.rattler_contacts == 3
    assert quick.with_changes({"slips.rattler_contacts": 4}).rattler_contacts == 4
    explicit = quick.with_changes({"slips.rattler_contacts": 2})
    assert explicit != quick and explicit.canonical() == quick.canonical()
    assert frictionless.canonical() != frictionless.with_changes(
        {"slips.rattler_contacts": 2}).canonical()


def test_a_settling_packing_is_not_unjammed():
    """The non-rattler Z stops a relaxation only while P is below the settling pressure; P
    below the floor always does."""
    test = Unjamming.of_leg(config.preset("quick").protocol, 2.0)
    assert (test.p_floor, test.z_floor, test.p_settling) == (2e-3, 2.0, 0.04)
    assert test.unjammed(1e-3, 4.0)  # P below the floor
    assert test.unjammed(0.01, 0.0)  # no network and hardly any load
    assert not test.unjammed(0.5, 0.0)  # a jammed packing in motion: rattlers stripped it
    assert not test.unjammed(0.01, 3.9)


def frictionless(model: str, side_walls: str):
    """120 disks at mu = 0, one cycle, relative decompression steps of 2 %."""
    return tiny(seeds=[4], contact={"model": model, "xmu": 0.0},
                system={"n": 120, "side_walls": side_walls},
                protocol={"cycles": 1, "discard_cycles": 0, "decompress_step": "overlap",
                          "step_fraction": 0.02, "compress_strain_step": 1e-3,
                          "loose_strain_step": 1e-3, "max_steps_per_leg": 3000},
                relax={"max_steps": 200000})


@pytest.mark.slow
@pytest.mark.parametrize("model, side_walls", [("hooke", "periodic"), ("hertz", "particles")])
def test_a_frictionless_packing_relaxes_down_to_unjamming(tmp_path, model, side_walls):
    cfg = frictionless(model, side_walls)
    assert cfg.rattler_contacts == 3
    experiment.run(cfg, tmp_path / "run", stream=io.StringIO())
    rows = read_table(tmp_path / "run" / "steps.csv")
    down = rows["direction"] == "decompress"
    up = ~down
    # the compression past its loose phase (from its first static state): every step that
    # carries the settling pressure relaxed (none was cut as unjammed by the rattler removal
    # of a moving state), the turnaround among them
    pc = cfg.protocol
    loaded = up & (rows["pressure"] >= pc.settling_pressure * pc.p_max)
    loaded[:np.flatnonzero(up & (rows["converged"] == 1))[0]] = False
    assert np.count_nonzero(loaded) >= 3 and np.all(rows["converged"][loaded] == 1)
    assert rows["leg_end"][np.flatnonzero(up)[-1]] == "p_max"
    # near isostatic at the turnaround: the non-rattlers' Z is 2d = 4 less the walls' share
    # (a contact with a wall counts once: Z = 2d - N_wall / N at isostaticity), far from a
    # frictional packing's 3
    turn = np.flatnonzero(up)[-1]
    assert 3.8 <= rows["z"][turn] < 4.5
    # the decompression: static at every step but the one that unjams, many steps long
    legs = np.flatnonzero(down)
    assert len(legs) > 20
    assert np.all(rows["converged"][legs[:-1]] == 1)
    assert rows["leg_end"][legs[-1]] in ("unjammed", "p_floor", "z_floor")
    assert rows["pressure"][legs[-2]] >= cfg.protocol.p_floor * rows["pressure"][turn]


def test_a_turnaround_that_is_not_static_is_an_error(tmp_path):
    """A relaxation budget too small to settle the compression: the run stops at the
    turnaround with the reason and the fix, and the steps it took stay on disk."""
    cfg = tiny(relax={"max_steps": 400, "check_every": 200},
               protocol={"max_steps_per_leg": 400})
    with pytest.raises(experiment.ProtocolError) as err:
        experiment.run(cfg, tmp_path / "run", stream=io.StringIO())
    msg = str(err.value)
    assert "reached its turnaround" in msg and "not static" in msg
    assert "relax.max_steps" in msg
    rows = read_table(tmp_path / "run" / "seeds" / "seed_3" / "steps.csv")
    assert rows["leg_end"][-1] == "p_max" and rows["converged"][-1] == 0
    assert np.all(rows["direction"] == "compress")
