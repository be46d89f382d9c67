"""A toy contact law, the whole of it in one file, as docs/extending.md walks through: a linear
normal spring with a tangential spring twice as stiff as Hooke's (p_n = 1, p_t = 2).
Importing this module registers it as model "toy-linear"."""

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

RATIO = 2.0
ToyKernel = kernel_constants_type("ToyKernel", __file__)


class ToyLinear(ContactModel):
    name = "toy-linear"
    lammps_style = ""  # no LAMMPS pair style
    alpha = 1.0
    kernel_type = ToyKernel
    description = "linear springs, the tangential one twice as stiff (a test's toy)"

    def normal_factor(self, overlap, reff):
        return as_array(1.0, overlap)

    def tangential_factor(self, overlap, reff):
        return as_array(RATIO, overlap)

    def normal_stiffness(self, kn, overlap, reff):
        return as_array(kn, overlap)

    def tangential_stiffening(self, overlap):
        return as_array(0.0, overlap)


TOY = register(ToyLinear())


@overload(normal_factor, inline="always")
def _normal_factor(law, overlap, reff):
    if is_law(law, ToyKernel):
        return lambda law, overlap, reff: 1.0


@overload(tangential_factor, inline="always")
def _tangential_factor(law, overlap, reff):
    if is_law(law, ToyKernel):
        return lambda law, overlap, reff: RATIO


@overload(normal_energy, inline="always")
def _normal_energy(law, overlap, reff):
    if is_law(law, ToyKernel):
        return lambda law, overlap, reff: 0.5 * law.kn * overlap * overlap
