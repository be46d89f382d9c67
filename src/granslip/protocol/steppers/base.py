"""What every stepper shares: the outcome of a step, the strain's displacement, and the
tolerance policy that settles a step (see the package's docstring)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from granslip.engine import measure
from granslip.engine.simulation import ProbeTooFar
from granslip.protocol.packing import BOTTOM, TOP, Walls
from granslip.protocol.relaxation import RelaxResult, Tolerances


@dataclass
class StepOutcome:
    """What settling one step took."""

    relax: RelaxResult  # the (last) relaxation
    strain: float  # the strain applied (compressive > 0)
    perturbation: float  # largest net force right after the strain, over <F_c>
    tolerances: Tolerances  # what the settling was relaxed to
    timesteps: int  # every timestep of the step (relaxations and correctors)
    events: int = 0  # contact events crossed (event stepper)
    linear_solves: int = 0
    fallback: str = ""  # why the event stepper left the linear path (`EventStepper.classify`)
    # failed correctors that damped dynamics completed without leaving the path (event stepper)
    dynamics_corrections: int = 0
    # the read-only evaluation of the state the step ended in, where its settling made one
    end_evaluation: tuple | None = None

    @property
    def force_tol(self) -> float:
        return self.tolerances.force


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
    du = _wall_gap_move(state.x, state.wall, walls.y_bottom, h, dh, d_bottom, d_top,
                        mode == "affine")
    walls.y_bottom += d_bottom
    walls.y_top += d_top
    return du


@nb.njit(cache=True)
def _wall_gap_move(x, wall, y0, h, dh, d_bottom, d_top, affine):
    """`strain_displacement`'s move: the walls' by (d_bottom, d_top), the free disks' mapped
    into the new gap (``affine``) or none."""
    du = np.zeros((x.shape[0], 2))
    for i in range(x.shape[0]):
        if wall[i] < 0:
            if affine:
                y = x[i, 1]
                du[i, 1] = (y0 + d_bottom) + (y - y0) * ((h + dh) / h) - y
        elif wall[i] == TOP:
            du[i, 1] = d_top
        elif wall[i] == BOTTOM:
            du[i, 1] = d_bottom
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
    their springs loaded as `RelaxStepper.apply_strain` does (`Simulation.probe_move`);
    NaN where that move is too large to probe (the tolerances are then the config's)."""
    pc = cfg.protocol
    du = strain_displacement(sim.state, Walls.from_array(walls.to_array()), strain,
                             pc.strain_mode, pc.moving_walls)
    try:
        with sim.probe_move(du):
            return largest_net_force(sim)
    except ProbeTooFar:
        return math.nan
