"""The paper's experiment for a whole config: every seed's cycles, resumable.

`run_seed` (a `SeedRun`) is the unit of work: one packing (one seed) through all its cycles,
with its own table, snapshots and checkpoint in its own folder. It takes only picklable
arguments, so a process pool or a Dask worker can run it; `run` runs the seeds of a config
and joins their tables.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
from pathlib import Path

from granslip import config as config_mod
from granslip._workers import run_tasks
from granslip.engine import measure
from granslip.engine.simulation import Simulation
from granslip.engine.state import DISK_INERTIA, SPHERE_INERTIA, State
from granslip.io import lammps
from granslip.io.reporters import (
    AvalancheTable,
    ClusterTable,
    CoreTable,
    MissLog,
    Progress,
    Reporter,
    Snapshots,
    StepReport,
    StepTable,
    fmt_time,
)
from granslip.io.rundir import (
    CheckpointError,
    RunDir,
    join_tables,
    load_checkpoint,
    read_table,
    save_checkpoint,
)
from granslip.protocol import memory
from granslip.protocol.avalanche import avalanche_record
from granslip.protocol.cursor import Cursor
from granslip.protocol.leg_budget import step_budget
from granslip.protocol.measurements import affine_overlap_rate
from granslip.protocol.packing import Walls, walled_packing
from granslip.protocol.quasistatic_step import QuasistaticStep, TakenStep
from granslip.protocol.record import LEG_TARGETS, STEP_BUDGET, StepRecord, leg_ends
from granslip.protocol.relaxation import Unjamming, make_relaxer
from granslip.protocol.step_policies import LegHistory, step_policy
from granslip.protocol.steppers import make_stepper

# the record's columns that `measure_packing` measures
MEASURED = ("phi", "pressure", "p_over_p0", "sxx", "syy", "sxy", "z", "z_all", "rattlers",
            "contacts", "mean_overlap", "overlap_change", "mobilized", "slips_contacts",
            "slips_onsets", "slips_new", "slips_moved", "slips_repeated", "slipped_fraction",
            "slip_distance", "friction_work", "top_wall_force", "sliding_end",
            "started_sliding", "stopped_sliding", "elastic_energy", "elastic_tangential",
            "work_imposed", "energy_truncated", "energy_damped", "energy_dashpots",
            "energy_residual")


class ProtocolError(RuntimeError):
    """The protocol cannot go on as the config asks (a compression that never jams)."""


def make_simulation(cfg, state) -> Simulation:
    """The `Simulation` of ``state`` with ``cfg``'s contact law, timestep, skin, damping,
    threads and energy bookkeeping."""
    return Simulation(state, cfg.contact.law(), cfg.dt, skin=cfg.integration.skin,
                      damping=cfg.relax.damping(), threads=cfg.integration.threads,
                      energy=cfg.output.energy_balance)


def _prepare(cfg, seed: int):
    sysc = cfg.system
    state, walls = walled_packing(
        sysc.n, tuple(sysc.box), seed, sysc.side_walls, sysc.wall_diameter, sysc.wall_spacing,
        DISK_INERTIA if sysc.inertia == "disk" else SPHERE_INERTIA, sysc.placement_overlap,
        sysc.phi_init, sysc.density)
    return state, walls


class SeedRun:
    """One packing (one seed) through all its cycles, resumable: its own table, snapshots and
    checkpoint in its own folder (see `granslip.io.rundir`).

    Each leg is a loop of quasistatic steps that reads as the protocol does: choose the step
    (`granslip.protocol.step_policies`), apply it and settle through a stepper, measure
    (`granslip.protocol.quasistatic_step`), record (the reporters). The cursor (cycle, leg,
    step, and the leg's history for the step policy; `granslip.protocol.cursor`) is saved
    with the state in the checkpoint, so a resumed run makes the same steps.
    """

    def __init__(self, cfg, seed: int, run_dir, progress: Progress | None = None,
                 leg_offset: int = 0):
        self.cfg, self.seed, self.progress, self.leg_offset = cfg, seed, progress, leg_offset
        self.rd = RunDir(run_dir)
        self.sdir = self.rd.seed_dir(seed)
        self.steps = StepTable(self.sdir / "steps.csv")
        self.clusters = ClusterTable(self.sdir / "clusters.csv", cfg.output.clusters)
        self.avalanches = AvalancheTable(self.sdir / "avalanches.csv")
        self.cores = CoreTable(self.sdir / "cores.csv")
        self.table, self.ctable = self.steps.table, self.clusters.table
        self.reporters: list[Reporter] = [self.steps, self.clusters, self.avalanches, self.cores,
                                          Snapshots(self.sdir / "snapshots"), MissLog(self.rd)]
        if progress is not None:
            self.reporters.append(progress)
        self.ckpt = self.sdir / "checkpoint.npz"

    # -- set-up and checkpoints -------------------------------------------------------------
    def prepare(self) -> None:
        """Prepare the packing, or resume it from its checkpoint (the tables truncated to
        the rows the checkpoint counted)."""
        cfg, pc = self.cfg, self.cfg.protocol
        if self.ckpt.exists():
            arrays, data = load_checkpoint(self.ckpt)
            try:
                cur = Cursor.from_json(data, pc.p_floor, pc.p_max)
            except (ValueError, TypeError, KeyError) as exc:
                raise CheckpointError(f"checkpoint {self.ckpt}: {exc}. Delete it to redo this "
                                      "seed from the start.") from None
            self.walls = Walls.from_array(arrays.pop("walls"))
            self.state = State.from_arrays(arrays)
            self.sim = make_simulation(cfg, self.state)
            self.sim.resume()
            self.table.truncate(cur.rows)
            self.ctable.truncate(cur.cluster_rows)
            self.avalanches.table.truncate(cur.avalanche_rows)
            self.cores.table.truncate(cur.core_rows)
            self.rd.log(f"seed {self.seed}: resumed at cycle {cur.cycle} "
                        f"{cur.direction} step {cur.step} ({cur.rows} rows)")
        else:
            self.table.truncate(0)
            self.ctable.truncate(0)
            self.avalanches.table.truncate(0)
            self.cores.table.truncate(0)
            self.state, self.walls = _prepare(cfg, self.seed)
            self.sim = make_simulation(cfg, self.state)
            self.sim.setup()
            cur = Cursor(h0=self.walls.height)
            lammps.write_data(self.sdir / "initial.data", self.state,
                              title=f"granslip seed {self.seed}")
            self.rd.log(f"seed {self.seed}: prepared {cfg.system.n} disks, "
                        f"{int((self.state.wall >= 0).sum())} wall particles, phi = "
                        f"{measure.packing_fraction(self.state, self.walls.area):.4f}")
        self.cur = cur
        self.history = LegHistory.from_json(cur.history) if cur.history else None
        self.sim.force_evaluations = cur.force_evaluations
        self.relaxer = make_relaxer(self.sim, cfg)
        self.stepper = make_stepper(self.sim, self.walls, cfg, self.relaxer)
        self.quasistatic = QuasistaticStep(self.sim, self.walls, cfg, self.stepper)
        # the step the next one follows: nothing moves the state between a leg's steps
        # (records, snapshots and checkpoints read it), so its end is the next one's start
        self.last_step: TakenStep | None = None
        self.last_ckpt = time.perf_counter()

    def flush(self) -> None:
        """Write what the reporters buffer (before a checkpoint that counts it)."""
        for r in self.reporters:
            r.flush()

    def checkpoint(self) -> None:
        cur = self.cur
        self.flush()
        cur.history = self.history.to_json() if self.history is not None else None
        cur.rows = self.table.rows()
        cur.cluster_rows = self.ctable.rows()
        cur.avalanche_rows = self.avalanches.table.rows()
        cur.core_rows = self.cores.table.rows()
        cur.force_evaluations = self.sim.force_evaluations
        arrays = self.state.to_arrays()
        arrays["walls"] = self.walls.to_array()
        save_checkpoint(self.ckpt, arrays, cur.to_json())
        self.last_ckpt = time.perf_counter()

    def _maybe_checkpoint(self) -> None:
        if time.perf_counter() - self.last_ckpt >= self.cfg.output.checkpoint_seconds:
            self.checkpoint()

    # -- the cycles -------------------------------------------------------------------------
    def run(self) -> Path:
        if (self.sdir / "done").exists():
            return self.table.path
        self.prepare()
        try:
            self._cycles()
        finally:  # what was measured stays on disk, whatever stopped the run
            self.flush()
        (self.sdir / "done").write_text("done\n")
        return self.table.path

    def _cycles(self) -> None:
        pc, cur = self.cfg.protocol, self.cur
        while cur.cycle < pc.cycles:
            if cur.direction == "compress":
                self.compression_leg()
                cur.p_turn = cur.p_last
                cur.direction = "decompress"
            else:
                self.decompression_leg()
                cur.direction = "compress"
                cur.jammed = False
                cur.cycle += 1
            cur.step = 0
            self.history = None
            self.checkpoint()

    def compression_leg(self) -> None:
        """From loose (or unjammed) to the first static state at or above p_max (or
        strain_max). Loose steps cross jamming until a relaxation of the leg reaches static
        equilibrium above the floor, or ends above ``loose_exit`` * p_max without but with a
        non-rattler network (Z >= z_floor); a step that overshoots p_max by more than
        p_max_tolerance is undone and redone at half the strain. A relaxation may stop as
        unjammed (`Unjamming`; a packing near jamming can also unjam under compression, by a
        rearrangement); a turnaround must be static."""
        pc, cur = self.cfg.protocol, self.cur
        unjamming = Unjamming.of_leg(pc, pc.p_max) if pc.p_max is not None else None
        # a loose step is below jamming: its non-rattler Z stops it whatever P its transient
        # holds (the placement's overlaps at the first)
        below_jamming = unjamming and dataclasses.replace(unjamming, p_settling=math.inf)
        budget = step_budget(self.cfg, "compress")
        while True:
            loose = pc.p_max is not None and not cur.jammed
            strain = pc.loose_strain_step if loose else pc.compress_strain_step
            taken = self._compression_step(strain, loose,
                                           below_jamming if loose else unjamming)
            out, meas = taken.outcome, taken.measurements
            p = meas["pressure"]
            if loose and not out.relax.converged:
                # below jamming there is no static state to wait for: recorded as unjammed
                out.relax = dataclasses.replace(out.relax, unjammed=True)
            strain_total = 1.0 - self.walls.height / cur.h0
            # never turn around on a loose step: the state at Pmax must be static
            if pc.p_max is not None:
                end = "p_max" if p >= pc.p_max and not loose else ""
            else:
                end = "strain_max" if strain_total >= pc.strain_max else ""
            end = end or (STEP_BUDGET if cur.step + 1 >= budget else "")
            self._record(taken, end)
            # a network carries the load past the loose exit, not the placement's transient
            if loose and ((p >= unjamming.p_floor and out.relax.converged)
                          or (p >= pc.loose_exit * pc.p_max and meas["z"] >= pc.z_floor)):
                cur.jammed = True
            if end:
                break
            self._maybe_checkpoint()
        if end == STEP_BUDGET and pc.p_max is not None and not cur.jammed:
            raise ProtocolError(
                f"seed {self.seed} cycle {cur.cycle}: the compression did not jam within its "
                f"step budget of {budget} steps (protocol.max_steps_per_leg): P = {p:.3g} at "
                f"phi = {meas['phi']:.3f} after a strain of {strain_total:.3g}. Likely too "
                "few disks for the box (system.n, system.box), a loose_strain_step too small "
                "to reach jamming in the budget, or relaxations that never settle (relax)")
        if end in ("p_max", "strain_max") and not out.relax.converged:
            d = out.relax.diagnosis
            why = "stopped as unjammed" if out.relax.unjammed else "missed its budget"
            raise ProtocolError(
                f"seed {self.seed} cycle {cur.cycle}: the compression reached its turnaround "
                f"(P = {p:.4g}, phi = {meas['phi']:.4f}) in a state that is not static "
                f"(its relaxation {why} after {out.relax.steps} timesteps"
                f"{'; ' + d.sentence() if d else ''}). A "
                "decompression from it would measure the relaxation, not the packing: raise "
                "relax.max_steps, or protocol.settling_pressure if it stopped as unjammed; "
                "the steps so far are in the step table")
        self._log_leg_end(end, budget)
        if pc.p_max is not None and cur.p_last > pc.p_max * (1.0 + pc.p_max_tolerance):
            self.rd.log(f"ERROR seed {self.seed} cycle {cur.cycle}: the compression "
                        f"turned around at P = {cur.p_last:.4g}, "
                        f"{100 * (cur.p_last / pc.p_max - 1):.0f} % above p_max = "
                        f"{pc.p_max:g} (beyond protocol.p_max_tolerance = "
                        f"{pc.p_max_tolerance:g} even after {pc.max_refinements} "
                        "refinements): lower protocol.compress_strain_step")

    def _compression_step(self, strain, loose, unjamming):
        """One compression step, refined while it overshoots p_max."""
        pc = self.cfg.protocol

        def accept(meas):
            return pc.p_max is None or meas["pressure"] <= pc.p_max * (1.0 + pc.p_max_tolerance)

        self.last_step = self.quasistatic.take(
            strain, unjamming, pc.loose_relax_time if loose else None, accept,
            pc.max_refinements if pc.p_max is not None else 0, self.last_step)
        return self.last_step

    def decompression_leg(self) -> None:
        """From the turnaround down to unjamming, in steps of the decompression policy."""
        pc, cur = self.cfg.protocol, self.cur
        if self.history is None:
            self.history = LegHistory(cur.p_turn, affine_overlap_rate(self.sim, self.cfg))
        history = self.history
        policy = step_policy(pc, self.sim.law.alpha)
        unjamming = Unjamming.of_leg(pc, cur.p_turn)
        budget = step_budget(self.cfg, "decompress")
        measured = cur.cycle >= pc.discard_cycles
        while True:
            self.quasistatic.stepper = self.stepper.for_step(measured, history)
            strain = policy.next_strain(history)
            taken = self.last_step = self.quasistatic.take(
                -strain, unjamming, None, lambda m: policy.accepts(history, m),
                pc.jump_refinements, self.last_step,
                hold_tolerances=self.cfg.relax.holds_planned)
            out, meas = taken.outcome, taken.measurements
            ends = (("unjammed", out.relax.unjammed),
                    ("p_floor", meas["pressure"] < unjamming.p_floor),
                    ("z_floor", meas["z"] < pc.z_floor), (STEP_BUDGET, cur.step + 1 >= budget))
            end = next((name for name, now in ends if now), "")
            self._record(taken, end)
            history.record(abs(out.strain), meas["overlap_change"], meas["pressure"], meas["jump"])
            if end:
                break
            self._maybe_checkpoint()
        self._log_leg_end(end, budget)

    # -- one step ---------------------------------------------------------------------------
    def _record(self, taken: TakenStep, end: str) -> None:
        """The step's record, handed to the reporters (table, clusters, snapshot, log,
        progress); ``end``: why the leg ends with it ('' where it goes on)."""
        cfg, cur = self.cfg, self.cur
        out, meas = taken.outcome, taken.measurements
        cycle, direction, step = cur.cycle, cur.direction, cur.step
        clusters = measure.slip_clusters(self.state)
        snap = ""
        if end or self._snapshot_due(step, meas["pressure"]):
            snap = f"c{cycle}_{direction}_{step:05d}"
            cur.p_snapshot = meas["pressure"]
        res, d = out.relax, out.relax.diagnosis
        wall = time.perf_counter() - taken.t0
        record = StepRecord(
            seed=self.seed, cycle=cycle, measured=int(cycle >= cfg.protocol.discard_cycles),
            direction=direction, step=step, strain=1.0 - self.walls.height / cur.h0,
            strain_step=out.strain, height=self.walls.height,
            **{k: meas[k] for k in MEASURED},
            clusters=len(clusters), largest_cluster=int(clusters.size.max(initial=0)),
            relax_steps=out.timesteps, refinements=meas["refinements"], jump=meas["jump"],
            events=out.events, linear_solves=out.linear_solves, fallback=out.fallback,
            dynamics_corrections=out.dynamics_corrections,
            perturbation=out.perturbation, force_tol=out.force_tol,
            converged=int(res.converged), unjammed=int(res.unjammed), leg_end=end, ke=res.ke,
            ke_rot=d.ke_rot, force_residual=res.force_residual,
            torque_residual=res.torque_residual, sliding_contacts=d.sliding,
            worst_particle=d.worst_tag,
            miss_cause="" if res.converged or res.unjammed else d.cause, snapshot=snap,
            wall_time=wall, dynamics_time=self.sim.dynamics_seconds - taken.dynamics0)
        p_target = (cfg.protocol.p_max or math.inf) if direction == "compress" else \
            cur.p_turn
        avalanche = None
        if direction == "decompress" and meas["jump"]:
            avalanche = avalanche_record(self.sim, self.walls, taken.start, taken.end, cfg,
                                         cur.p_last)
        report = StepReport(
            record, clusters, self.sim, d.sentence(), res.steps,
            self.leg_offset + 2 * cycle + (direction == "decompress"), p_target,
            (self.sim.force_evaluations - taken.evaluations0) / max(wall, 1e-9), avalanche)
        for r in self.reporters:
            r.report(report)
        cur.p_last = meas["pressure"]
        cur.step += 1

    def _snapshot_due(self, step: int, p: float) -> bool:
        """Every ``snapshot_every`` steps, and whenever ln P moved by ``snapshot_dlnp`` since
        the last snapshot (a cadence that does not grow as the step shrinks)."""
        out = self.cfg.output
        if out.snapshot_every and step % out.snapshot_every == 0:
            return True
        last = self.cur.p_snapshot
        if out.snapshot_dlnp and p > 0:
            return not last or last <= 0 or abs(math.log(p / last)) >= out.snapshot_dlnp
        return False

    def _log_leg_end(self, end: str, budget: int) -> None:
        cur = self.cur
        line = (f"seed {self.seed} cycle {cur.cycle} {cur.direction}: {cur.step} steps, "
                f"P = {cur.p_last:.4g}, ended at {end}")
        if end in LEG_TARGETS[cur.direction]:
            self.rd.log(line)
            return
        turn = cur.p_turn if cur.direction == "decompress" else self.cfg.protocol.p_max
        where = f", {100 * cur.p_last / turn:.2g} % of {turn:.4g}," if turn else ""
        text = (f"WARNING seed {self.seed} cycle {cur.cycle} {cur.direction}: cut by its step "
                f"budget of {budget} steps (protocol.max_steps_per_leg) at P = "
                f"{cur.p_last:.4g}{where} before its target; the reports name it and the fits "
                "leave it out")
        if self.progress is not None:
            self.progress.message(text)
        else:
            self.rd.log(text)


def run_seed(cfg, seed: int, run_dir, progress: Progress | None = None,
             leg_offset: int = 0) -> Path:
    """Run (or resume) every cycle of one packing. Returns the seed's table path."""
    return SeedRun(cfg, seed, run_dir, progress, leg_offset).run()


