"""One quasistatic step, as the protocol reads: from the equilibrium it starts from, apply the
step's strain and settle it through a stepper, then measure the packing; redo it at half the
strain while the caller does not accept it (an overshoot of Pmax, a jump of the path).

`SeedRun` runs its legs with it; a script can take steps of its own the same way::

    step = QuasistaticStep(sim, walls, cfg, make_stepper(sim, walls, cfg))
    taken = step.take(-1e-4, unjamming=None)
    taken.measurements["pressure"], taken.outcome.relax.converged
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from granslip.protocol.measurements import (
    StepEnd,
    StepStart,
    check_overlaps,
    measure_packing,
    start_step,
)
from granslip.protocol.packing import Walls
from granslip.protocol.relaxation import Unjamming
from granslip.protocol.steppers import StepOutcome


@dataclass
class TakenStep:
    """A step taken: how it was settled (its timesteps include undone attempts), the
    measurements at its end (`measure_packing`, with ``refinements``, the halvings, and
    ``jump``, 1 where the last attempt was still not accepted), the equilibrium its last
    attempt started from, and its clocks at the start (`time.perf_counter`, the
    simulation's dynamics seconds and force evaluations)."""

    outcome: StepOutcome
    end: StepEnd
    start: StepStart
    t0: float
    dynamics0: float
    evaluations0: int

    @property
    def measurements(self) -> dict:
        return self.end.measurements


class QuasistaticStep:
    """Take quasistatic steps of the packing ``sim`` between ``walls`` with ``stepper``."""

    def __init__(self, sim, walls: Walls, cfg, stepper):
        self.sim, self.walls, self.cfg, self.stepper = sim, walls, cfg, stepper

    def take(self, strain: float, unjamming: Unjamming | None, max_time: float | None = None,
             accept: Callable[[dict], bool] | None = None, refinements: int = 0,
             after: TakenStep | None = None, hold_tolerances: bool = False) -> TakenStep:
        """Apply and settle a step of ``strain`` (compressive > 0), measure; while
        ``accept(measurements)`` is False, undo it and redo it at half the strain, at most
        ``refinements`` times. ``after``: the step this one follows, when nothing has moved
        the state since it ended (its end measurements are then this step's start).
        ``unjamming``: when the relaxation may stop as unjammed (`Unjamming`; None: never).
        ``hold_tolerances``: settle the redone steps to the first attempt's tolerances (a
        jump test compares states relaxed equally deep), not to their own."""
        sim = self.sim
        t0, dyn0, evals0 = time.perf_counter(), sim.dynamics_seconds, sim.force_evaluations
        saved = held = None
        timesteps = 0
        for attempt in range(refinements + 1):
            if attempt < refinements:
                saved = saved or (sim.state.copy(), self.walls.to_array())
            if attempt == 0:
                start = start_step(sim, self.cfg, self.walls, after and after.end)
            else:  # the state is the start's again
                sim.state.reset_slip_marks(start.mobilized)
            out = self.stepper.advance(strain, unjamming, max_time, held)
            if attempt == 0 and hold_tolerances:
                held = out.tolerances
            timesteps += out.timesteps
            check_overlaps(sim, self.cfg.integration.max_overlap)
            end = measure_packing(sim, self.walls, self.cfg, start, out.end_evaluation)
            meas = end.measurements
            accepted = accept is None or accept(meas)
            if accepted or attempt == refinements:
                break
            sim.state.assign(saved[0])
            self.walls.assign(saved[1])
            strain *= 0.5
        out.timesteps = timesteps
        meas["refinements"] = attempt
        meas["jump"] = int(not accepted)
        return TakenStep(out, end, start, t0, dyn0, evals0)
