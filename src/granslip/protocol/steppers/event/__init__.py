r"""Event-driven quasistatic stepping: linear response between contact events, damped dynamics
only where the linear path cannot be followed (``protocol.stepper = "event"``).

Between two events a static frictional packing responds linearly to a small boundary strain
(McNamara & Herrmann's quasi-rigidity; the contact status, sticking or sliding, fixed by
Coulomb's law). For every decompression step (its size chosen by the step policy):

1. velocities are zeroed (the path is quasistatic); a tangent system (`system.TangentSolver`: the
   kernel linearized by `granslip.engine.tangent`, factorized by sparse LU) gives the
   response of the load-bearing disks (x, y, spin) to a unit displacement of the moving
   wall(s). Contacts are sticking or sliding (at the Coulomb limit, within
   ``mobilized_eps``, in the direction of their tangential force); sliding contacts the
   response unloads stick again, sticking ones at the cap it loads further slide, until the
   statuses are consistent. Rattlers are held by the system and follow their partners so
   that their contact forces stay as they are;
2. the next event along the linear path is predicted (`events.next_event`): a
   sticking contact reaching :math:`|F_t| = \mu F_n` (the Hertz factor cancels from the
   condition, which is linear along the path), and for Hooke contacts an opening or a gap
   closing. The packing is moved there (just past it), or to the end of the step, or by at
   most a quarter of the skin, with `Simulation.displace`, which loads the shear springs as
   the kernel integrates a motion and lets the kernel truncate the sliding ones, so their
   slips are counted exactly;
3. forces are continuous at an event (a contact reaches the cap, or opens or closes at zero
   force), so the event only changes the system: the contact's 6x6 block, a change of rank
   <= 2 that is carried as a Woodbury update of the LU instead of a new factorization;
4. Newton iterations remove what the linear path left (the Hertz stiffness changes with the
   overlap), on the statuses the kernel's cap gave the move and with rattlers pushed towards
   zero force; where they do not bring the residual below the relaxation tolerance (the
   relax stepper's for the same step: `steppers.step_tolerances` of the perturbation its
   strain would cause, `steppers.strain_perturbation`), once more with a fresh
   factorization, and then the ordinary damped relaxation resolves it (an
   avalanche, a mechanism), its slips counted as in the `relax` stepper. Where that
   relaxation moves no free disk beyond ``slips.avalanche_length`` it only finished the
   correction (near unjamming Newton often stalls on the kinks of many contacts at the
   cap, a tolerance or two from equilibrium): the path was not left, no fallback.

The factorization is reused across events and steps until the rank of its updates reaches
MAX_RANK, a rattler gains a contact, or a corrector fails. Compression legs use the relax
stepper, and so do the decompression steps below ``protocol.event_down_to`` * Pmax and,
with ``protocol.event_conditioning`` false, the conditioning cycles'
(`EventStepper.for_step`). Assumptions: small steps (linear within one), no dynamics
between events (velocities are dropped), no damping forces at rest.

Its parts: `lowrank` (the LU carried through low-rank changes: the algebra alone),
`system` (the contacts of the tangent system, their statuses and the rattlers, tracked by
tag), `events` (the next contact event along the linear path) and `stepper` (the stepping:
prediction, moves, Newton, the fallback). "Factorize again" is the exception
`lowrank.RefactorizationDue`; "no linear path" (a mechanism) `system.NoLinearPath`.
"""

from granslip.protocol.steppers.event.lowrank import LowRankLU, RefactorizationDue
from granslip.protocol.steppers.event.stepper import EventStepper
from granslip.protocol.steppers.event.system import NoLinearPath, TangentSolver

__all__ = ["EventStepper", "LowRankLU", "NoLinearPath", "RefactorizationDue", "TangentSolver"]
