"""`RelaxStepper`: strain the packing by the step, then relax it to static equilibrium with
damped dynamics (or FIRE): the paper's method (``protocol.stepper = "relax"``)."""

from __future__ import annotations

from granslip.engine import measure
from granslip.protocol.packing import Walls
from granslip.protocol.relaxation import Relaxer, Tolerances, Unjamming, make_relaxer, relax
from granslip.protocol.steppers.base import StepOutcome, step_tolerances, strain_displacement


class RelaxStepper:
    """Strain step, then relaxation (see the module docstring)."""

    def __init__(self, sim, walls: Walls, cfg, relaxer: Relaxer | None = None):
        self.sim = sim
        self.walls = walls
        self.cfg = cfg
        self.relaxer = relaxer or make_relaxer(sim, cfg)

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
            self.sim.translate(du)

    def tolerances(self) -> tuple[Tolerances, float]:
        """The relaxation's tolerances for the state just strained, and the step's
        perturbation (largest net force on a free particle over <F_c>)."""
        self._strained = measure.equilibrium(self.sim)
        perturbation = self._strained.force_residual
        return step_tolerances(self.cfg.relax, perturbation), perturbation

    def for_step(self, measured: bool, history) -> RelaxStepper:
        """The stepper of a leg's next decompression step (`EventStepper.for_step`): this."""
        return self

    def advance(self, strain: float, unjamming: Unjamming | None, max_time: float | None = None,
                tolerances: Tolerances | None = None) -> StepOutcome:
        """Strain by ``strain`` (compressive > 0) and relax, to ``tolerances`` where given
        (a refinement settled as the step it refines), else to the step's own."""
        self.apply_strain(strain)
        tol, perturbation = self.tolerances()
        tol = tolerances or tol
        res = relax(self.sim, self.walls, self.cfg, unjamming, self.relaxer, max_time=max_time,
                    tolerances=tol, start=self._strained)
        return StepOutcome(res, strain, perturbation, tol, res.steps,
                           end_evaluation=res.evaluation)
