r"""Measurements of a packing, as arrays (freud style: ``compute()``, then read properties).

Conventions
-----------
* Stress: :math:`\sigma_{\alpha\beta} = \frac1V\sum_{c} r^\alpha_{ij} F^\beta_{ij}` over
  touching contacts c = (i, j), each once, with :math:`\mathbf r_{ij} = \mathbf x_i -
  (\mathbf x_j + \text{image shift})` the branch vector (the periodic image actually in contact)
  and :math:`\mathbf F_{ij}` the contact force on i (normal + tangential, damping included).
  This equals the paper's :math:`\frac1{2V}\sum_{j\ne i}`. Contacts of free particles with
  wall particles are included with their full branch vector, so that the stress is the one the
  walls carry. Positive pressure is compressive.
* :math:`P = \mathrm{tr}\,\sigma / d` with d = 2; in 2D a pressure is a force per length.
* V: the region the caller names (for walls, the area between the wall centre lines minus
  half a wall-particle diameter, see `granslip.protocol.packing`); default the box area.
* Coordination: contacts of free particles (free-free counted for both, free-wall for the
  free one). Rattlers (free particles with fewer than ``rattler_contacts`` contacts, removed
  recursively) are reported separately: ``z`` is over non-rattlers.
* Mobilized contact: :math:`|F_t| \ge \mu F_n (1-\varepsilon)`.
"""

from granslip.engine.measure.clusters import (  # noqa: F401
    SlipClusters,
    slip_clusters,
)
from granslip.engine.measure.contacts import (  # noqa: F401
    Contacts,
    branch_vector,
    contacts,
    contacts_and_forces,
    largest_overlap,
    max_pair_overlap,
    pair_overlaps,
)
from granslip.engine.measure.energy import (  # noqa: F401
    elastic_energies,
    elastic_energy,
)
from granslip.engine.measure.equilibrium import (  # noqa: F401
    Equilibrium,
    equilibrium,
    kinetic_energy,
    mean_contact_force,
    residuals,
    step_residuals,
    worst_particle,
)
from granslip.engine.measure.packing import (  # noqa: F401
    Packing,
    coordination,
    packing,
    packing_fraction,
    pressure,
    stress_tensor,
    wall_forces,
)
from granslip.engine.sums import (  # noqa: F401
    pairwise_sum,
)

__all__ = [
    "Contacts",
    "Equilibrium",
    "Packing",
    "SlipClusters",
    "branch_vector",
    "contacts",
    "contacts_and_forces",
    "coordination",
    "elastic_energies",
    "elastic_energy",
    "equilibrium",
    "kinetic_energy",
    "largest_overlap",
    "max_pair_overlap",
    "mean_contact_force",
    "packing",
    "packing_fraction",
    "pair_overlaps",
    "pairwise_sum",
    "pressure",
    "residuals",
    "slip_clusters",
    "step_residuals",
    "stress_tensor",
    "wall_forces",
    "worst_particle",
]
