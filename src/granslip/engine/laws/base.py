r"""What every contact law of the ``gran/*/history`` family shares, and the interface a law
implements.

A law of this family is the LAMMPS pair style's normal spring-dashpot and tangential
spring-dashpot with shear history and a Coulomb cap (`granslip.engine.contact`), scaled by two
factors of the overlap :math:`\Delta` and the effective radius :math:`R_{ij}`:

.. math:: F_n = p_n(\Delta, R_{ij})\,(k_n\Delta - m_{\rm eff}\gamma_n v_n), \qquad
   \mathbf F_t = -p_t(\Delta, R_{ij})\,(k_t\mathbf t + m_{\rm eff}\gamma_t\mathbf v_t)

(Hooke: :math:`p_n = p_t = 1`; Hertz–Mindlin: :math:`p_n = p_t = \sqrt{\Delta R_{ij}}`). A law
is one `ContactModel` in one file (`hooke.py`, `hertz.py`): its name and LAMMPS style, the
exponent :math:`\alpha` of :math:`F_n \propto \Delta^\alpha`, its compiled physics —
``kernel_normal_factor``, ``kernel_tangential_factor``, ``kernel_normal_energy``, plain
functions of (law constants, overlap, R) that the force kernel inlines for the law's own type
of kernel constants — and the same physics for Python: the stiffnesses the event stepper
linearizes with, the contact and damping times. `register` makes the law known to
`ContactLaw` and the config, and its compiled physics to the kernel.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba.extending import overload

from granslip.engine.laws import kernels


def kernel_constants_type(name: str, source_file: str) -> type:
    """A named tuple of the kernel's constants (`kernels.FIELDS`), a type of its own for each
    law: the compiled helpers are chosen by it. Its name is ``name`` and a digest of the law's
    ``source_file`` (pass ``__file__``), so that editing the law recompiles the kernels for
    it (`granslip.engine.laws.kernels`)."""
    digest = hashlib.sha1(Path(source_file).read_bytes()).hexdigest()[:12]
    return kernels.get(f"{name}_{digest}")


# Compiled helpers: the force kernel calls these with a law's kernel constants; `register`
# gives each law's type its implementation (`numba.extending.overload`, inlined).
def normal_factor(law, overlap, reff):
    """p_n: F_n = p_n (kn overlap - m_eff gamman v_n)."""
    raise NotImplementedError("compiled helper: a law's is registered with overload")


def tangential_factor(law, overlap, reff):
    """p_t: F_t = -p_t (kt t + m_eff gammat v_t); its value at zero overlap is the stiffness
    a spring keeps when its pair opens."""
    raise NotImplementedError("compiled helper: a law's is registered with overload")


def normal_energy(law, overlap, reff):
    """The potential of the normal spring, the integral of kn overlap p_n."""
    raise NotImplementedError("compiled helper: a law's is registered with overload")




class ContactModel:
    """A contact law: the scaling of a ``gran/*/history`` spring-dashpot (see the module).

    Subclasses set ``name``, ``lammps_style`` ("" for none), ``alpha`` and ``description``;
    write the compiled physics as static methods of (law, overlap, reff) that numba can
    compile (``law`` holds the kernel constants `kernels.FIELDS`), and the Python physics
    with numpy (arrays or floats)."""

    name: str
    lammps_style: str
    alpha: float
    description: str = ""
    kernel_type: type  # set by `register`

    # -- compiled, inlined into the force kernel --------------------------------------------
    @staticmethod
    def kernel_normal_factor(law, overlap, reff):
        """p_n: F_n = p_n (kn overlap - m_eff gamman v_n)."""
        raise NotImplementedError

    @staticmethod
    def kernel_tangential_factor(law, overlap, reff):
        """p_t: F_t = -p_t (kt t + m_eff gammat v_t); at zero overlap, the stiffness a
        spring keeps when its pair opens."""
        raise NotImplementedError

    @staticmethod
    def kernel_normal_energy(law, overlap, reff):
        """The potential of the normal spring, the integral of kn overlap p_n."""
        raise NotImplementedError

    # -- Python ------------------------------------------------------------------------------
    def normal_factor(self, overlap, reff):
        raise NotImplementedError

    def tangential_factor(self, overlap, reff):
        raise NotImplementedError

    def normal_stiffness(self, kn, overlap, reff):
        """dF_n / d(overlap) of the spring."""
        raise NotImplementedError

    def tangential_stiffening(self, overlap):
        """d ln p_t / d(overlap): how a stuck spring's force changes with the overlap."""
        raise NotImplementedError

    @property
    def loaded_when_opening(self) -> bool:
        """Whether a tangential spring still carries force when its pair opens (p_t(0) > 0):
        an opening is then a discontinuity of the force, an event of the event stepper."""
        return float(self.tangential_factor(0.0, 0.25)) > 0.0


MODELS: dict[str, ContactModel] = {}


def register(model: ContactModel) -> ContactModel:
    """Make ``model`` known by its name (to `ContactLaw`, the config and `from_lammps`) and
    its compiled physics to the force kernel: the helpers `normal_factor`,
    `tangential_factor` and `normal_energy` take, for the law's own type of kernel constants
    (`kernel_constants_type`), its ``kernel_*`` functions, inlined."""
    kind = type(model)
    model.kernel_type = kernel_constants_type(
        "".join(w.capitalize() for w in re.split(r"\W+", model.name)) + "Kernel",
        inspect.getfile(kind))
    for helper, impl in ((normal_factor, kind.kernel_normal_factor),
                         (tangential_factor, kind.kernel_tangential_factor),
                         (normal_energy, kind.kernel_normal_energy)):
        _implement(helper, model.kernel_type, impl)
    MODELS[model.name] = model
    return model


def _implement(helper, kernel_type, impl) -> None:
    def select(law, overlap, reff):
        if getattr(law, "instance_class", None) is kernel_type:
            return impl

    overload(helper, inline="always")(select)


@dataclass(frozen=True)
class ContactLaw:
    """Parameters of ``pair gran/{hooke,hertz}/history`` (same names and meaning) and the
    law (``model``, a registered `ContactModel`)."""

    model: str = "hertz"
    kn: float = 2.0e5
    kt: float | None = None
    gamman: float = 0.0
    gammat: float | None = None
    xmu: float = 0.5
    dampflag: int = 1
    limit_damping: bool = False

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"model: '{self.model}' is not a contact law; use "
                             + " or ".join(f"'{m}'" for m in MODELS))
        for name in ("kn", "kt", "gamman", "gammat", "xmu"):
            val = getattr(self, name)
            if val is not None and (not math.isfinite(val) or val < 0):
                raise ValueError(f"{name}: must be a finite number >= 0, got {val}")
        if self.kn <= 0:
            raise ValueError(f"kn: the normal stiffness must be positive, got {self.kn}")
        if self.dampflag not in (0, 1):
            raise ValueError(f"dampflag: must be 0 or 1, got {self.dampflag}")
        if self.xmu > 0 and self.kt_value <= 0:
            raise ValueError("kt: a frictional contact (xmu > 0) needs kt > 0")

    @property
    def contact_model(self) -> ContactModel:
        return MODELS[self.model]

    @property
    def kt_value(self) -> float:
        return 2.0 * self.kn / 7.0 if self.kt is None else float(self.kt)

    @property
    def gammat_value(self) -> float:
        if self.dampflag == 0:
            return 0.0
        return 0.5 * self.gamman if self.gammat is None else float(self.gammat)

    @property
    def alpha(self) -> float:
        """Exponent of the normal force, F_n ~ overlap^alpha."""
        return self.contact_model.alpha

    @property
    def p0(self) -> float:
        """Pressure scale P0 = kn a^(alpha-1) with a = 1 (`granslip.engine.contact`)."""
        return float(self.kn)

    def kernel(self):
        """The constants the compiled kernels take, as the law's own named tuple (built once
        per law: every force evaluation asks for it)."""
        return _kernel_constants(self)

    @classmethod
    def from_lammps(cls, text: str) -> ContactLaw:
        """Parse a LAMMPS pair_style line, e.g. ``gran/hertz/history 2e5 NULL 50 NULL 0.5 1``."""
        words = text.split()
        if words and words[0] == "pair_style":
            words = words[1:]
        styles = {m.lammps_style: m.name for m in MODELS.values() if m.lammps_style}
        if not words or words[0] not in styles:
            raise ValueError(f"pair style '{text}': supported are {', '.join(styles)}")
        args = words[1:]
        if len(args) not in (6, 7):
            raise ValueError(f"pair style '{text}': expected 'kn kt gamman gammat xmu dampflag "
                             "[limit_damping]'")
        if len(args) == 7 and args[6] != "limit_damping":
            raise ValueError(f"pair style '{text}': unknown keyword '{args[6]}'")

        def num(s):
            return None if s == "NULL" else float(s)

        return cls(model=styles[words[0]], kn=float(args[0]), kt=num(args[1]),
                   gamman=float(args[2]), gammat=num(args[3]), xmu=float(args[4]),
                   dampflag=int(args[5]), limit_damping=len(args) == 7)

    def to_lammps(self) -> str:
        style = self.contact_model.lammps_style
        if not style:
            raise ValueError(f"model: '{self.model}' has no LAMMPS pair style")

        def fmt(v):
            return "NULL" if v is None else repr(float(v))

        s = (f"{style} {self.kn!r} {fmt(self.kt)} {self.gamman!r} "
             f"{fmt(self.gammat)} {self.xmu!r} {self.dampflag}")
        return s + (" limit_damping" if self.limit_damping else "")


@functools.lru_cache(maxsize=64)
def _kernel_constants(law: ContactLaw):
    return law.contact_model.kernel_type(
        float(law.kn), law.kt_value, float(law.gamman), law.gammat_value, float(law.xmu),
        bool(law.limit_damping))


def as_array(value, like):
    """``value`` broadcast to the shape of ``like`` (numpy arrays or floats)."""
    return np.full_like(like, value) if isinstance(like, np.ndarray) else float(value)
