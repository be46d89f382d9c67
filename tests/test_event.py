"""The event-driven stepper: the linear path is the quasistatic path to second order, its
corrector lands on the relaxed equilibrium, and its first Coulomb event is where damped
stepping with tiny steps first truncates that contact."""

import numpy as np
import pytest
from conftest import compressed_walled_packing, tiny

from granslip.engine import Box, Simulation, State, measure
from granslip.engine.simulation import ProbeTooFar
from granslip.engine.state import SLIPPED
from granslip.protocol.packing import BOTTOM, TOP, Walls
from granslip.protocol.relaxation import Tolerances, relax
from granslip.protocol.steppers import RelaxStepper, strain_perturbation
from granslip.protocol.steppers.event import EventStepper, TangentSolver
from granslip.protocol.steppers.event.system import NoLinearPath

TIGHT = {"force_tol": 1e-11, "torque_tol": 1e-11, "ke_tol": 1e-26, "max_steps": 400_000,
         "viscous_rotation": 0.5}


@pytest.fixture(scope="module")
def static_packing():
    """120 disks between walls, compressed to P > 0.5 and relaxed to 1e-8."""
    cfg = tiny(protocol={"affine_shear": True, "stepper": "event"}, relax=TIGHT)
    sim, walls = compressed_walled_packing(cfg, 0.5, stepper_cfg=tiny(
        protocol={"affine_shear": True}))
    st = sim.state
    assert relax(sim, walls, cfg, None).converged
    st.v[:] = 0.0
    st.omega[:] = 0.0
    return cfg, st.copy(), walls.to_array()


def _sim(cfg, state, walls_array):
    sim = Simulation(state.copy(), cfg.contact.law(), cfg.dt, damping=cfg.relax.damping())
    sim.resume()
    return sim, Walls.from_array(walls_array)


@pytest.mark.slow
def test_linear_prediction_is_second_order_and_its_corrector_lands_on_the_relaxation(
        static_packing):
    cfg, base, walls_array = static_packing
    sim, walls = _sim(cfg, base, walls_array)
    stepper = EventStepper(sim, walls, cfg)
    u, theta, first_event, _ = stepper.prediction(measure.contacts(sim))
    assert 0 < first_event < np.inf
    # compare the particles the linear model moves (rattlers only follow their partners in
    # it), by tag
    moving_tags = np.sort(sim.state.tag[stepper.solver.moving])
    errors = []
    for lam in (0.8 * first_event, 0.4 * first_event, 0.2 * first_event):  # no event inside
        pred_sim, w = _sim(cfg, base, walls_array)
        pred_sim.displace(u * lam, theta * lam)
        w.y_top += lam
        predicted = pred_sim.state.copy()
        sigma_pred = measure.stress_tensor(measure.contacts(pred_sim), w.area)
        # the reference: the equilibrium at the same wall gap, by tight damped relaxation
        ref_sim = Simulation(predicted.copy(), cfg.contact.law(), cfg.dt,
                             damping=cfg.relax.damping())
        ref_sim.resume()
        assert relax(ref_sim, w, cfg, None).converged
        sigma_ref = measure.stress_tensor(measure.contacts(ref_sim), w.area)
        o_ref, o_pred = np.argsort(ref_sim.state.tag), np.argsort(predicted.tag)
        free = np.isin(ref_sim.state.tag[o_ref], moving_tags)
        dx = np.abs(predicted.x[o_pred] - ref_sim.state.x[o_ref])[free].max()
        errors.append((dx, np.abs(sigma_pred - sigma_ref).max() / np.abs(sigma_ref).max()))
        # the corrector, at the relaxation's tolerance, lands on the relaxed state
        corr = EventStepper(pred_sim, w, cfg)
        corr.solver = TangentSolver(pred_sim, cfg, corr.wall_motion())
        ok = corr.correct(Tolerances(1e-26, 1e-11, 1e-11)).converged
        assert ok
        sigma_corr = measure.stress_tensor(measure.contacts(pred_sim), w.area)
        dx_corr = np.abs(pred_sim.state.x[np.argsort(pred_sim.state.tag)]
                         - ref_sim.state.x[o_ref])[free].max()
        assert np.abs(sigma_corr - sigma_ref).max() < 1e-7 * np.abs(sigma_ref).max()
        assert dx_corr < max(0.1 * dx, 1e-11)
    print("prediction errors (position, stress) at 0.8, 0.4, 0.2 of the first event:", errors)
    for (dx1, ds1), (dx2, ds2) in zip(errors, errors[1:]):  # halving the strain: error / 4
        assert 3.0 < dx1 / dx2 < 5.5 and 3.0 < ds1 / ds2 < 5.5, errors
    assert errors[0][0] < 1e-3 * np.abs(u).max() * 0.8 * first_event  # far below the move


