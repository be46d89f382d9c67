"""The paper's experiment for a whole config: every seed's cycles, resumable.

`run_seed` is the unit of work: one packing (one seed) through all its cycles, with its own
table, snapshots and checkpoint in its own folder. It takes only picklable arguments, so a
process pool or a Dask worker can run it; `run` runs the seeds of a config one after another
and joins their tables.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from granslip import config as config_mod
from granslip.engine import measure
from granslip.engine.simulation import Simulation
from granslip.engine.state import DISK_INERTIA, SPHERE_INERTIA, State
from granslip.io import lammps
from granslip.io.rundir import RunDir, Table, load_checkpoint, save_checkpoint
from granslip.protocol.packing import Walls, walled_packing
from granslip.protocol.quasistatic import (
    CLUSTER_COLUMNS,
    COLUMNS,
    Leg,
    Relaxer,
    apply_strain,
    check_overlaps,
    measure_packing,
    relax,
)


class Progress:
    """OpenMM-style reporter: one line per quasistatic step with speed and time left."""

    def __init__(self, total_legs: int, stream=None, log=None):
        self.total_legs = total_legs
        self.stream = stream if stream is not None else sys.stderr
        self.log = log
        self.t0 = time.perf_counter()
        self.legs_before = 0
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    def step(self, leg_index: int, row: dict, p_target: float, timesteps_per_s: float):
        frac_leg = min(row["pressure"] / p_target, 1.0) if p_target > 0 else 0.0
        if row["direction"] == "decompress":
            frac_leg = 1.0 - frac_leg
        done = (leg_index + 0.5 * frac_leg) / self.total_legs
        spent = time.perf_counter() - self.t0
        eta = spent * (1 - done) / done if done > 0.01 else math.nan
        line = (f"seed {row['seed']} cycle {row['cycle']} {row['direction']:>10} "
                f"step {row['step']:4d}  P={row['pressure']:.4g} phi={row['phi']:.4f} "
                f"Z={row['z']:.2f} slips={row['slips_contacts']:5d}/{row['slips_onsets']:5d} "
                f"relax={row['relax_steps']:6d}{'' if row['converged'] else '*'} "
                f"{timesteps_per_s / 1e3:6.1f}k steps/s  left {_fmt_time(eta)}")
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


def _fmt_time(sec: float) -> str:
    if not math.isfinite(sec):
        return "?"
    sec = int(sec)
    return f"{sec // 3600}h{sec // 60 % 60:02d}m" if sec >= 3600 else f"{sec // 60}m{sec % 60:02d}s"


def _make_sim(cfg, state) -> Simulation:
    return Simulation(state, cfg.contact.law(), cfg.dt, skin=cfg.integration.skin,
                      damping=cfg.relax.damping(), threads=cfg.integration.threads)


def _prepare(cfg, seed: int):
    sysc = cfg.system
    state, walls = walled_packing(
        sysc.n, tuple(sysc.box), seed, sysc.side_walls, sysc.wall_diameter, sysc.wall_spacing,
        DISK_INERTIA if sysc.inertia == "disk" else SPHERE_INERTIA, sysc.placement_overlap,
        sysc.phi_init, sysc.density)
    return state, walls


def run_seed(cfg, seed: int, run_dir, progress: Progress | None = None,
             leg_offset: int = 0) -> Path:
    """Run (or resume) every cycle of one packing. Returns the seed's table path."""
    rd = RunDir(run_dir)
    sdir = rd.seed_dir(seed)
    (sdir / "snapshots").mkdir(parents=True, exist_ok=True)
    table = Table(sdir / "steps.csv", COLUMNS)
    ctable = Table(sdir / "clusters.csv", CLUSTER_COLUMNS)
    if (sdir / "done").exists():
        return table.path
    ckpt = sdir / "checkpoint.npz"
    pc = cfg.protocol
    if ckpt.exists():
        arrays, cur = load_checkpoint(ckpt)
        walls = Walls.from_array(arrays.pop("walls"))
        state = State.from_arrays(arrays)
        sim = _make_sim(cfg, state)
        sim.resume()
        cur.setdefault("jammed", cur["p_last"] >= pc.p_floor * (pc.p_max or 0))  # 0.1 files
        table.truncate(cur["rows"])
        ctable.truncate(cur["cluster_rows"])
        rd.log(f"seed {seed}: resumed at cycle {cur['cycle']} {cur['direction']} step "
               f"{cur['step']} ({cur['rows']} rows)")
    else:
        table.truncate(0)
        ctable.truncate(0)
        state, walls = _prepare(cfg, seed)
        sim = _make_sim(cfg, state)
        sim.setup()
        cur = {"cycle": 0, "direction": "compress", "step": 0, "rows": 0, "cluster_rows": 0,
               "h0": walls.height, "p_turn": None, "p_last": 0.0, "jammed": False,
               "force_evaluations": 0}
        lammps.write_data(sdir / "initial.data", state, title=f"granslip seed {seed}")
        rd.log(f"seed {seed}: prepared {cfg.system.n} disks, {int((state.wall >= 0).sum())} "
               f"wall particles, phi = {measure.packing_fraction(state, walls.area):.4f}")
    sim.force_evaluations = cur["force_evaluations"]
    relaxer = Relaxer(sim, cfg)
    last_ckpt = time.perf_counter()

    def checkpoint():
        cur["rows"] = table.rows()
        cur["cluster_rows"] = ctable.rows()
        cur["force_evaluations"] = sim.force_evaluations
        arrays = state.to_arrays()
        arrays["walls"] = walls.to_array()
        save_checkpoint(ckpt, arrays, cur)

    p_target = pc.p_max if pc.p_max is not None else math.inf
    while cur["cycle"] < pc.cycles:
        cycle, direction = cur["cycle"], cur["direction"]
        leg = Leg(seed, cycle, cycle >= pc.discard_cycles, direction, cur["h0"])
        leg_index = leg_offset + 2 * cycle + (direction == "decompress")
        while True:
            t_step = time.perf_counter()
            evals0 = sim.force_evaluations
            dyn0 = sim.dynamics_seconds
            state.reset_slip_marks()
            if direction == "compress":
                # loose until a relaxation of this leg reached static equilibrium above the
                # floor: jamming is crossed in loose steps instead of waiting at it
                loose = pc.p_max is not None and not cur["jammed"]
                apply_strain(state, walls,
                             pc.loose_strain_step if loose else pc.compress_strain_step,
                             pc.strain_mode, pc.moving_walls)
                # below jamming there is no static state to wait for: move on
                res = relax(sim, walls, cfg, pc.p_floor * (pc.p_max or 0.0) or None, relaxer,
                            max_time=pc.loose_relax_time if loose else None)
                if loose and not res.converged:
                    res = dataclasses.replace(res, unjammed=True)
            else:
                step = pc.decompress_strain_step
                if cur["p_last"] < pc.refine_below * cur["p_turn"]:
                    step *= pc.refine_factor
                apply_strain(state, walls, -step, pc.strain_mode, pc.moving_walls)
                res = relax(sim, walls, cfg, pc.p_floor * cur["p_turn"], relaxer)
            check_overlaps(sim, cfg.integration.max_overlap)
            meas = measure_packing(sim, walls, cfg)
            p = meas["pressure"]
            clusters = measure.slip_clusters(state)
            meas["clusters"] = len(clusters)
            meas["largest_cluster"] = int(clusters.size.max(initial=0))
            strain = 1.0 - walls.height / cur["h0"]
            if direction == "compress":
                # never turn around on a loose step: the state at Pmax must be static
                end = ((pc.p_max is not None and p >= pc.p_max and not loose)
                       or (pc.p_max is None and strain >= pc.strain_max))
            else:
                end = (res.unjammed or p < pc.p_floor * cur["p_turn"]
                       or meas["z"] < pc.z_floor)
            end = end or cur["step"] + 1 >= pc.max_steps_per_leg
            snap = ""
            every = cfg.output.snapshot_every
            if end or (every and cur["step"] % every == 0):
                snap = f"c{cycle}_{direction}_{cur['step']:05d}"
                _write_snapshot(sdir / "snapshots" / snap, sim)
            wall_time = time.perf_counter() - t_step
            row = leg.row(cur["step"], walls, meas, res, snap, wall_time,
                          sim.dynamics_seconds - dyn0)
            table.append(row)
            if direction == "decompress":
                ctable.append_many([
                    {"seed": seed, "cycle": cycle, "direction": direction, "step": cur["step"],
                     "pressure": p, "size": int(sz), "particles": int(npart), "rg": float(rg),
                     "x": float(cx), "y": float(cy)}
                    for sz, npart, rg, (cx, cy) in zip(clusters.size, clusters.particles,
                                                       clusters.rg, clusters.centre)])
            if not res.converged and not res.unjammed:
                rd.log(f"seed {seed} cycle {cycle} {direction} step {cur['step']}: relaxation "
                       f"did not converge in {res.steps} timesteps (ke {res.ke:.2g}, force "
                       f"residual {res.force_residual:.2g}, torque {res.torque_residual:.2g})")
            if progress:
                rate = (sim.force_evaluations - evals0) / max(wall_time, 1e-9)
                progress.step(leg_index, row, p_target if direction == "compress"
                              else cur["p_turn"], rate)
            cur["p_last"] = p
            if direction == "compress" and res.converged and p >= pc.p_floor * (pc.p_max or 0):
                cur["jammed"] = True
            cur["step"] += 1
            if end:
                break
            if time.perf_counter() - last_ckpt >= cfg.output.checkpoint_seconds:
                checkpoint()
                last_ckpt = time.perf_counter()
        # leg finished
        msg = (f"seed {seed} cycle {cycle} {direction}: {cur['step']} steps, P = "
               f"{cur['p_last']:.4g}{', unjammed' if res.unjammed else ''}")
        rd.log(msg)
        if direction == "compress":
            cur["p_turn"] = cur["p_last"]
            cur["direction"] = "decompress"
        else:
            cur["direction"] = "compress"
            cur["jammed"] = False
            cur["cycle"] += 1
        cur["step"] = 0
        checkpoint()
        last_ckpt = time.perf_counter()
    (sdir / "done").write_text("done\n")
    return table.path


