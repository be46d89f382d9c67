"""What the avalanches' snapshots show (`granslip.protocol.avalanche`): the largest avalanche
of a run with its particles' non-affine displacement, and the rearranging cores of a run
recorded before ``cores.csv`` existed."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from granslip.io import lammps
from granslip.io.rundir import RunDir, Table, read_table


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
    snap = (run_dir / "seeds" / f"seed_{int(row['seed'])}" / "snapshots"
            / f"{row['snapshot']}.particles.dump")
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
        snap = (run_dir / "seeds" / f"seed_{int(aval['seed'][k])}" / "snapshots"
                / f"{aval['snapshot'][k]}.particles.dump")
        part = lammps.read_dump(snap)[0]
        free = part["type"] < 3  # wall particles are types 3 and up
        (x0, x1) = part["bounds"][0]
        width = x1 - x0 if cfg.system.side_walls == "periodic" else None
        cores = nonaffine_cores(np.column_stack([part["x"], part["y"]]), part["radius"],
                                np.column_stack([part["dxna"], part["dyna"]]),
                                cfg.slips.core_threshold, cfg.slips.core_disks, width, free)
        n = len(cores)
        table.append_columns(
            {"core": np.arange(n), "disks": cores.disks, "rg": cores.rg, "d2min": cores.d2min,
             "max_nonaffine": cores.peak, "x": cores.centre[:, 0], "y": cores.centre[:, 1],
             "p_start": np.full(n, aval["p_start"][k]),
             "jump_size": np.full(n, aval["jump_size"][k])},
            shared={"seed": int(aval["seed"][k]), "cycle": int(aval["cycle"][k]),
                    "step": int(aval["step"][k]), "pressure": float(aval["pressure"][k])})
        written += n
    table.flush()
    return written