def hand_built_packing(model="hertz", xmu=0.3):
    """One free disk in the groove of two fixed bottom disks, pressed by a top-wall disk
    off its axis and sheared sideways, so that its contacts carry tangential forces."""
    r = 0.5
    x = np.array([[-0.52, 0.0], [0.52, 0.0], [0.0, 0.84], [0.15, 1.815]])
    st = State(x, r, Box([-5, -5], [5, 5], (False, False)), wall=[BOTTOM, BOTTOM, -1, TOP])
    cfg = tiny(contact={"xmu": xmu, "model": model},
               protocol={"affine_shear": True, "stepper": "event"}, relax=TIGHT)
    sim = Simulation(st, cfg.contact.law(), 2e-4, viscous=1.0)
    sim.setup()
    walls = Walls(10.0, 0.0, 1.815, 0.5, True)
    sim.displace(np.array([[0, 0], [0, 0], [0, 0], [4e-3, -4e-3]]))  # press and shear
    assert relax(sim, walls, cfg, None).converged
    st.v[:] = 0.0
    st.omega[:] = 0.0
    return cfg, sim, walls


def first_truncation(stepper, walls, step, limit):
    """Wall displacement at which the stepper's path first truncates a contact."""
    moved = 0.0
    while moved < limit:
        stepper.sim.state.reset_slip_marks()
        stepper.advance(-step / walls.height, None)
        moved += step
        if np.any(stepper.sim.state.pairs.flags & SLIPPED):
            return moved
    raise AssertionError("no contact reached the Coulomb limit")


def test_first_coulomb_event_is_where_tiny_damped_steps_first_truncate():
    cfg, sim, walls = hand_built_packing()
    base, walls_array = sim.state.copy(), walls.to_array()
    con = measure.contacts(sim)
    assert len(con) == 3 and not np.any(con.truncated)
    stepper = EventStepper(sim, walls, cfg)
    stepper.solver = TangentSolver(sim, cfg, stepper.wall_motion())
    # every contact far from its limit, none near opening: decompression alone brings one
    # to the Coulomb limit (the cap falls faster than the Mindlin spring unloads)
    rates = stepper.solver.current(sim, con)[2]
    c = stepper.solver.lin
    opening = np.where(rates["delta"] < 0, -c.overlap / rates["delta"], np.inf).min()
    assert np.all(np.abs(c.ft) < 0.3 * cfg.contact.xmu * c.fn)
    # the event stepper in one step: it approaches the event in trusted predictions
    stepper.advance(-0.9 * opening / walls.height, None)
    assert np.any(sim.state.pairs.flags & SLIPPED)
    # where is it? the event stepper's own path, in steps of 1 % of the opening load ...
    step = 0.01 * opening
    ev_sim, w1 = _sim(cfg, base, walls_array)
    at_event = first_truncation(EventStepper(ev_sim, w1, cfg), w1, step, opening)
    # ... and damped quasistatic stepping with the same tiny steps, springs loaded
    ref, w2 = _sim(cfg, base, walls_array)
    at_damped = first_truncation(RelaxStepper(ref, w2, cfg), w2, step, opening)
    assert 0.2 * opening < at_event < 0.9 * opening
    assert abs(at_event - at_damped) <= step
    # within a step, the predicted event is where the contact reaches the cap
    probe, w3 = _sim(cfg, base, walls_array)
    ps = EventStepper(probe, w3, cfg)
    ps.advance(-(at_event - step) / w3.height, None)
    ps.solver = None
    *_, lam, event = ps.prediction(measure.contacts(probe))
    assert event is not None and event[0] == "coulomb" and 0 < lam <= step * (1 + 1e-6)