def seed_task(cfg_data: dict, seed: int, run_dir: str, show_progress: bool) -> str:
    """A worker's task: one seed, reporting its own progress (time left: this seed's)."""
    cfg = config_mod.from_dict(cfg_data)
    rd = RunDir(run_dir)
    progress = Progress(2 * cfg.protocol.cycles, log=rd.log) if show_progress else None
    return str(run_seed(cfg, seed, run_dir, progress))


def _check_workers(workers: int | None) -> None:
    if workers is not None and workers < 1:
        raise ValueError(f"workers: at least 1 process runs the seeds, got {workers}")


def run(cfg, run_dir, resume: bool = False, stream=None, workers: int | None = None,
        run_seeds=None) -> Path:
    """Run every seed of ``cfg`` into ``run_dir``; returns the joined table's path.

    ``workers`` processes run seeds side by side (default: one per core, at most one per
    seed), or ``run_seeds(tasks)`` runs the `seed_task` of each elsewhere (a Dask cluster).
    Each seed is a deterministic computation of its own: the tables do not depend on where.
    """
    _check_workers(workers)
    rd = RunDir(run_dir)
    if resume:
        if not rd.is_run():
            raise FileNotFoundError(f"{run_dir}: not a granslip run (no config.toml and "
                                    "meta.json), nothing to resume")
        with rd.lock():
            rd.check_config()
            return _run(config_mod.load(rd.config_path), rd, True, stream, workers, run_seeds)
    memory.check_memory(cfg, workers or min(len(cfg.seeds), os.cpu_count() or 1))
    rd.check_new()
    with rd.lock():
        law = cfg.contact.law()
        rd.create(config_mod.dump(cfg), {"seeds": cfg.seeds, "dt": cfg.dt, "p0": law.p0,
                                         "alpha": law.alpha,
                                         "slip_count_default": cfg.slips.count})
        return _run(cfg, rd, False, stream, workers, run_seeds)


