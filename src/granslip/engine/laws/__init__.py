"""Contact laws: one `ContactModel` per file, registered by importing it (see `base`)."""

from granslip.engine.laws import hertz, hooke  # noqa: F401  (register the laws)
from granslip.engine.laws.base import MODELS, ContactLaw, ContactModel, register

__all__ = ["MODELS", "ContactLaw", "ContactModel", "register"]
