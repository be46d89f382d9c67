"""Run the same 2D granular system in LAMMPS (PyPI package ``lammps[mpi]``).

LAMMPS runs as a subprocess (``lmp`` beside the Python interpreter) with
``LD_LIBRARY_PATH=<venv>/lib`` so that it finds the MPI library of the ``mpich`` wheel.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path


def lmp_executable() -> str | None:
    here = Path(sys.executable).parent / "lmp"
    if here.exists():
        return str(here)
    return shutil.which("lmp")


def available() -> bool:
    return lmp_executable() is not None


def lammps_env() -> dict:
    env = dict(os.environ)
    lib = str(Path(sys.prefix) / "lib")
    env["LD_LIBRARY_PATH"] = lib + (":" + env["LD_LIBRARY_PATH"] if env.get(
        "LD_LIBRARY_PATH") else "")
    env.setdefault("OMP_NUM_THREADS", "1")
    return env


def script(datafile: str, pair: str, dt: float, steps: int, *, viscous: float = 0.0,
           disc: bool = False, skin: float = 0.3, boundary: str = "p p",
           dump: str | None = None, dump_every: int | None = None) -> str:
    lines = [
        "units lj", "atom_style sphere", "dimension 2", f"boundary {boundary} p",
        "comm_modify vel yes", "atom_modify map array", f"read_data {datafile}",
        f"pair_style {pair}", "pair_coeff * *", f"neighbor {skin} bin",
        "neigh_modify delay 0 every 1 check yes",
        f"fix integrate all nve/sphere{' disc' if disc else ''}", "fix twod all enforce2d",
    ]
    if viscous > 0:
        lines.append(f"fix damp all viscous {viscous!r}")
    lines.append(f"timestep {dt!r}")
    if dump:
        lines.append(f"dump d all custom {dump_every or steps} {dump} id type x y vx vy "
                     "omegaz fx fy tqz radius mass")
        lines.append("dump_modify d sort id format float %.17g")
    lines.append("thermo 0")
    lines.append(f"run {steps}")
    return "\n".join(lines) + "\n"


def run(workdir, input_text: str, ranks: int = 1, timeout: float = 600) -> str:
    """Run ``input_text`` in ``workdir``; returns LAMMPS' screen output."""
    workdir = Path(workdir)
    (workdir / "in.lmp").write_text(input_text)
    cmd = [lmp_executable(), "-in", "in.lmp", "-log", "none"]
    if ranks > 1:
        mpirun = str(Path(sys.executable).parent / "mpirun")
        cmd = [mpirun, "-np", str(ranks)] + cmd
    res = subprocess.run(cmd, cwd=workdir, env=lammps_env(), capture_output=True, text=True,
                         timeout=timeout)
    if res.returncode != 0:
        raise RuntimeError(f"LAMMPS failed ({res.returncode}):\n{res.stdout[-3000:]}\n"
                           f"{res.stderr[-3000:]}")
    return res.stdout
