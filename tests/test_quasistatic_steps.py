"""Decompression steps that stay quasistatic: the overlap and pressure modes hold their
fraction down to unjamming, and step-following tolerances relax a tiny step for real."""

import os

import numpy as np
import pytest
from conftest import compressed_walled_packing, tiny

from granslip.engine import Simulation
from granslip.io.rundir import read_table
from granslip.protocol import experiment
from granslip.protocol.steppers import RelaxStepper

ETA = 0.05


def decompression(tmp_path, mode):
    cfg = tiny(system={"n": 200}, protocol={"decompress_step": mode, "step_fraction": ETA})
    experiment.run(cfg, tmp_path / mode, stream=open(os.devnull, "w"))
    t = read_table(tmp_path / mode / "steps.csv")
    dec = (t["direction"] == "decompress") & (t["cycle"] == 1)
    p_turn = t["pressure"][(t["direction"] == "compress") & (t["cycle"] == 1)][-1]
    return t, dec, p_turn


@pytest.mark.parametrize("mode", ["overlap", "pressure"])
def test_each_step_holds_its_fraction_down_to_unjamming(tmp_path, mode):
    t, dec, p_turn = decompression(tmp_path, mode)
    if mode == "overlap":
        change = t["overlap_change"][dec]
    else:
        p = np.concatenate([[p_turn], t["pressure"][dec]])
        change = (p[:-1] - p[1:]) / p[:-1]
    ratio = change / ETA
    jump = t["jump"][dec] == 1
    # the leg goes all the way, in about ln(P_max / P_end) / (alpha eta) steps
    assert t["pressure"][dec][-1] < 1e-3 * p_turn or t["z"][dec][-1] < 2.0
    assert dec.sum() > 60
    # every step within +-30 % of eta, but the rare avalanche that overshoots (a jump, which
    # the table marks) and which no step size could split
    assert np.all(np.abs(ratio[~jump] - 1.0) < 0.3), np.round(ratio, 2)
    assert jump.sum() <= 0.03 * dec.sum()
    assert np.all(ratio[jump] > 1.3)
    assert abs(np.median(ratio) - 1.0) < 0.06
    # steps shrink towards unjamming, where the same relative change needs less strain
    steps = np.abs(t["strain_step"][dec])
    assert steps[-10:].mean() < 0.3 * steps[:10].mean()


def test_uniform_pressure_steps_hold_their_drop_down_to_unjamming(tmp_path):
    """'pressure_drop': every step takes the same Delta P = eta P_turn off, within +-30 %,
    from the turnaround to the last step before unjamming (which may take less: what is
    left), but the rare jump the table marks."""
    cfg = tiny(system={"n": 200}, protocol={"decompress_step": "pressure_drop",
                                            "step_fraction": 0.02})
    experiment.run(cfg, tmp_path / "drop", stream=open(os.devnull, "w"))
    t = read_table(tmp_path / "drop" / "steps.csv")
    dec = (t["direction"] == "decompress") & (t["cycle"] == 1)
    p_turn = t["pressure"][(t["direction"] == "compress") & (t["cycle"] == 1)][-1]
    p = np.concatenate([[p_turn], t["pressure"][dec]])
    ratio = (p[:-1] - p[1:]) / (0.02 * p_turn)
    assert t["pressure"][dec][-1] < 1e-3 * p_turn or t["z"][dec][-1] < 2.0
    assert 35 <= dec.sum() <= 80  # about 1/eta steps
    body, jump = ratio[:-1], t["jump"][dec][:-1] == 1
    assert np.all(np.abs(body[~jump] - 1.0) < 0.3), np.round(ratio, 2)
    assert jump.sum() <= 0.05 * dec.sum()
    assert abs(np.median(ratio) - 1.0) < 0.06


def test_uniform_steps_do_not_hold_a_fraction(tmp_path):
    """The paper's uniform strain steps: the relative overlap change of a step grows more
    than tenfold towards unjamming (what the overlap mode is there to prevent), and it grows
    all the way: the mean over each quarter of the leg exceeds the previous quarter's (single
    steps fluctuate with the packing's rearrangements)."""
    t, dec, _ = decompression(tmp_path, "strain")
    change = t["overlap_change"][dec]
    assert change[-1] > 10 * change[0]
    quarters = [q.mean() for q in np.array_split(change, 4)]
    assert np.all(np.diff(quarters) > 0)


@pytest.fixture(scope="module")
def static_packing():
    sim, walls = compressed_walled_packing(tiny(), 0.3)
    return sim.state.copy(), walls.to_array()


@pytest.mark.parametrize("tolerance", ["fixed", "step"])
def test_a_tiny_step_is_relaxed_below_its_own_perturbation(static_packing, tolerance):
    """A strain step of 1e-7 perturbs the forces by far less than force_tol: with fixed
    tolerances its relaxation ends at the first check, unrelaxed; with tolerances that follow
    the step the residual falls well below the perturbation."""
    from granslip.protocol.packing import Walls

    cfg = tiny(relax={"tolerance": tolerance, "check_every": 25})
    st = static_packing[0].copy()
    walls = Walls.from_array(static_packing[1])
    sim = Simulation(st, cfg.contact.law(), cfg.dt, viscous=0.5)
    sim.resume()
    out = RelaxStepper(sim, walls, cfg).advance(-1e-7, None)
    assert out.perturbation < cfg.relax.force_tol  # the step is below the fixed tolerance
    assert out.relax.converged
    residual = out.relax.force_residual
    if tolerance == "fixed":
        assert out.timesteps <= cfg.relax.check_every
        assert residual > 0.3 * out.perturbation  # accepted about as perturbed as it was
    else:
        assert out.force_tol == pytest.approx(0.1 * out.perturbation)
        assert residual < 0.1 * out.perturbation
        assert out.timesteps > 4 * cfg.relax.check_every