def adds_seeds(started, cfg) -> bool:
    """Whether ``cfg`` is the config a run ``started`` with plus seeds appended to its own."""
    n = len(started.seeds)
    return (len(cfg.seeds) > n and cfg.seeds[:n] == started.seeds
            and started.model_copy(update={"seeds": cfg.seeds}).canonical() == cfg.canonical())


def add_seeds(run_dir, seeds, stream=None, workers: int | None = None, run_seeds=None) -> Path:
    """Run more packings of a run: the ``seeds`` it lacks are appended to its config and run,
    its own are resumed or kept as they are. A seed is a computation of its own, so the
    joined tables are those of a run started with all of them. ``meta.json`` records which
    seeds came later, and with which version."""
    _check_workers(workers)
    rd = RunDir(run_dir)
    if not rd.is_run():
        raise FileNotFoundError(f"{run_dir}: not a granslip run (no config.toml and "
                                "meta.json), no seeds to add to")
    with rd.lock():
        rd.check_config()
        cfg = config_mod.load(rd.config_path)
        new = [s for s in dict.fromkeys(seeds) if s not in cfg.seeds]
        if new:
            cfg = config_mod.from_dict({**cfg.model_dump(mode="json"),
                                        "seeds": cfg.seeds + new})
            memory.check_memory(cfg, workers or min(len(new), os.cpu_count() or 1))
            rd.add_seeds(config_mod.dump(cfg), new)
            rd.log(f"seeds {', '.join(map(str, new))} added")
        return _run(cfg, rd, True, stream, workers, run_seeds)


