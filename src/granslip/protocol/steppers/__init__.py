"""How a quasistatic step is applied and settled: one interface, ``advance(strain)``.

* `relax.RelaxStepper` (``protocol.stepper = "relax"``, the paper's method): strain the packing by
  the step (walls, and with ``strain_mode = "affine"`` the free disks too), then relax to
  static equilibrium with damped dynamics (or FIRE).
* `event.EventStepper` (``"event"``): follow the linear response of the
  static packing to the next contact event, and use damped dynamics only for what the linear
  path cannot follow.

Both leave the packing static at the new strain with the step's slips marked in the state.
With ``relax.tolerance = "step"`` the relaxation's force and torque tolerances follow the
step: ``step_tolerance`` times the largest net force the strain itself caused (over <F_c>),
so that a tiny step is relaxed to well below its own perturbation instead of being accepted
at once (and ``ke_tol`` with the square of that ratio). The event stepper settles to the same
tolerances, probing the perturbation the relax stepper would meet (`strain_perturbation`).
"""

from __future__ import annotations

from granslip.protocol.packing import Walls
from granslip.protocol.relaxation import Relaxer
from granslip.protocol.steppers.base import (
    StepOutcome,
    largest_net_force,
    step_tolerances,
    strain_displacement,
    strain_perturbation,
)
from granslip.protocol.steppers.relax import RelaxStepper

__all__ = ["RelaxStepper", "StepOutcome", "largest_net_force", "make_stepper",
           "step_tolerances", "strain_displacement", "strain_perturbation"]


def make_stepper(sim, walls: Walls, cfg, relaxer: Relaxer | None = None):
    """The stepper of ``protocol.stepper``."""
    if cfg.protocol.stepper == "event":
        from granslip.protocol.steppers.event import EventStepper

        return EventStepper(sim, walls, cfg, relaxer)
    return RelaxStepper(sim, walls, cfg, relaxer)
