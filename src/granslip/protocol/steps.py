r"""How large the next decompression step is: one small policy per ``protocol.decompress_step``.

A policy reads the leg's history (`LegHistory`: the steps so far and the states they reached)
and says the strain of the next step. It holds no state of its own, so a resumed run chooses
the same steps.

* `UniformStrain` (``"strain"``, the paper's protocol): the same strain every step (times
  ``refine_factor`` below ``refine_below`` Pmax). A uniform step removes a growing fraction of
  every overlap as P falls, so at low pressure nearly every contact slides in every step.
* `OverlapFraction` (``"overlap"``): the step that lowers the mean overlap of the load-bearing
  contacts by the fraction :math:`\eta` (``step_fraction``), :math:`\Delta\varepsilon =
  \eta\,\langle\delta\rangle / |d\langle\delta\rangle/d\varepsilon|`, with the rate measured
  over the previous step (the first step: the affine estimate
  :math:`d\langle\delta\rangle/d\varepsilon = \langle r_y^2/r\rangle` of the contacts). Every
  step is then the same relative perturbation of the contact network, at every pressure.
* `PressureFraction` (``"pressure"``): the same with :math:`\Delta P/P = \eta` (first step:
  :math:`d\ln P/d\varepsilon \approx \alpha\, d\ln\langle\delta\rangle/d\varepsilon`, F_n ∝
  δ^α).

A predicted step is held within a factor 2 of the previous one (a noisy rate near a
rearrangement must not produce a wild step) and within ``[min_strain_step, max_strain_step]``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field


@dataclass
class LegHistory:
    """What the step policies read: the leg's turnaround pressure, the affine overlap rate of
    its first state, and per state (index 0: the turnaround) the mean overlap of the
    load-bearing contacts, the pressure, and the strain of the step that led there. JSON-able,
    so it travels in the checkpoint."""

    p_turn: float
    affine_overlap_rate: float
    mean_overlap: list[float] = field(default_factory=list)
    pressure: list[float] = field(default_factory=list)
    strain_steps: list[float] = field(default_factory=list)

    def record(self, strain_step: float, mean_overlap: float, pressure: float) -> None:
        self.strain_steps.append(float(strain_step))
        self.mean_overlap.append(float(mean_overlap))
        self.pressure.append(float(pressure))

    def last_rate(self, values: list[float]) -> float | None:
        """-d(value)/d(strain) over the last step (decompression lowers it), or None."""
        if len(values) < 2 or not self.strain_steps:
            return None
        rate = (values[-2] - values[-1]) / self.strain_steps[-1]
        return rate if rate > 0 else None

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict) -> LegHistory:
        return cls(**data)


class StepPolicy:
    """The strain of the next step (a positive magnitude) from the leg's history."""

    def __init__(self, pc):
        self.pc = pc

    def next_strain(self, history: LegHistory) -> float:
        raise NotImplementedError

    def _bounded(self, strain: float, history: LegHistory) -> float:
        if history.strain_steps:
            last = history.strain_steps[-1]
            strain = min(max(strain, 0.5 * last), 2.0 * last)
        return min(max(strain, self.pc.min_strain_step), self.pc.max_strain_step)


class UniformStrain(StepPolicy):
    def next_strain(self, history: LegHistory) -> float:
        step = self.pc.decompress_strain_step
        if history.pressure and history.pressure[-1] < self.pc.refine_below * history.p_turn:
            step *= self.pc.refine_factor
        return step


class OverlapFraction(StepPolicy):
    def next_strain(self, history: LegHistory) -> float:
        rate = history.last_rate(history.mean_overlap) or history.affine_overlap_rate
        return self._bounded(self.pc.step_fraction * history.mean_overlap[-1] / rate, history)


class PressureFraction(StepPolicy):
    def __init__(self, pc, alpha: float):
        super().__init__(pc)
        self.alpha = alpha

    def next_strain(self, history: LegHistory) -> float:
        rate = history.last_rate(history.pressure)
        if rate is None:  # affine estimate: dlnP = alpha dln<delta>
            rate = (self.alpha * history.affine_overlap_rate / history.mean_overlap[-1]
                    * history.pressure[-1])
        return self._bounded(self.pc.step_fraction * history.pressure[-1] / rate, history)


def step_policy(pc, alpha: float) -> StepPolicy:
    """The policy of ``protocol.decompress_step`` (``alpha``: exponent of F_n ∝ δ^α)."""
    if pc.decompress_step == "overlap":
        return OverlapFraction(pc)
    if pc.decompress_step == "pressure":
        return PressureFraction(pc, alpha)
    return UniformStrain(pc)