def _write_snapshot(stem: Path, sim: Simulation) -> None:
    st = sim.state
    lammps.atomic_write_text(stem.with_suffix(".particles.dump"), lammps.dump_custom_frame(st))
    lammps.atomic_write_text(stem.with_suffix(".contacts.dump"),
                             lammps.dump_local_frame(st, measure.contacts(sim)))


def _seed_worker(cfg_data: dict, seed: int, run_dir: str, show_progress: bool) -> str:
    """A process-pool task: one seed, reporting its own progress (time left: this seed's)."""
    cfg = config_mod.from_dict(cfg_data)
    rd = RunDir(run_dir)
    progress = Progress(2 * cfg.protocol.cycles, log=rd.log) if show_progress else None
    return str(run_seed(cfg, seed, run_dir, progress))


def run(cfg, run_dir, resume: bool = False, stream=None, workers: int | None = None) -> Path:
    """Run every seed of ``cfg`` into ``run_dir``; returns the joined table's path.

    ``workers`` processes run seeds side by side (default: one per core, at most one per
    seed). Each seed is a deterministic computation of its own, so the tables are the same
    whatever the number of workers.
    """
    rd = RunDir(run_dir)
    if resume:
        if not rd.config_path.exists():
            raise FileNotFoundError(f"{run_dir}: no config.toml, nothing to resume")
        cfg = config_mod.load(rd.config_path)
    else:
        if rd.config_path.exists():
            raise FileExistsError(f"{run_dir} already holds a run; resume it with "
                                  f"'granslip run --resume {run_dir}' or choose another --out")
        law = cfg.contact.law()
        rd.create(config_mod.dump(cfg), {"seeds": cfg.seeds, "dt": cfg.dt, "p0": law.p0,
                                         "alpha": law.alpha,
                                         "slip_count_default": cfg.slips.count})
    if workers is None:
        workers = min(len(cfg.seeds), os.cpu_count() or 1)
    rd.log(("resume" if resume else "start") + f" with {workers} worker(s)")
    t_start = time.perf_counter()
    total = 2 * cfg.protocol.cycles * len(cfg.seeds)
    progress = Progress(total, stream=stream, log=rd.log)
    legs_per_seed = 2 * cfg.protocol.cycles
    if workers <= 1:
        paths = [run_seed(cfg, seed, run_dir, progress, leg_offset=legs_per_seed * k)
                 for k, seed in enumerate(cfg.seeds)]
    else:
        data = cfg.model_dump(mode="json")
        ctx = multiprocessing.get_context("spawn")  # no fork of numba's thread pool
        with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
            show = stream is None or stream is sys.stderr
            futures = [pool.submit(_seed_worker, data, seed, str(run_dir), show)
                       for seed in cfg.seeds]
            paths = [f.result() for f in futures]
    joined = join_tables(paths, rd.path / "steps.csv")
    join_tables([Path(p).with_name("clusters.csv") for p in paths], rd.path / "clusters.csv")
    progress.message(f"done in {_fmt_time(time.perf_counter() - t_start)} "
                     f"({workers} worker(s)): {joined}")
    return joined


def join_tables(paths, out: Path) -> Path:
    parts = []
    for p in paths:
        text = Path(p).read_text()
        parts.append(text if not parts else text.split("\n", 1)[1])
    lammps.atomic_write_text(out, "".join(parts))
    return out