def test_a_hooke_opening_is_an_event_where_the_contact_opens():
    """A Hooke contact's stiffness jumps at zero overlap, so its opening stops the linear
    path: predicted where the kernel's contact opens. (On the way the contact reaches the
    Coulomb limit first, as mu F_n falls to zero: those events are crossed as the stepper
    does, the contact switched to sliding.)"""
    cfg, sim, walls = hand_built_packing("hooke", xmu=10.0)
    stepper = EventStepper(sim, walls, cfg)
    for _ in range(5):
        u, theta, lam, event = stepper.prediction(measure.contacts(sim))
        if event[0] != "coulomb":
            break
        sim.displace(u * lam * (1 + 1e-9), theta * lam * (1 + 1e-9))
        stepper.solver.set_status(event[1], True, event[2])
    assert event == ("contact",) and 0 < lam < np.inf
    base = sim.state.copy()
    touching = len(measure.contacts(sim))
    for fraction, after in ((0.999, touching), (1.001, touching - 1)):
        probe = Simulation(base.copy(), cfg.contact.law(), 2e-4, viscous=1.0)
        probe.resume()
        probe.displace(u * fraction * lam, theta * fraction * lam)
        assert len(measure.contacts(probe)) == after, fraction


def _by_tag(state, values):
    return values[np.argsort(state.tag)]


def test_events_update_the_factorization_as_a_fresh_one_would(static_packing):
    """Status changes and an opening, carried as low-rank (Woodbury) updates of the LU, give
    the response of the tangent system assembled and factorized afresh with them."""
    import copy

    from granslip.protocol.steppers.event.system import subset

    cfg, base, walls_array = static_packing
    sim, walls = _sim(cfg, base, walls_array)
    stepper = EventStepper(sim, walls, cfg)
    con = measure.contacts(sim)
    solver = TangentSolver(sim, cfg, stepper.wall_motion(), con)
    lin, moving = solver.lin, solver.moving
    wall_contact = ~moving[lin.i] | ~moving[lin.j]
    rng = np.random.default_rng(3)
    sticking = np.flatnonzero(~solver.sliding & ~wall_contact)
    ks = np.concatenate([rng.choice(sticking, 6, replace=False),
                         np.flatnonzero(~solver.sliding & wall_contact)[:2]])
    before = solver.motion(sim.state)[0]
    solver.set_status(ks, True, np.sign(lin.ft[ks]))
    # an opening: the contact drops out of the evaluation the solver is shown
    gone = int(rng.choice(np.setdiff1d(sticking, ks)))
    keep = np.ones(len(con), bool)
    keep[_con_index(con, solver.keys[gone])] = False
    assert solver.current(sim, subset(con, keep)) is not None
    assert solver.open[gone] and solver.rank >= len(ks)
    updated = solver.motion(sim.state)[0]
    # the reference: the same statuses, the opened contact left out, factorized afresh
    ref = copy.copy(solver)
    alive = ~solver.open
    ref.lin = subset(solver.lin, alive)
    ref.sliding, ref.sigma = solver.sliding[alive].copy(), solver.sigma[alive].copy()
    ref.open = np.zeros(int(alive.sum()), bool)
    ref.factorize()
    fresh = ref.motion(sim.state)[0]
    scale = np.abs(fresh).max()
    assert np.abs(updated - before).max() > 1e-3 * scale  # the events changed the response
    assert np.abs(updated - fresh).max() < 1e-7 * scale


