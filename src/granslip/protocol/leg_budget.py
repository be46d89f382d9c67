r"""How many quasistatic steps a leg takes, estimated from the config before the run: each
leg's step budget when ``protocol.max_steps_per_leg`` is unset, and the configs that cannot
work (a budget too small for its schedule, a box too narrow, a turnaround pressure beyond the
overlap the timestep resolves), refused before the run with the keys to change.

The estimates read the packing as the contact stress tensor does: with z = 4 contacts per
disk at packing fraction φ = 0.84 and branches of the mean diameter, the mean contact force
at pressure P is :math:`\bar F = \pi\langle d^2\rangle P / (z\varphi\langle d\rangle)`; it is
carried by the overlap :math:`\bar\delta` of the contact law between disks of the mixture's
mean effective radius, and the affine uniaxial strain that unloads it is
:math:`2\bar\delta/\langle d\rangle` (a contact's overlap falls by
:math:`\ell\cos^2\theta` per unit strain, :math:`\langle\cos^2\theta\rangle = 1/2`). A
decompression then takes the steps its schedule needs to bring P from the turnaround down to
``p_floor`` times it (`StepPolicy.leg_steps`), a compression the loose steps up to jamming
(φ_J ≈ 0.82 between walls) and the steps that load :math:`\bar\delta`. These are estimates
to within a few tens of percent (``docs/methods.md`` compares them with runs), so a budget
is refused only below `REFUSED_BELOW` of them, and the default is `DEFAULT_FACTOR` times them
plus `DEFAULT_MARGIN`: a budget is a guard against a leg that never ends, and a leg it cuts
is recorded as cut (the step table's ``leg_end``), never presented as a whole one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scipy.optimize import brentq

from granslip.protocol.packing import scaled_box
from granslip.protocol.step_policies import step_policy

# the bidisperse mixture (diameters 1 and 1.4, half each)
MEAN_DIAMETER = 1.2
MEAN_SQUARE_DIAMETER = 1.48
LARGE_DIAMETER = 1.4
MEAN_PAIR_RADIUS = 0.3  # R_i R_j / (R_i + R_j), averaged over random pairs
# the packing the mean force is read from, and the densest jamming between walls
CONTACTS_PER_DISK = 4.0
PACKING_FRACTION = 0.84
JAMMING_FRACTION = 0.82

DEFAULT_FACTOR = 3.0
DEFAULT_MARGIN = 100
REFUSED_BELOW = 0.75
NARROWEST_BOX = 4  # large disks across the box, after its N-scaling


def mean_overlap(law, pressure: float) -> float:
    """The overlap (length) of the mean contact force at ``pressure`` (inf beyond a disk)."""
    force = (math.pi * MEAN_SQUARE_DIAMETER * pressure
             / (CONTACTS_PER_DISK * PACKING_FRACTION * MEAN_DIAMETER))
    model = law.contact_model

    def excess(overlap):
        return law.kn * overlap * float(model.normal_factor(overlap, MEAN_PAIR_RADIUS)) - force

    if excess(1.0) < 0:
        return math.inf
    return brentq(excess, 0.0, 1.0, xtol=1e-12, rtol=1e-8)


def start_packing_fraction(sysc) -> float:
    """The packing fraction the first compression starts from: ``phi_init``, or that of a
    box taller than it needs (`granslip.protocol.packing.walled_packing`)."""
    width, height = scaled_box(sysc.n, sysc.box)
    walls = sysc.wall_diameter
    inner = (width - (walls if sysc.side_walls == "particles" else 0.0)) * (height - walls)
    disks = sysc.n * math.pi * MEAN_SQUARE_DIAMETER / 4.0
    return min(sysc.phi_init, disks / inner) if inner > 0 else sysc.phi_init


def unload_strain(law, pressure: float) -> float:
    """The affine uniaxial strain that unloads the mean contact at ``pressure``."""
    return 2.0 * mean_overlap(law, pressure) / MEAN_DIAMETER


@dataclass(frozen=True)
class LegSteps:
    """About how many steps a compression leg (from the loose start) and a decompression leg
    (from the turnaround to unjamming) take."""

    compress: int
    decompress: int

    @classmethod
    def of(cls, cfg) -> LegSteps:
        pc, law = cfg.protocol, cfg.contact.law()
        if pc.p_max is not None:
            loaded = unload_strain(law, pc.p_max)
            # each step shortens the gap by its strain times the gap
            loose = math.log(max(JAMMING_FRACTION / start_packing_fraction(cfg.system), 1.0))
            compress = (loose / -math.log1p(-pc.loose_strain_step)
                        + loaded / pc.compress_strain_step)
        else:  # turned around at strain_max: no loose phase, and at most that strain back
            loaded = pc.strain_max
            compress = pc.strain_max / pc.compress_strain_step
        decompress = step_policy(pc, law.alpha).leg_steps(loaded, law.alpha)
        return cls(math.ceil(compress), math.ceil(decompress))

    def default_budget(self, direction: str) -> int:
        return math.ceil(DEFAULT_FACTOR * getattr(self, direction)) + DEFAULT_MARGIN


def step_budget(cfg, direction: str) -> int:
    """The step budget of a leg in ``direction`` ('compress' or 'decompress'):
    ``protocol.max_steps_per_leg``, or the default derived from the schedule."""
    if cfg.protocol.max_steps_per_leg is not None:
        return cfg.protocol.max_steps_per_leg
    return LegSteps.of(cfg).default_budget(direction)


def problems(cfg) -> list[str]:
    """What in ``cfg`` cannot work, each naming its keys and the fix (empty: nothing)."""
    out = []
    sysc, pc = cfg.system, cfg.protocol
    walls = sysc.wall_diameter if sysc.side_walls == "particles" else 0.0
    width, narrowest = scaled_box(sysc.n, sysc.box)[0], NARROWEST_BOX * LARGE_DIAMETER
    if width - walls < narrowest:
        out.append(
            f"system.box = {list(sysc.box)} with system.n = {sysc.n}: the box is scaled by "
            f"sqrt(n / 4000) to {width:.3g} wide, {max(width - walls, 0):.3g} between its "
            f"sides, narrower than {NARROWEST_BOX} large disks ({narrowest:g}); system.box "
            "is the box of N = 4000 "
            f"(the paper's [57.0, 102.0]): make it at least "
            f"{math.ceil((narrowest + walls) / math.sqrt(sysc.n / 4000.0))} wide")
    law = cfg.contact.law()
    if pc.p_max is not None:
        overlap = mean_overlap(law, pc.p_max)
        if overlap > cfg.integration.max_overlap:
            out.append(
                f"protocol.p_max = {pc.p_max:g}: the mean overlap there is about "
                f"{overlap:.2g} diameters (contact.kn = {law.kn:g}), beyond "
                f"integration.max_overlap = {cfg.integration.max_overlap:g}, where the run "
                "stops; lower p_max (P/P0 well below the overlap limit), or raise "
                "max_overlap (the default timestep shrinks with it)")
    budget = pc.max_steps_per_leg
    if budget is not None and not out:
        steps = LegSteps.of(cfg)
        need = max(steps.compress, steps.decompress)
        if budget < REFUSED_BELOW * need:
            out.append(
                f"protocol.max_steps_per_leg = {budget} is too small for the schedule: a "
                f"compression leg takes about {steps.compress} steps and a decompression leg "
                f"about {steps.decompress} (estimated from the strain steps, "
                f"decompress_step = '{pc.decompress_step}', p_max and p_floor); set at least "
                f"{need}, or leave it unset for the default, {DEFAULT_FACTOR:g} times the "
                f"estimate + {DEFAULT_MARGIN} ({steps.default_budget('compress')} and "
                f"{steps.default_budget('decompress')})")
    return out