def _run(cfg, rd: RunDir, resume: bool, stream, workers: int | None, run_seeds=None) -> Path:
    run_dir, data, legs_per_seed = rd.path, cfg.model_dump(mode="json"), 2 * cfg.protocol.cycles
    workers = workers or min(len(cfg.seeds), os.cpu_count() or 1)
    where = "a cluster's workers" if run_seeds else f"{workers} worker(s)"
    rd.log(("resume" if resume else "start") + f" with {where}")
    t_start = time.perf_counter()
    progress = Progress(legs_per_seed * len(cfg.seeds), stream=stream, log=rd.log)
    if run_seeds is not None:
        paths = run_seeds([(data, seed, str(run_dir), False) for seed in cfg.seeds])
    elif workers <= 1:
        paths = [run_seed(cfg, seed, run_dir, progress, leg_offset=legs_per_seed * k)
                 for k, seed in enumerate(cfg.seeds)]
    else:
        show = stream is None or stream is sys.stderr
        paths = run_tasks("granslip.protocol.experiment:seed_task",
                          [(data, seed, str(run_dir), show) for seed in cfg.seeds], workers)
    joined = join_tables(paths, rd.path / "steps.csv")
    for name in ("clusters.csv", "avalanches.csv", "cores.csv"):
        join_tables([Path(p).with_name(name) for p in paths], rd.path / name)
    cut = [e for e in leg_ends(read_table(joined, ["seed", "cycle", "direction", "step",
                                                   "pressure", "leg_end"])) or []
           if not e.reached]
    progress.message(f"done in {fmt_time(time.perf_counter() - t_start)} ({where}): {joined}"
                     + (f"\nWARNING {len(cut)} leg(s) did not reach their target (the "
                        "reports name them, the fits leave them out): "
                        + "; ".join(e.sentence() for e in cut) if cut else ""))
    return joined
