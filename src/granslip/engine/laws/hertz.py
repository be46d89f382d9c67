r"""Hertz–Mindlin: LAMMPS ``pair gran/hertz/history`` (``polyhertz``): both springs scaled by
:math:`p = \sqrt{\Delta R_{ij}}`, so :math:`F_n \propto \Delta^{3/2}` and the tangential
stiffness grows as :math:`\sqrt{\Delta}` (Mindlin's, without the slip annulus)."""

from __future__ import annotations

import math

import numpy as np

from granslip.engine.laws.base import ContactModel, register


class Hertz(ContactModel):
    name = "hertz"
    lammps_style = "gran/hertz/history"
    alpha = 1.5
    description = "Hertz-Mindlin, F_n ~ overlap^3/2 (gran/hertz/history)"

    @staticmethod
    def kernel_normal_factor(law, overlap, reff):
        return math.sqrt(overlap * reff)

    kernel_tangential_factor = kernel_normal_factor

    @staticmethod
    def kernel_normal_energy(law, overlap, reff):  # 2/5 kn sqrt(R) overlap^5/2
        return 0.4 * law.kn * overlap * overlap * math.sqrt(overlap * reff)

    def normal_factor(self, overlap, reff):
        return np.sqrt(overlap * reff)

    tangential_factor = normal_factor

    def normal_stiffness(self, kn, overlap, reff):
        return 1.5 * kn * np.sqrt(overlap * reff)

    def tangential_stiffening(self, overlap):
        return 0.5 / overlap


HERTZ = register(Hertz())
