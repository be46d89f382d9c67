"""What the avalanches' snapshots show (`granslip.protocol.avalanche`): the largest avalanche
of a run with its particles' non-affine displacement, and the rearranging cores of a run
recorded before ``cores.csv`` existed."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from granslip.io import lammps
from granslip.io.rundir import RunDir, Table, read_table


def _particles(run_dir: Path, seed, snapshot: str) -> Path:
    """The particles' file of an avalanche's snapshot."""
    return RunDir(run_dir).seed_dir(int(seed)) / "snapshots" / f"{snapshot}.particles.dump"


def core_size(row: dict):
    """An avalanche's size: its participation number (tables before it: the disks moved);
    of a table, the column."""
    return row["participation"] if "participation" in row else row["grains"]


def largest_avalanche(run_dir, discard_cycles: int) -> tuple[dict, dict] | None:
    """The largest avalanche (`core_size`) of the measured legs of ``run_dir``: its row
    of ``avalanches.csv`` and its snapshot's particles (`lammps.read_dump`, with the
    non-affine displacement); None where there is none (or its snapshot is missing: runs
    before granslip 0.3 wrote none)."""
    path = run_dir / "avalanches.csv"
    table = read_table(path) if path.exists() else {}
    if not table or "snapshot" not in table:
        return None
    measured = np.flatnonzero(table["cycle"] >= discard_cycles)
    if not len(measured):
        return None
    k = int(measured[np.argmax(core_size(table)[measured])])
    row = {c: v[k] for c, v in table.items()}
    snap = _particles(run_dir, row["seed"], row["snapshot"])
    if not snap.exists():
        return None
    return row, lammps.read_dump(snap)[0]


def write_cores_from_snapshots(run_dir) -> int:
    """Write ``cores.csv`` for a run (or a sweep point) whose avalanches were recorded before
    the table existed (granslip 0.3 before the cores), from each avalanche's snapshot with
    the run's ``slips.core_threshold`` and ``core_disks`` (what the run would have written:
    it measures the cores at the step's end, as the snapshot shows it); returns the cores
    written. An existing ``cores.csv`` is left as it is (FileExistsError)."""
    from granslip import config as config_mod
    from granslip.protocol.avalanche import nonaffine_cores
    from granslip.protocol.record import CORE_COLUMNS

    run_dir = Path(run_dir)
    out = run_dir / "cores.csv"
    if out.exists():
        raise FileExistsError(f"{out} exists: remove it to compute the cores again")
    cfg = config_mod.load(RunDir(run_dir).config_path)
    aval = read_table(run_dir / "avalanches.csv")
    if aval and "snapshot" not in aval:
        raise ValueError(f"{run_dir / 'avalanches.csv'} names no snapshots (a run before "
                         "granslip 0.3 wrote none): its cores cannot be computed")
    table = Table(out, CORE_COLUMNS)
    written = 0
    for k in range(len(aval.get("step", []))):
        part = lammps.read_dump(_particles(run_dir, aval["seed"][k], aval["snapshot"][k]))[0]
        free = part["type"] < 3  # wall particles are types 3 and up
        (x0, x1) = part["bounds"][0]
        width = x1 - x0 if cfg.system.side_walls == "periodic" else None
        cores = nonaffine_cores(np.column_stack([part["x"], part["y"]]), part["radius"],
                                np.column_stack([part["dxna"], part["dyna"]]),
                                cfg.slips.core_threshold, cfg.slips.core_disks, width, free)
        table.append_columns(
            cores.columns(aval["p_start"][k], aval["jump_size"][k]),
            shared={"seed": int(aval["seed"][k]), "cycle": int(aval["cycle"][k]),
                    "step": int(aval["step"][k]), "pressure": float(aval["pressure"][k])})
        written += len(cores)
    table.flush()
    return written
