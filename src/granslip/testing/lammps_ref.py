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
           viscous_sphere: float = 0.0, cundall: tuple[float, float] | None = None,
           freeze_types=(), fix_freeze: bool = False, disc: bool = False, skin: float = 0.3,
           boundary: str = "p p", dump: str | None = None,
           dump_every: int | None = None) -> str:
    """A LAMMPS input for the same run as ``granslip md`` with the same options: the frozen
    types are left out of the integrator (and held by ``fix freeze`` with ``fix_freeze``);
    the damping fixes are defined in the order granslip applies them."""
    group = "all"
    lines = [
        "units lj", "atom_style sphere", "dimension 2", f"boundary {boundary} p",
        "comm_modify vel yes", "atom_modify map array", f"read_data {datafile}",
        f"pair_style {pair}", "pair_coeff * *", f"neighbor {skin} bin",
        "neigh_modify delay 0 every 1 check yes",
    ]
    if len(freeze_types):
        group = "mobile"
        lines += [f"group frozen type {' '.join(str(t) for t in freeze_types)}",
                  "group mobile subtract all frozen"]
        if fix_freeze:
            lines.append("fix hold frozen freeze")
    lines += [f"fix integrate {group} nve/sphere{' disc' if disc else ''}",
              "fix twod all enforce2d"]
    if viscous > 0:
        lines.append(f"fix damp {group} viscous {viscous!r}")
    if viscous_sphere > 0:
        lines.append(f"fix dampspin {group} viscous/sphere {viscous_sphere!r}")
    if cundall is not None:
        lines.append(f"fix local {group} damping/cundall {cundall[0]!r} {cundall[1]!r}")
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
