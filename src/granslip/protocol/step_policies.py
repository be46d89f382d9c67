r"""How large the next decompression step is: one small policy per ``protocol.decompress_step``.

A policy reads the leg's history (`LegHistory`: the steps so far and the states they reached)
and says the strain of the next step. It holds no state of its own, so a resumed run chooses
the same steps.

* `UniformStrain` (``"strain"``, the paper's protocol): the same strain every step (times
  ``refine_factor`` below ``refine_below`` Pmax). A uniform step removes a growing fraction of
  every overlap as P falls, so at low pressure nearly every contact slides in every step.
* `OverlapFraction` (``"overlap"``): the step that lowers the total overlap of the
  load-bearing contacts it starts from by the fraction :math:`\eta` (``step_fraction``),
  :math:`\Delta\varepsilon = \eta / r` with :math:`r` the relative overlap change per unit
  strain measured over the previous steps (the median of the last three, so that one
  rearrangement does not skew the next step; with ``rate_window = "smooth"``, of those of
  them that were not jumps, whose change is a rearrangement's; the first step: the affine
  estimate :math:`\sum r_y^2/r \,/ \sum\delta` of the contacts). Measured on the step's
  own contacts, the change does not jump when a weak contact opens. Every step is then the
  same relative perturbation of the contact network, at every pressure.
* `PressureFraction` (``"pressure"``): the same with :math:`\Delta P/P = \eta` (first step:
  :math:`d\ln P/d\varepsilon \approx \alpha\, d\ln\delta/d\varepsilon`, F_n ∝ δ^α).
* `PressureDrop` (``"pressure_drop"``): uniform pressure steps, the same
  :math:`\Delta P = \eta P_{turn}` every step, from the median of the last three measured
  :math:`dP/d\varepsilon`, carried to the next step's pressure as
  :math:`P^{(\alpha-1)/\alpha}` (first step: :math:`\alpha P_{turn}` times the affine
  estimate of the relative overlap rate). A leg then takes about 1/η steps whatever the law, and the
  cumulative count of a leg weighs every pressure interval alike.

A predicted step is held within a factor 2 of the previous one (the previous smooth one with
``rate_window = "smooth"``: a jump's strain is its refinement's) and within
``[min_strain_step, max_strain_step]``. A step that changes its quantity by more than
(1 + ``step_fraction_band``) :math:`\eta` is undone and redone at half the strain
(`StepPolicy.accepts`), at most ``jump_refinements`` times; one that still does holds a
discontinuity in strain (an avalanche that no smaller step splits) and is kept, marked as a
jump in the step table.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field

import numpy as np

# How many of the latest steps a policy reads (`LegHistory.rate`: the median of three).
WINDOW = 3


@dataclass
class LegHistory:
    """What the step policies read: the leg's turnaround pressure, the affine estimate of
    the relative overlap rate of its first state, and for the latest `WINDOW` steps the
    strain applied, the measured relative overlap change of the contacts it started from
    (`StepStart`), the pressure reached and whether it was kept as a jump, with the pressure
    before the first of them (``p_before``). A bounded window, so that keeping it (and saving
    it in every checkpoint) costs the same at step 10 and at step 10^5; ``steps`` counts every
    step recorded. JSON-able, so it travels in the checkpoint."""

    p_turn: float
    affine_overlap_rate: float
    strain_steps: list[float] = field(default_factory=list)
    overlap_change: list[float] = field(default_factory=list)
    pressure: list[float] = field(default_factory=list)
    p_before: float | None = None  # the pressure before pressure[0] (None: p_turn)
    steps: int = 0
    jumps: list[int] = field(default_factory=list)  # 1: the step was kept as a jump

    def __post_init__(self) -> None:
        self.jumps = [0] * (len(self.pressure) - len(self.jumps)) + self.jumps  # 0.2's had none
        self._trim()

    def record(self, strain_step: float, overlap_change: float, pressure: float,
               jump: bool = False) -> None:
        self.strain_steps.append(float(strain_step))
        self.overlap_change.append(float(overlap_change))
        self.pressure.append(float(pressure))
        self.jumps.append(int(jump))
        self.steps += 1
        self._trim()

    def _trim(self) -> None:
        extra = len(self.pressure) - WINDOW
        if extra > 0:
            self.p_before = self.pressure[extra - 1]
            del self.strain_steps[:extra], self.overlap_change[:extra], self.pressure[:extra]
            del self.jumps[:extra]

    def _read(self, smooth: bool) -> list[int]:
        """The window's steps a rate reads: all, or with ``smooth`` those not kept as
        jumps (all where every one was)."""
        every = list(range(len(self.pressure)))
        if smooth:
            return [k for k in every if not self.jumps[k]] or every
        return every

    def last_strain(self, smooth: bool = False) -> float | None:
        """The strain of the latest step (with ``smooth``: of the latest not a jump)."""
        read = self._read(smooth)
        return self.strain_steps[read[-1]] if read else None

    @property
    def p_last(self) -> float:
        return self.pressure[-1] if self.pressure else self.p_turn

    def pressure_change(self, p: float) -> float:
        """Relative fall of the pressure from the last state to ``p``."""
        return (self.p_last - p) / self.p_last if self.p_last else 0.0

    def pressure_drops(self) -> list[float]:
        """The pressure each recorded step took off, P_before - P_after."""
        first = self.p_turn if self.p_before is None else self.p_before
        before = [first] + self.pressure[:-1]
        return [b - a for b, a in zip(before, self.pressure)]

    def pressure_changes(self) -> list[float]:
        first = self.p_turn if self.p_before is None else self.p_before
        before = [first] + self.pressure[:-1]
        return [(b - a) / b if b else 0.0 for b, a in zip(before, self.pressure)]

    def rate(self, changes: list[float], smooth: bool = False) -> float | None:
        """The change per unit strain: the median over the window's steps (with ``smooth``:
        those not kept as jumps, `_read`) of those that changed it the right way, or None."""
        rates = [changes[k] / self.strain_steps[k] for k in self._read(smooth) if changes[k] > 0]
        # statistics.median of a few floats: numpy's value, without its overhead per step
        return float(statistics.median(rates)) if rates else None

    def to_json(self) -> dict:
        return {"p_turn": self.p_turn, "affine_overlap_rate": self.affine_overlap_rate,
                "strain_steps": list(self.strain_steps),
                "overlap_change": list(self.overlap_change), "pressure": list(self.pressure),
                "p_before": self.p_before, "steps": self.steps, "jumps": list(self.jumps)}

    @classmethod
    def from_json(cls, data: dict) -> LegHistory:
        """From `to_json`, or from a granslip 0.2 cursor, which held the whole leg (cut to
        the window here)."""
        data = dict(data)
        data.setdefault("steps", len(data["pressure"]))
        return cls(**data)


class StepPolicy:
    """The strain of the next step (a positive magnitude) from the leg's history."""

    def __init__(self, pc):
        self.pc = pc
        self.smooth = pc.rate_window == "smooth"

    def next_strain(self, history: LegHistory) -> float:
        raise NotImplementedError

    def accepts(self, history: LegHistory, meas: dict) -> bool:
        """Whether the step that reached ``meas`` stayed within the band (uniform strain
        steps always do)."""
        return True

    def leg_steps(self, unload_strain: float | None, alpha: float) -> float:
        """About how many steps a leg takes from the turnaround down to P = p_floor P_turn,
        where the affine strain ``unload_strain`` (None: unknown) would unload every contact
        and the overlaps vanish as the strain left (P as its power ``alpha``): the schedule's
        own count, at least the strain over ``max_strain_step``."""
        bound = unload_strain / self.pc.max_strain_step if unload_strain else 0.0
        return max(self._leg_steps(unload_strain, alpha), bound)

    def _leg_steps(self, unload_strain: float | None, alpha: float) -> float:
        raise NotImplementedError

    def _bounded(self, strain: float, history: LegHistory) -> float:
        last = history.last_strain(self.smooth)
        if last is not None:
            strain = min(max(strain, 0.5 * last), 2.0 * last)
        return min(max(strain, self.pc.min_strain_step), self.pc.max_strain_step)

    @property
    def _limit(self) -> float:
        return (1.0 + self.pc.step_fraction_band) * self.pc.step_fraction