def _con_index(con, key):
    from granslip.engine.neighbor import pair_keys

    return np.flatnonzero(pair_keys(con.tag_i, con.tag_j) == key)


def test_the_system_keeps_its_particles_by_tag(static_packing):
    """A neighbor rebuild reorders the particles (cell sort); the factorized system, reused
    across rebuilds, moves each particle by its tag, not by its position in the arrays."""
    from types import SimpleNamespace

    cfg, base, walls_array = static_packing
    sim, walls = _sim(cfg, base, walls_array)
    solver = TangentSolver(sim, cfg, EventStepper(sim, walls, cfg).wall_motion())
    u0, th0 = (_by_tag(sim.state, a) for a in solver.motion(sim.state))
    con, contact_ft = measure.contacts_and_forces(sim)
    du0 = _by_tag(sim.state, solver.correction(sim.state, contact_ft)[0])
    perm = np.random.default_rng(0).permutation(sim.state.n)
    shuffled = SimpleNamespace(tag=sim.state.tag[perm])
    u1, th1 = (_by_tag(shuffled, a) for a in solver.motion(shuffled))
    du1 = _by_tag(shuffled, solver.correction(shuffled, contact_ft[perm])[0])
    assert np.abs(u0).max() > 0 and np.abs(du0).max() > 0
    np.testing.assert_array_equal(u0, u1)
    np.testing.assert_array_equal(th0, th1)
    np.testing.assert_array_equal(du0, du1)


def test_the_event_stepper_settles_to_the_relax_steppers_tolerance_for_the_step(
        static_packing):
    """With ``relax.tolerance = "step"`` a tiny step is settled to a fraction of its own
    perturbation by both steppers: the event stepper probes the perturbation the relax
    stepper meets after straining (the same number), and the probe changes nothing."""
    cfg, base, walls_array = static_packing
    cfg = cfg.with_changes({"relax.tolerance": "step", "relax.force_tol": 1e-3,
                            "relax.torque_tol": 1e-3, "relax.ke_tol": 1e-12})
    strain = -1e-7  # decompressive, far below what the config's tolerances resolve
    sim, walls = _sim(cfg, base, walls_array)
    st = sim.state
    before = st.to_arrays()
    probed = strain_perturbation(sim, walls, strain, cfg)
    after = st.to_arrays()
    assert all(np.array_equal(before[k], after[k]) for k in before)
    assert walls.to_array().tolist() == walls_array.tolist()
    with pytest.raises(ProbeTooFar):  # a probe never rebuilds the neighbor list
        with sim.probe_move(np.full((st.n, 2), sim.skin)):
            pass
    ref, ref_walls = _sim(cfg, base, walls_array)
    stepper = RelaxStepper(ref, ref_walls, cfg)
    stepper.apply_strain(strain)
    tol, perturbation = stepper.tolerances()
    assert probed == pytest.approx(perturbation, rel=1e-12, abs=0.0)
    assert tol.force == pytest.approx(cfg.relax.step_tolerance * perturbation)
    assert tol.force < 0.1 * cfg.relax.force_tol  # the step's tolerance is the one that binds
    out = EventStepper(sim, walls, cfg).advance(strain, None)
    assert out.force_tol == tol.force and out.perturbation == probed
    assert out.relax.force_residual <= tol.force


