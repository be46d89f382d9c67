"""granslip: DEM of frictional 2D disk packings and of their decompression slip events.

Layout (one obvious place for each thing):

- ``granslip.engine``   state, neighbor search, contact laws, integrators, measurements
- ``granslip.protocol`` packing preparation, quasistatic compression/decompression, relaxation
- ``granslip.analysis`` fits, figures, the HTML report
- ``granslip.io``       LAMMPS data/dump files, snapshots, checkpoints, run directories
- ``granslip.config``   the validated TOML configuration and its presets
- ``granslip.cli``      the ``granslip`` command
"""

from granslip import _threads  # noqa: F401  (must run before numba is imported)

__version__ = "0.1.0"
