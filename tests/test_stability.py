"""The stability of the tangent response, by which the event stepper classifies its
fallbacks: a disk squeezed between two fixed disks buckles sideways where the normal forces'
rotation (2 F_n / r) overcomes the sticking tangential springs (2 k_t)."""

import numpy as np
import pytest
from conftest import tiny

from granslip.engine import Box, Simulation, State, measure
from granslip.protocol.packing import BOTTOM
from granslip.protocol.steppers.event import TangentSolver
from granslip.protocol.steppers.event.stability import instability, tangent_modes

KN, DELTA = 1.0e4, 0.01


def squeezed(kt):
    """A free disk (radius 0.5) between two fixed disks along x, each overlapping it by
    DELTA: static by symmetry, its contacts sticking (mu large)."""
    r = 1.0 - DELTA
    st = State(np.array([[-r, 0.0], [r, 0.0], [0.0, 0.0]]), 0.5,
               Box([-5, -5], [5, 5], (False, False)), wall=[BOTTOM, BOTTOM, -1])
    cfg = tiny(contact={"model": "hooke", "kn": KN, "kt": kt, "gamman": 0.0, "xmu": 100.0})
    sim = Simulation(st, cfg.contact.law(), 1e-4)
    sim.setup()
    con = measure.contacts(sim)
    assert len(con) == 2 and not con.truncated.any()
    return sim, cfg, TangentSolver(sim, cfg, np.zeros((3, 2)), con), con


def test_the_squeezed_disk_buckles_at_kt_equal_fn_over_r():
    kt = 300.0
    _, _, solver, con = squeezed(kt)
    vals, scale = tangent_modes(solver)
    fn, r = float(con.fn[0]), 1.0 - DELTA
    # the three modes: along the chain 2 kn, sideways 2 (kt - F_n / r), the spin 2 kt R^2
    np.testing.assert_allclose(np.sort(vals.real), np.sort([2 * KN, 2 * (kt - fn / r),
                                                            2 * kt * 0.25]), rtol=1e-9)
    # the stiffness at which the sideways mode vanishes, from the modes: F_n / r to 1e-6
    sideways = vals.real[np.argmin(np.abs(vals.real - 2 * (kt - fn / r)))]
    assert kt - sideways / 2 == pytest.approx(KN * DELTA / r, rel=1e-6)
    assert instability(vals, scale) == ""


@pytest.mark.parametrize("factor, kind", [(0.999, "unstable"), (1.001, "")])
def test_the_classification_flips_at_the_buckling_stiffness(factor, kind):
    kt_c = KN * DELTA / (1.0 - DELTA)
    solver = squeezed(kt_c * factor)[2]
    assert instability(*tangent_modes(solver)) == kind


@pytest.mark.parametrize("factor, label", [(0.999, "instability:unstable"),
                                           (1.001, "numerical:floppy")])
def test_the_event_stepper_names_its_fallback_by_the_modes(factor, label):
    """Where the event stepper leaves the linear path, it classifies the departure by the
    modes of a fresh linearization at that state."""
    from granslip.protocol.packing import Walls
    from granslip.protocol.steppers.event import EventStepper

    kt_c = KN * DELTA / (1.0 - DELTA)
    sim, cfg, _, con = squeezed(kt_c * factor)
    stepper = EventStepper(sim, Walls(10.0, -1.0, 1.0, 0.5, True), cfg)
    assert stepper.classify("floppy", con) == label
    assert stepper.classify("statuses", con) == "instability:statuses"