def test_no_slip_mark_from_a_newton_iterate(static_packing):
    """The corrector's marks come from states of the path only: after it, every contact
    marked slipped was marked by the path's move or is at the Coulomb cap in the corrected
    state (an iterate that overshoots the cap on the way leaves no mark). Large moves (3x
    the next event's load) make the corrector work; with iterates applied one after the
    other, 5 contacts in these 16 moves carried an iterate's mark."""
    from granslip.engine.neighbor import pair_keys
    from granslip.engine.state import TRUNCATED

    cfg, base, walls_array = static_packing
    sim, walls = _sim(cfg, base, walls_array)
    stepper = EventStepper(sim, walls, cfg)

    def marked(flag):
        c = sim.state.pairs
        keys = pair_keys(sim.state.tag[c.i], sim.state.tag[c.j])
        return set(keys[(c.flags & flag) > 0].tolist())

    corrected = 0
    for _ in range(16):
        u, theta, lam, _ = stepper.prediction(measure.contacts(sim))
        lam = 3.0 * min(lam, 1e-3)
        sim.state.reset_slip_marks()
        sim.displace(u * lam, theta * lam)
        walls.y_top += lam
        by_the_move = marked(SLIPPED)
        stepper.correct(Tolerances(1e-20, 1e-9, 1e-9))
        after = marked(SLIPPED)
        corrected += len(after - by_the_move)
        assert after <= by_the_move | marked(TRUNCATED)
    assert corrected > 0  # the corrector did slide contacts, all of them at the cap


def test_the_newton_step_takes_statuses_consistent_with_it(static_packing):
    """The corrector's Newton step is solved again on statuses it does not contradict: after
    `_consistent_correction` no contact it left unswitched slides while the step unloads it
    or sticks at the cap while the step loads it beyond (moves of 3x the next event's load,
    as above, give it contradictions to resolve)."""
    cfg, base, walls_array = static_packing
    sim, walls = _sim(cfg, base, walls_array)
    stepper = EventStepper(sim, walls, cfg)
    switched = 0
    for _ in range(12):
        u, theta, lam, _ = stepper.prediction(measure.contacts(sim))
        lam = 3.0 * min(lam, 1e-3)
        sim.displace(u * lam, theta * lam)
        walls.y_top += lam
        con, contact_ft = measure.contacts_and_forces(sim)
        flipped: set = set()
        du, dth = stepper._consistent_correction(con, contact_ft, flipped)
        s = stepper.solver
        act, c, _ = s.current(sim, con)
        rest = ~np.isin(s.keys[act], list(flipped))
        r = s.rates(c, du, dth)
        assert not (s.unloading(c, r, act) & rest).any()
        assert not (s.overloading(c, r, act) & rest).any()
        switched += len(flipped)
        stepper.correct(Tolerances(1e-20, 1e-9, 1e-9))
    assert switched > 0


def test_consistent_statuses_let_the_corrector_converge_after_large_moves(static_packing,
                                                                          monkeypatch):
    """Moves of 3x the next event's load cross many contacts' statuses: the corrector with
    status-consistent Newton steps lands on equilibrium more often than without (measured
    on this packing: 7 of 16 against 1 of 16)."""
    from granslip.protocol.steppers.event import stepper as event_stepper

    landed = {}
    for consistency in (0, event_stepper.CONSISTENCY):
        monkeypatch.setattr(event_stepper, "CONSISTENCY", consistency)
        landed[consistency] = _landings_after_large_moves(*static_packing)
    assert landed[event_stepper.CONSISTENCY] > landed[0] + 2, landed


def _landings_after_large_moves(cfg, base, walls_array, moves: int = 16) -> int:
    """Of ``moves`` linear moves of 3x the next event's load, those after which the
    corrector lands on equilibrium."""
    sim, walls = _sim(cfg, base, walls_array)
    stepper = EventStepper(sim, walls, cfg)
    landed = 0
    for _ in range(moves):
        u, theta, lam, _ = stepper.prediction(measure.contacts(sim))
        lam = 3.0 * min(lam, 1e-3)
        sim.displace(u * lam, theta * lam)
        walls.y_top += lam
        landed += stepper.correct(Tolerances(1e-20, 1e-9, 1e-9)).converged
    return landed


