"""A toy contact law, the whole of it in one file, as docs/extending.md walks through: a linear
normal spring with a tangential spring twice as stiff as Hooke's (p_n = 1, p_t = 2).
Importing this module registers it as model "toy-linear"."""

from granslip.engine.laws.base import ContactModel, as_array, register

RATIO = 2.0


class ToyLinear(ContactModel):
    name = "toy-linear"  # contact.model in a config
    lammps_style = ""  # e.g. "gran/hooke/history" where LAMMPS has the law
    alpha = 1.0  # F_n ~ overlap^alpha (the theory's exponents use it)
    description = "linear springs, the tangential one twice as stiff (a test's toy)"

    # compiled into the force kernel: p_n, p_t and the normal spring's potential
    @staticmethod
    def kernel_normal_factor(law, overlap, reff):
        return 1.0

    @staticmethod
    def kernel_tangential_factor(law, overlap, reff):
        return RATIO

    @staticmethod
    def kernel_normal_energy(law, overlap, reff):
        return 0.5 * law.kn * overlap * overlap

    # the same physics for Python: the event stepper's linearization, the timescales
    def normal_factor(self, overlap, reff):
        return as_array(1.0, overlap)

    def tangential_factor(self, overlap, reff):
        return as_array(RATIO, overlap)

    def normal_stiffness(self, kn, overlap, reff):  # dF_n / d(overlap)
        return as_array(kn, overlap)

    def tangential_stiffening(self, overlap):  # d ln p_t / d(overlap)
        return as_array(0.0, overlap)


TOY = register(ToyLinear())
