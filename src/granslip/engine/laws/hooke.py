"""Hooke: LAMMPS ``pair gran/hooke/history``, linear springs (p_n = p_t = 1)."""

from __future__ import annotations

from numba.extending import overload

from granslip.engine.laws.base import (
    ContactModel,
    as_array,
    is_law,
    kernel_constants_type,
    normal_energy,
    normal_factor,
    register,
    tangential_factor,
)

HookeKernel = kernel_constants_type("HookeKernel", __file__)


class Hooke(ContactModel):
    name = "hooke"
    lammps_style = "gran/hooke/history"
    alpha = 1.0
    kernel_type = HookeKernel
    description = "linear springs, F_n ~ overlap (gran/hooke/history)"

    def normal_factor(self, overlap, reff):
        return as_array(1.0, overlap)

    tangential_factor = normal_factor

    def normal_stiffness(self, kn, overlap, reff):
        return as_array(kn, overlap)

    def tangential_stiffening(self, overlap):
        return as_array(0.0, overlap)


HOOKE = register(Hooke())


@overload(normal_factor, inline="always")
def _normal_factor(law, overlap, reff):
    if is_law(law, HookeKernel):
        return lambda law, overlap, reff: 1.0


@overload(tangential_factor, inline="always")
def _tangential_factor(law, overlap, reff):
    if is_law(law, HookeKernel):
        return lambda law, overlap, reff: 1.0


@overload(normal_energy, inline="always")
def _normal_energy(law, overlap, reff):
    if is_law(law, HookeKernel):
        return lambda law, overlap, reff: 0.5 * law.kn * overlap * overlap