def test_switches_past_the_low_rank_budget_are_factorized_anew(static_packing, monkeypatch):
    """Where a Newton step's consistency switches pass the factorization's low-rank budget,
    the corrector factorizes J anew on them and goes on; dropping the linearization (as
    before) took the kernel's statuses again, which the step contradicted again, and the
    corrector gave up (a small budget makes the large moves pass it here; measured on this
    packing: 5 of 16 land against 1 of 16)."""
    from granslip.protocol.steppers.event import stepper as event_stepper
    from granslip.protocol.steppers.event import system

    def dropped(self, contact_ft):
        self.solver = None
        return None, None

    monkeypatch.setattr(system, "MAX_RANK", 4)
    anew = _landings_after_large_moves(*static_packing)
    monkeypatch.setattr(event_stepper.EventStepper, "_refactorized_correction", dropped)
    assert anew > _landings_after_large_moves(*static_packing) + 2


def test_dynamics_that_only_finish_a_failed_corrector_are_no_fallback(static_packing,
                                                                      monkeypatch):
    """Where the corrector fails and damped dynamics settle the step without moving a free
    disk beyond ``slips.avalanche_length``, the path was not left: no fallback, one dynamics
    correction. The same failure with a length below the dynamics' motion is a fallback,
    classified at the state the corrector left; the path (the state the step ends in) is
    the same to the bit either way."""
    cfg, base, walls_array = static_packing
    cfg = cfg.with_changes({"relax.tolerance": "step", "relax.force_tol": 1e-3,
                            "relax.torque_tol": 1e-3, "relax.ke_tol": 1e-12})
    real = EventStepper.correct
    failed = []

    def fails_once(self, tol):
        corrected = real(self, tol)
        if failed:
            return corrected
        failed.append(True)
        return type(corrected)(False, corrected.contacts, corrected.contact_ft)

    monkeypatch.setattr(EventStepper, "correct", fails_once)
    ends, outs = [], []
    for length in (1e-3, 1e-15):
        failed.clear()
        run_cfg = cfg.with_changes({"slips.avalanche_length": length})
        sim, walls = _sim(run_cfg, base, walls_array)
        outs.append(EventStepper(sim, walls, run_cfg).advance(-1e-5, None))
        assert failed
        ends.append(sim.state.to_arrays())
    finished, departed = outs
    assert finished.fallback == "" and finished.dynamics_corrections == 1
    assert finished.timesteps > 0  # the dynamics did run
    assert departed.fallback.split(":")[0] in ("instability", "numerical")
    assert departed.dynamics_corrections == 0
    assert all(np.array_equal(ends[0][k], ends[1][k]) for k in ends[0])


def test_a_fallback_to_dynamics_settles_as_deep_as_its_whole_step(static_packing,
                                                                 monkeypatch):
    """Where the linear path ends partway through a step, damped dynamics take the rest of
    its strain. With ``relax.refinement_tolerance = "planned"`` they settle it to the whole
    step's tolerance (the relax stepper's for the step, probed independently), so a
    fallback is not relaxed deeper than a step the relax stepper settles; with "own" to the
    remainder's, which perturbs less and is relaxed deeper."""
    cfg, base, walls_array = static_packing
    cfg = cfg.with_changes({"relax.tolerance": "step", "relax.force_tol": 1.0,
                            "relax.torque_tol": 1.0, "relax.ke_tol": 1e-12})
    strain = -2e-5
    ref, ref_walls = _sim(cfg, base, walls_array)
    whole = RelaxStepper(ref, ref_walls, cfg)
    whole.apply_strain(strain)
    planned, _ = whole.tolerances()
    real = EventStepper.prediction
    moves = []

    def ends_after_one_move(self, con):
        moves.append(True)
        if len(moves) > 1:
            raise NoLinearPath("the path ends here (test)", "singular")
        return real(self, con)

    monkeypatch.setattr(EventStepper, "prediction", ends_after_one_move)
    outs = {}
    for mode in ("planned", "own"):
        moves.clear()
        run_cfg = cfg.with_changes({"relax.refinement_tolerance": mode})
        sim, walls = _sim(run_cfg, base, walls_array)
        outs[mode] = EventStepper(sim, walls, run_cfg).advance(strain, None)
        assert len(moves) == 2 and outs[mode].fallback  # one linear move, then dynamics
        assert outs[mode].relax.force_residual <= outs[mode].force_tol
    assert outs["planned"].force_tol == pytest.approx(planned.force, rel=1e-12)
    assert outs["own"].force_tol < 0.9 * planned.force  # the remainder perturbs less


