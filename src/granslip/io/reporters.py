"""What a run writes and shows of each quasistatic step: reporters (OpenMM's design).

The experiment builds one `StepReport` per step (its `StepRecord` and what writers need
besides) and hands it to every reporter attached to the seed's run, in order; the leg loop
knows none of them. Tables keep their rows until `flush`, which the run calls with each
checkpoint and when it stops.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from granslip.engine import measure
from granslip.io import lammps
from granslip.io.rundir import RunDir, Table
from granslip.protocol.record import (
    AVALANCHE_COLUMNS,
    CLUSTER_COLUMNS,
    COLUMNS,
    CORE_COLUMNS,
    StepRecord,
)


@dataclass(frozen=True)
class StepReport:
    """One step for the reporters: its record, its slip clusters, the simulation in the state
    the step ended in, the relaxation's diagnosis sentence (for a missed budget), and where
    the run stands (leg index, the leg's target pressure, force evaluations per second)."""

    record: StepRecord
    clusters: measure.SlipClusters
    sim: object
    diagnosis: str
    relax_timesteps: int
    leg_index: int
    p_target: float
    evaluations_per_s: float
    avalanche: object | None = None  # `protocol.avalanche.Avalanche` of a jump


def avalanche_snapshot(record: StepRecord) -> str:
    """The name of the snapshot of the avalanche of the step ``record``."""
    return f"avalanche_c{record.cycle}_{record.step:05d}"


class Reporter:
    def report(self, step: StepReport) -> None:
        raise NotImplementedError

    def flush(self) -> None:
        """Write what is buffered (before a checkpoint that counts it)."""


class TableReporter(Reporter):
    """A reporter that writes rows of ``COLUMNS`` into a buffered `Table` at ``path``."""

    COLUMNS: tuple = ()

    def __init__(self, path: Path):
        self.table = Table(path, self.COLUMNS)

    def flush(self) -> None:
        self.table.flush()


class StepTable(TableReporter):
    """``steps.csv``: one row per step."""

    COLUMNS = COLUMNS

    def report(self, step: StepReport) -> None:
        self.table.append(step.record.as_row())


class ClusterTable(TableReporter):
    """``clusters.csv``: one row per slip cluster of a decompression step; with ``write``
    false (``output.clusters``) the header only."""

    COLUMNS = CLUSTER_COLUMNS

    def __init__(self, path: Path, write: bool = True):
        super().__init__(path)
        self.write = write

    def report(self, step: StepReport) -> None:
        r, c = step.record, step.clusters
        if self.write and r.direction == "decompress" and len(c):
            self.table.append_columns(
                {"size": c.size, "particles": c.particles, "rg": c.rg, "x": c.centre[:, 0],
                 "y": c.centre[:, 1]},
                shared={"seed": r.seed, "cycle": r.cycle, "direction": r.direction,
                        "step": r.step, "pressure": r.pressure})


class AvalancheTable(TableReporter):
    """``avalanches.csv``: one row per avalanche (`granslip.protocol.avalanche`)."""

    COLUMNS = AVALANCHE_COLUMNS

    def report(self, step: StepReport) -> None:
        if step.avalanche is not None:
            r = step.record
            self.table.append({"seed": r.seed, "cycle": r.cycle, "step": r.step,
                               "pressure": r.pressure, "strain": r.strain,
                               "strain_step": r.strain_step, **step.avalanche.row,
                               "snapshot": avalanche_snapshot(r)})


class CoreTable(TableReporter):
    """``cores.csv``: one row per rearranging core of an avalanche
    (`granslip.protocol.avalanche.nonaffine_cores`)."""

    COLUMNS = CORE_COLUMNS

    def report(self, step: StepReport) -> None:
        a = step.avalanche
        if a is not None and len(a.cores["core"]):
            r = step.record
            self.table.append_columns(a.cores, shared={"seed": r.seed, "cycle": r.cycle,
                                                       "step": r.step, "pressure": r.pressure})


class Snapshots(Reporter):
    """Contact-resolved snapshots (LAMMPS ``dump custom`` and ``dump local``, which OVITO
    opens) of the steps whose record names one, and of every avalanche (with the particles'
    non-affine displacement)."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)

    def report(self, step: StepReport) -> None:
        if step.record.snapshot:
            write_snapshot(self.folder / step.record.snapshot, step.sim)
        if step.avalanche is not None:
            d = step.avalanche.nonaffine
            write_snapshot(self.folder / avalanche_snapshot(step.record), step.sim,
                           {"dxna": d[:, 0], "dyna": d[:, 1]})


def write_snapshot(stem: Path, sim, extra: dict | None = None) -> None:
    """The particles (with ``extra`` per-particle columns) and the contacts of ``sim``."""
    st = sim.state
    lammps.atomic_write_text(stem.with_suffix(".particles.dump"),
                             lammps.dump_custom_frame(st, extra))
    lammps.atomic_write_text(stem.with_suffix(".contacts.dump"),
                             lammps.dump_local_frame(st, measure.contacts(sim)))


class MissLog(Reporter):
    """A line in the run's log for every relaxation that missed its budget, with why."""

    def __init__(self, rd: RunDir):
        self.rd = rd

    def report(self, step: StepReport) -> None:
        r = step.record
        if r.miss_cause:
            self.rd.log(f"seed {r.seed} cycle {r.cycle} {r.direction} step {r.step}: "
                        f"relaxation did not converge in {step.relax_timesteps} timesteps "
                        f"(force residual {r.force_residual:.2g}, torque "
                        f"{r.torque_residual:.2g}): {step.diagnosis}")


class Progress(Reporter):
    """A line with the current step, speed and time left (on a terminal, in place), at most
    every ``interval`` seconds (default 0.2 s on a terminal, 1 s into a file): small steps
    come by the hundred per second."""

    def __init__(self, total_legs: int, stream=None, log=None, interval: float | None = None):
        self.total_legs = total_legs
        self.stream = stream if stream is not None else sys.stderr
        self.log = log
        self.t0 = time.perf_counter()
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.interval = interval if interval is not None else (0.2 if self.tty else 1.0)
        self._shown = -math.inf

    def report(self, step: StepReport) -> None:
        now = time.perf_counter()
        if now - self._shown < self.interval:
            return
        self._shown = now
        r = step.record
        frac_leg = min(r.pressure / step.p_target, 1.0) if step.p_target > 0 else 0.0
        if r.direction == "decompress":
            frac_leg = 1.0 - frac_leg
        done = (step.leg_index + 0.5 * frac_leg) / self.total_legs
        spent = now - self.t0
        eta = spent * (1 - done) / done if done > 0.01 else math.nan
        line = (f"seed {r.seed} cycle {r.cycle} {r.direction:>10} "
                f"step {r.step:4d}  P={r.pressure:.4g} phi={r.phi:.4f} "
                f"Z={r.z:.2f} slips={r.slips_contacts:5d}/{r.slips_onsets:5d} "
                f"relax={r.relax_steps:6d}{'' if r.converged else '*'} "
                f"{step.evaluations_per_s / 1e3:6.1f}k steps/s  left {fmt_time(eta)}")
        if self.tty:
            self.stream.write("\r" + line[:160].ljust(160))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def message(self, text: str) -> None:
        if self.tty:
            self.stream.write("\n")
        self.stream.write(text + "\n")
        self.stream.flush()
        if self.log:
            self.log(text)


def fmt_time(sec: float) -> str:
    if not math.isfinite(sec):
        return "?"
    sec = int(sec)
    return f"{sec // 3600}h{sec // 60 % 60:02d}m" if sec >= 3600 else f"{sec // 60}m{sec % 60:02d}s"
