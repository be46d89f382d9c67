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


@pytest.mark.slow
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


@pytest.mark.slow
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


@pytest.mark.slow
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


class RecordingStepper(RelaxStepper):
    """A relax stepper that keeps the tolerances each attempt was given and settled to."""

    def __init__(self, *args):
        super().__init__(*args)
        self.attempts = []

    def advance(self, strain, unjamming, max_time=None, tolerances=None):
        out = super().advance(strain, unjamming, max_time, tolerances)
        self.attempts.append((strain, tolerances, out))
        return out


@pytest.mark.parametrize("hold", [True, False])
def test_a_refinement_is_settled_as_deep_as_the_step_it_refines(static_packing, hold):
    """The jump test asks whether a step's change shrinks with its strain. Redone at half
    the strain and relaxed to its own (half as large) tolerance, a refinement would also
    free what the steps before it left unrelaxed, a change that does not shrink: with
    ``hold_tolerances`` each attempt settles to the first attempt's tolerances."""
    from granslip.protocol.packing import Walls
    from granslip.protocol.quasistatic_step import QuasistaticStep

    cfg = tiny(relax={"tolerance": "step", "check_every": 25})
    sim = Simulation(static_packing[0].copy(), cfg.contact.law(), cfg.dt, viscous=0.5)
    sim.resume()
    walls = Walls.from_array(static_packing[1])
    stepper = RecordingStepper(sim, walls, cfg)
    taken = QuasistaticStep(sim, walls, cfg, stepper).take(
        -2e-6, None, accept=lambda m: False, refinements=2, hold_tolerances=hold)
    assert taken.measurements["jump"] == 1 and taken.measurements["refinements"] == 2
    (s0, given0, first), *redone = stepper.attempts
    assert given0 is None and [s for s, _, _ in redone] == [0.5 * s0, 0.25 * s0]
    own = [out.perturbation * cfg.relax.step_tolerance for _, _, out in stepper.attempts]
    assert first.force_tol == pytest.approx(own[0], rel=1e-12)  # below the fixed cap
    for (_, given, out), mine in zip(redone, own[1:]):
        if hold:
            assert given is first.tolerances and out.tolerances == first.tolerances
            assert out.force_tol > 1.5 * mine  # looser than its own strain's would be
        else:
            assert given is None and out.force_tol == pytest.approx(mine, rel=1e-12)
    assert taken.outcome is stepper.attempts[-1][2]


@pytest.mark.slow
def test_a_run_settles_its_jump_refinements_to_the_planned_steps_tolerances(tmp_path):
    """``relax.refinement_tolerance = "planned"`` (the default) reaches the decompression
    legs: a step taken at once settles to its own perturbation's tolerance, a refined one
    (its row's perturbation is the last attempt's) to the larger one of its planned strain."""
    # a cap (force_tol; ke_tol with its square) above every step's own tolerance
    cfg = tiny(system={"n": 200}, relax={"tolerance": "step", "force_tol": 1.0,
                                         "ke_tol": 1e-3},
               protocol={"decompress_step": "overlap", "step_fraction": ETA,
                         "step_fraction_band": 0.05, "jump_refinements": 2,
                         "strain_mode": "affine", "affine_shear": True})
    assert cfg.relax.refinement_tolerance == "planned"
    experiment.run(cfg, tmp_path / "run", stream=open(os.devnull, "w"))
    t = read_table(tmp_path / "run" / "steps.csv")
    dec = t["direction"] == "decompress"
    own = np.minimum(cfg.relax.force_tol, cfg.relax.step_tolerance * t["perturbation"])
    once, refined = dec & (t["refinements"] == 0), dec & (t["refinements"] > 0)
    assert once.sum() > 10 and refined.sum() >= 3
    assert t["force_tol"][once] == pytest.approx(own[once], rel=1e-12)
    assert np.all(t["force_tol"][refined] > 1.5 * own[refined])