@pytest.mark.slow
def test_the_relax_stepper_takes_conditioning_legs_and_the_steps_below_event_down_to(
        tmp_path):
    """With ``protocol.event_conditioning = false`` the conditioning cycle and the
    compressions are a relax run's to the bit (so the first measured leg starts where the
    relax run's does), and below P = ``event_down_to`` * Pmax the measured leg's steps are
    relax steps (no events, no linear solves, no fallback), above it event steps."""
    import os

    import pandas as pd

    from granslip.io.rundir import read_table
    from granslip.protocol import experiment

    tables = {}
    for name, pc in (("relax", {"affine_shear": True}),
                     ("mixed", {"affine_shear": True, "stepper": "event",
                                "event_conditioning": False, "event_down_to": 0.5})):
        with open(os.devnull, "w") as devnull:
            experiment.run(tiny(protocol=pc), tmp_path / name, stream=devnull)
        tables[name] = pd.DataFrame(read_table(tmp_path / name / "seeds/seed_3/steps.csv"))
    relax_run, mixed = tables["relax"], tables["mixed"]
    same = (mixed.cycle == 0) | (mixed.direction == "compress")
    columns = [c for c in relax_run.columns if c not in ("wall_time", "dynamics_time")]
    assert same.sum() > 20
    pd.testing.assert_frame_equal(mixed[same][columns], relax_run[same.values][columns])

    leg = mixed[(mixed.cycle == 1) & (mixed.direction == "decompress")]
    p_turn = mixed[(mixed.cycle == 1) & (mixed.direction == "compress")].pressure.iloc[-1]
    before = np.concatenate([[p_turn], leg.pressure.values[:-1]])  # P each step starts at
    event_steps, relax_steps = leg[before >= 0.5 * p_turn], leg[before < 0.5 * p_turn]
    assert len(event_steps) >= 3 and len(relax_steps) >= 3
    assert (event_steps.events > 0).all()
    assert (relax_steps.events == 0).all() and (relax_steps.linear_solves == 0).all()
    assert (relax_steps.fallback.fillna("") == "").all()


def test_a_step_runs_one_blas_thread_whatever_the_caller_set(static_packing, monkeypatch):
    """A threaded BLAS splits its sums by the thread count, so the event stepper's numbers
    would depend on the machine's cores: a step factorizes and solves with one BLAS thread
    and leaves the caller's setting as it was."""
    from threadpoolctl import threadpool_info, threadpool_limits

    from granslip.protocol.steppers.event import lowrank

    def blas_threads():
        return {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}

    seen = []
    factorize = lowrank.LowRankLU.__init__

    def spy(self, *args, **kwargs):
        seen.append(blas_threads())
        factorize(self, *args, **kwargs)

    monkeypatch.setattr(lowrank.LowRankLU, "__init__", spy)
    cfg, base, walls_array = static_packing
    sim, walls = _sim(cfg, base, walls_array)
    with threadpool_limits(2, user_api="blas"):
        if blas_threads() != {2}:
            pytest.skip("this machine's BLAS does not run two threads")
        EventStepper(sim, walls, cfg).advance(-1e-4, None)
        after = blas_threads()
    assert seen and all(s == {1} for s in seen)
    assert after == {2}
