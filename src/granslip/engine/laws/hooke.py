"""Hooke: LAMMPS ``pair gran/hooke/history``, linear springs (p_n = p_t = 1)."""

from __future__ import annotations

from granslip.engine.laws.base import ContactModel, as_array, register


class Hooke(ContactModel):
    name = "hooke"
    lammps_style = "gran/hooke/history"
    alpha = 1.0
    description = "linear springs, F_n ~ overlap (gran/hooke/history)"

    @staticmethod
    def kernel_normal_factor(law, overlap, reff):
        return 1.0

    kernel_tangential_factor = kernel_normal_factor

    @staticmethod
    def kernel_normal_energy(law, overlap, reff):
        return 0.5 * law.kn * overlap * overlap

    def normal_factor(self, overlap, reff):
        return as_array(1.0, overlap)

    tangential_factor = normal_factor

    def normal_stiffness(self, kn, overlap, reff):
        return as_array(kn, overlap)

    def tangential_stiffening(self, overlap):
        return as_array(0.0, overlap)


HOOKE = register(Hooke())
