r"""Hertz–Mindlin: LAMMPS ``pair gran/hertz/history`` (``polyhertz``): both springs scaled by
:math:`p = \sqrt{\Delta R_{ij}}`, so :math:`F_n \propto \Delta^{3/2}` and the tangential
stiffness grows as :math:`\sqrt{\Delta}` (Mindlin's, without the slip annulus)."""

from __future__ import annotations

import math

import numpy as np
from numba.extending import overload

from granslip.engine.laws.base import (
    ContactModel,
    is_law,
    kernel_constants_type,
    normal_energy,
    normal_factor,
    register,
    tangential_factor,
)

HertzKernel = kernel_constants_type("HertzKernel", __file__)


class Hertz(ContactModel):
    name = "hertz"
    lammps_style = "gran/hertz/history"
    alpha = 1.5
    kernel_type = HertzKernel
    description = "Hertz-Mindlin, F_n ~ overlap^3/2 (gran/hertz/history)"

    def normal_factor(self, overlap, reff):
        return np.sqrt(overlap * reff)

    tangential_factor = normal_factor

    def normal_stiffness(self, kn, overlap, reff):
        return 1.5 * kn * np.sqrt(overlap * reff)

    def tangential_stiffening(self, overlap):
        return 0.5 / overlap


HERTZ = register(Hertz())


@overload(normal_factor, inline="always")
def _normal_factor(law, overlap, reff):
    if is_law(law, HertzKernel):
        return lambda law, overlap, reff: math.sqrt(overlap * reff)


@overload(tangential_factor, inline="always")
def _tangential_factor(law, overlap, reff):
    if is_law(law, HertzKernel):
        return lambda law, overlap, reff: math.sqrt(overlap * reff)


@overload(normal_energy, inline="always")
def _normal_energy(law, overlap, reff):
    if is_law(law, HertzKernel):
        # 2/5 kn sqrt(R) overlap^5/2
        return lambda law, overlap, reff: (0.4 * law.kn * overlap * overlap
                                           * math.sqrt(overlap * reff))
