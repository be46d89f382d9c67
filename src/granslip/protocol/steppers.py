"""How a quasistatic step is applied and settled: one interface, ``advance(strain)``.

* `RelaxStepper` (``protocol.stepper = "relax"``, the paper's method): strain the packing by
  the step (walls, and with ``strain_mode = "affine"`` the free disks too), then relax to
  static equilibrium with damped dynamics (or FIRE).
* `granslip.protocol.event.EventStepper` (``"event"``): follow the linear response of the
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

import math
from dataclasses import dataclass

import numpy as np

from granslip.engine import measure
from granslip.engine.simulation import ProbeTooFar
from granslip.protocol.packing import BOTTOM, TOP, Walls
from granslip.protocol.quasistatic import Relaxer, RelaxResult, Tolerances, relax


@dataclass
class StepOutcome:
    """What settling one step took."""

    relax: RelaxResult  # the (last) relaxation
    strain: float  # the strain applied (compressive > 0)
    perturbation: float  # largest net force right after the strain, over <F_c>
    force_tol: float  # the force tolerance the settling used
    timesteps: int  # every timestep of the step (relaxations and correctors)
    events: int = 0  # contact events crossed (event stepper)
    linear_solves: int = 0


def strain_displacement(state, walls: Walls, strain: float, mode: str,
                        moving: str) -> np.ndarray:
    """The displacement (N, 2) that changes the wall gap by the factor (1 - strain)
    (compressive strain > 0), and the walls' new heights, applied to ``walls``.

    ``moving = "top"`` keeps the bottom wall fixed, ``"both"`` keeps the centre fixed. In
    ``affine`` mode the free particles' heights are mapped affinely into the new gap, which
    spreads the step over all contacts instead of loading only the first layer.
    """
    h = walls.height
    dh = -strain * h
    if moving == "top":
        d_bottom, d_top = 0.0, dh
    else:
        d_bottom, d_top = -0.5 * dh, 0.5 * dh
    du = np.zeros((state.n, 2))
    if mode == "affine":
        free = state.wall < 0
        y = state.x[free, 1]
        y0 = walls.y_bottom
        du[free, 1] = (y0 + d_bottom) + (y - y0) * ((h + dh) / h) - y
    du[state.wall == TOP, 1] = d_top
    du[state.wall == BOTTOM, 1] = d_bottom
    walls.y_bottom += d_bottom
    walls.y_top += d_top
    return du


def largest_net_force(sim) -> float:
    """The largest net contact force on a free particle over <F_c> (`measure.residuals`)."""
    return measure.equilibrium(sim).force_residual


def step_tolerances(rc, perturbation: float) -> Tolerances:
    """The tolerances that settle a step whose strain caused ``perturbation``: the config's
    (``rc``, the ``relax`` section), or with ``tolerance = "step"`` ``step_tolerance`` times
    the perturbation where that is smaller (see the module docstring)."""
    tol = Tolerances(rc.ke_tol, rc.force_tol, rc.torque_tol)
    if rc.tolerance == "step" and perturbation > 0:
        force = min(rc.force_tol, rc.step_tolerance * perturbation)
        scale = force / rc.force_tol
        tol = Tolerances(rc.ke_tol * scale * scale, force, rc.torque_tol * scale)
    return tol


def strain_perturbation(sim, walls: Walls, strain: float, cfg) -> float:
    """The perturbation the relax stepper would meet in a step of ``strain`` (compressive
    > 0), without taking it: the largest net force (over <F_c>) once the disks are moved and
    their springs loaded as `RelaxStepper.apply_strain` does (`Simulation.moved`, a probe);
    NaN where that move is too large to probe (the tolerances are then the config's)."""
    pc = cfg.protocol
    du = strain_displacement(sim.state, Walls.from_array(walls.to_array()), strain,
                             pc.strain_mode, pc.moving_walls)
    try:
        with sim.moved(du):
            return largest_net_force(sim)
    except ProbeTooFar:
        return math.nan


class RelaxStepper:
    """Strain step, then relaxation (see the module docstring)."""

    def __init__(self, sim, walls: Walls, cfg, relaxer: Relaxer | None = None):
        self.sim = sim
        self.walls = walls
        self.cfg = cfg
        self.relaxer = relaxer or Relaxer(sim, cfg)

    def apply_strain(self, strain: float) -> None:
        """Move walls (and disks) by the step; with ``protocol.affine_shear`` the move loads
        the tangential springs as the same motion integrated in time would (the quasistatic
        path), else it only moves positions (as LAMMPS ``fix deform ... remap x``)."""
        pc = self.cfg.protocol
        du = strain_displacement(self.sim.state, self.walls, strain, pc.strain_mode,
                                 pc.moving_walls)
        if pc.affine_shear:
            self.sim.displace(du)
        else:
            self.sim.state.x += du

    def tolerances(self) -> tuple[Tolerances, float]:
        """The relaxation's tolerances for the state just strained, and the step's
        perturbation (largest net force on a free particle over <F_c>)."""
        self._strained = measure.equilibrium(self.sim)
        perturbation = self._strained.force_residual
        return step_tolerances(self.cfg.relax, perturbation), perturbation

    def advance(self, strain: float, p_unjam: float | None,
                max_time: float | None = None) -> StepOutcome:
        self.apply_strain(strain)
        tol, perturbation = self.tolerances()
        res = relax(self.sim, self.walls, self.cfg, p_unjam, self.relaxer, max_time=max_time,
                    tolerances=tol, start=self._strained)
        return StepOutcome(res, strain, perturbation, tol.force, res.steps)


def make_stepper(sim, walls: Walls, cfg, relaxer: Relaxer | None = None):
    """The stepper of ``protocol.stepper``."""
    if cfg.protocol.stepper == "event":
        from granslip.protocol.event import EventStepper

        return EventStepper(sim, walls, cfg, relaxer)
    return RelaxStepper(sim, walls, cfg, relaxer)

