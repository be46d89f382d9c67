"""The DEM engine: state, neighbor search, contact laws, integrators, measurements."""

from granslip.engine.laws import ContactLaw
from granslip.engine.simulation import Simulation
from granslip.engine.state import DISK_INERTIA, SPHERE_INERTIA, Box, State

__all__ = ["Box", "ContactLaw", "DISK_INERTIA", "SPHERE_INERTIA", "Simulation", "State"]
