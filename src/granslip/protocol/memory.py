"""What a run needs in memory, estimated before anything is allocated, and the refusal of a
run this machine cannot hold."""

from __future__ import annotations

import os
from pathlib import Path

from granslip.protocol.packing import scaled_box

# Memory of one packing, per particle (wall particles included), in bytes: the state's
# arrays (128), their copy kept to undo an overshooting compression step, and per neighbor
# pair (up to 4 per particle in a dense packing with the default skin) the contact history
# and its transfer copy at a rebuild (2 x 61), the per-run pair constants (16), and the
# transient arrays of a measurement (~150) and of a contact snapshot's text (~250), plus the
# text of a particle snapshot (~250). Measured: 1.4 kB per particle at 2.2 pairs per particle
# (tracemalloc, N = 4000 and 16000, loose packings); this model gives 1.7 kB there.
BYTES_PER_PARTICLE = 2 * 128 + 4 * (2 * 61 + 16 + 150 + 250) + 250
BYTES_PER_THREAD_PARTICLE = 24  # per-thread force buffers
BYTES_FIXED = 300 * 2**20  # the interpreter, numpy, numba, matplotlib


def memory_estimate(cfg) -> dict:
    """Bytes one packing of ``cfg`` needs (see BYTES_PER_PARTICLE), as a dict with the
    particle count."""
    sc = cfg.system
    width, height = scaled_box(sc.n, sc.box)
    spacing = sc.wall_spacing * sc.wall_diameter
    walls = 2 * width / spacing
    if sc.side_walls == "particles":
        walls += 2 * 1.2 * height / spacing
    particles = sc.n + int(walls)
    per = BYTES_PER_PARTICLE + BYTES_PER_THREAD_PARTICLE * cfg.integration.threads
    return {"particles": particles, "bytes": BYTES_FIXED + particles * per}


def available_memory() -> int | None:
    """Memory available to new work (Linux MemAvailable), or None where unknown."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(cfg, workers: int) -> None:
    """Refuse, before anything is allocated or written, a run this machine cannot hold."""
    est = memory_estimate(cfg)
    need = est["bytes"] * workers
    have = available_memory()
    if have is not None and need > have:
        raise MemoryError(
            f"system.n = {cfg.system.n}: {workers} "
            f"{'packing' if workers == 1 else 'packings at once'} of {est['particles']} particles "
            f"{'needs' if workers == 1 else 'need'} about {need / 2**30:.3g} GiB (state, "
            "neighbor list and contact history, "
            f"measurement and snapshot buffers), but {have / 2**30:.3g} GiB are available; "
            "lower system.n, or run fewer seeds at once (--workers)")
