"""Threading defaults, set before numba is first imported.

numba's OpenMP layer lets idle worker threads spin (``OMP_WAIT_POLICY=ACTIVE`` behaviour of
GNU OpenMP). When another process holds a core, the spinning worker and the busy core fight
and a parallel region can become tens of times slower than one thread. With a passive wait
policy and no spin count, a waiting thread sleeps at once, so a loaded machine degrades to
single-thread speed instead. The user's own settings always win (``setdefault``).
"""

import os

os.environ.setdefault("NUMBA_THREADING_LAYER", "omp")
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
os.environ.setdefault("GOMP_SPINCOUNT", "0")