class UniformStrain(StepPolicy):
    def next_strain(self, history: LegHistory) -> float:
        step = self.pc.decompress_strain_step
        if history.p_last < self.pc.refine_below * history.p_turn:
            step *= self.pc.refine_factor
        return step

    def _leg_steps(self, unload_strain: float | None, alpha: float) -> float:
        pc = self.pc
        # P / P_turn = (strain left / unload_strain)^alpha
        left = [f ** (1.0 / alpha) for f in (1.0, max(pc.refine_below, pc.p_floor), pc.p_floor)]
        return (unload_strain or 0.0) / pc.decompress_strain_step * (
            left[0] - left[1] + (left[1] - left[2]) / pc.refine_factor)


def _drift(eta: float) -> float:
    """The median of the last three rates is about two steps old, and on the way to
    unjamming the relative rate grows by 1/(1 - eta) per step (overlap and pressure vanish
    as powers of the strain left, so d ln/d strain = const / (strain left)): the correction
    of a measured rate to the next step's."""
    return 1.0 / (1.0 - eta) ** 2


class OverlapFraction(StepPolicy):
    def next_strain(self, history: LegHistory) -> float:
        eta = self.pc.step_fraction
        rate = history.rate(history.overlap_change, self.smooth)
        rate = rate * _drift(eta) if rate else history.affine_overlap_rate
        return self._bounded(eta / rate, history)

    def accepts(self, history: LegHistory, meas: dict) -> bool:
        return meas["overlap_change"] <= self._limit

    def _leg_steps(self, unload_strain: float | None, alpha: float) -> float:
        # the overlaps fall by (1 - eta) a step, to p_floor^(1/alpha)
        return math.log(self.pc.p_floor) / (alpha * math.log1p(-self.pc.step_fraction))


class PressureFraction(StepPolicy):
    def __init__(self, pc, alpha: float):
        super().__init__(pc)
        self.alpha = alpha

    def next_strain(self, history: LegHistory) -> float:
        eta = self.pc.step_fraction
        rate = history.rate(history.pressure_changes(), self.smooth)
        # first step: the affine estimate, dlnP = alpha dln(delta)
        rate = rate * _drift(eta) if rate else self.alpha * history.affine_overlap_rate
        return self._bounded(eta / rate, history)

    def accepts(self, history: LegHistory, meas: dict) -> bool:
        return history.pressure_change(meas["pressure"]) <= self._limit

    def _leg_steps(self, unload_strain: float | None, alpha: float) -> float:
        return math.log(self.pc.p_floor) / math.log1p(-self.pc.step_fraction)


class PressureDrop(StepPolicy):
    def __init__(self, pc, alpha: float):
        super().__init__(pc)
        self.alpha = alpha

    def next_strain(self, history: LegHistory) -> float:
        target = self.pc.step_fraction * history.p_turn
        rate = history.rate(history.pressure_drops(), self.smooth)
        if rate:
            rate *= self._drift(history, target)
        else:  # first step: dP/d strain = alpha P d ln(delta)/d strain, at the turnaround
            rate = self.alpha * history.affine_overlap_rate * history.p_turn
        return self._bounded(target / rate, history)

    def _drift(self, history: LegHistory, target: float) -> float:
        """dP/d strain falls with P towards unjamming (P ~ delta^alpha and delta ~ the
        strain left, so dP/d strain ~ P^((alpha - 1)/alpha)): the measured rate, of the
        window's mean pressure, corrected to the pressure of the next step."""
        drops = history.pressure_drops()
        mid = np.mean([p + 0.5 * d for p, d in zip(history.pressure, drops)])
        p_last = history.p_last
        nxt = max(p_last - 0.5 * target, 0.25 * p_last)
        return (nxt / mid) ** ((self.alpha - 1.0) / self.alpha) if mid > 0 else 1.0

    def accepts(self, history: LegHistory, meas: dict) -> bool:
        return history.p_last - meas["pressure"] <= self._limit * history.p_turn

    def _leg_steps(self, unload_strain: float | None, alpha: float) -> float:
        return (1.0 - self.pc.p_floor) / self.pc.step_fraction


def step_policy(pc, alpha: float) -> StepPolicy:
    """The policy of ``protocol.decompress_step`` (``alpha``: exponent of F_n ∝ δ^α)."""
    if pc.decompress_step == "overlap":
        return OverlapFraction(pc)
    if pc.decompress_step == "pressure":
        return PressureFraction(pc, alpha)
    if pc.decompress_step == "pressure_drop":
        return PressureDrop(pc, alpha)
    return UniformStrain(pc)
