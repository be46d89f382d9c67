"""The two quasistatic steppers on the same packings: cost per unit strain, and slips.

    python benchmarks/quasistatic.py [--sizes 500 2000] [--eta 0.001 ...] [--steps 40] [--seeds 1]
                                     [--skip K]

For each N and seed: the quick preset's packing (Hertz, mu = 0.1) compressed to Pmax with the
relax stepper, then from that same turnaround ``--steps`` decompression steps of the overlap
policy at each step fraction ``--eta`` with each stepper (after ``--skip`` steps of the relax
stepper, to measure a window further down the leg; the study's settings: springs
loaded by every displacement, tolerances that follow the step). Prints, per unit of
decompressive strain, the force evaluations (every kernel call: timesteps, displacements,
read-only evaluations), the timesteps of damped dynamics among them, the LU factorizations
(the event stepper's linear solves; its low-rank updates are not counted), the events, the
wall time and the slip measures of the window, and the ratio relax / event of the wall
time, and where the window began (P over the turnaround's); with several seeds, the mean and
the standard error over them. Per N and eta, the unit costs: a timestep, a kernel
evaluation, a solve with the LU, the event stepper's prediction, a step's measurements.
"""

from __future__ import annotations

import argparse
import copy
import os
import tempfile
import time

import numpy as np

from granslip import config
from granslip.engine import measure
from granslip.io.rundir import RunDir
from granslip.protocol.experiment import SeedRun, make_simulation
from granslip.protocol.measurements import affine_overlap_rate, measure_packing, start_step
from granslip.protocol.packing import Walls
from granslip.protocol.quasistatic_step import QuasistaticStep
from granslip.protocol.step_policies import LegHistory, step_policy
from granslip.protocol.steppers import make_stepper
from granslip.protocol.steppers.event import EventStepper, TangentSolver


def turnaround(n: int, eta: float, tmp: str, seed: int = 1):
    cfg = config.preset("quick").with_changes({
        "system.n": n, "protocol.decompress_step": "overlap", "protocol.step_fraction": eta,
        "protocol.affine_shear": True, "relax.tolerance": "step", "protocol.cycles": 1,
        "protocol.discard_cycles": 0, "output.report": False, "output.snapshot_every": 0})
    out = os.path.join(tmp, f"n{n}_s{seed}")
    RunDir(out).create(cfg.dump(), {"seeds": [seed]})
    run = SeedRun(cfg, seed, out)
    run.prepare()
    run.compression_leg()
    return cfg, run


def at_start(cfg, start, stepper_name: str):
    """The config with ``stepper_name``, a simulation of a copy of ``start``'s state, its
    walls."""
    cfg = cfg.with_changes({"protocol.stepper": stepper_name})
    sim = make_simulation(cfg, start[0].copy())
    sim.resume()
    return cfg, sim, Walls.from_array(start[1])


def decompress(cfg, start, stepper_name: str, steps: int) -> tuple[dict, tuple]:
    """``steps`` decompression steps with ``stepper_name`` from ``start`` (state, walls array,
    `LegHistory`, none of them changed); the window's totals and where it ended."""
    cfg, sim, walls = at_start(cfg, start, stepper_name)
    step = QuasistaticStep(sim, walls, cfg, make_stepper(sim, walls, cfg))
    history = LegHistory.from_json(copy.deepcopy(start[2].to_json()))
    policy = step_policy(cfg.protocol, sim.law.alpha)
    totals = {"strain": 0.0, "timesteps": 0, "linear_solves": 0, "events": 0, "contacts": 0,
              "repeated": 0, "slip_distance": 0.0, "friction_work": 0.0}
    evals0, singles0 = sim.force_evaluations, sim.single_evaluations
    t0 = time.perf_counter()
    for _ in range(steps):
        strain = policy.next_strain(history)
        taken = step.take(-strain, None)
        out, meas = taken.outcome, taken.measurements
        history.record(strain, meas["overlap_change"], meas["pressure"])
        totals["strain"] += strain
        totals["linear_solves"] += out.linear_solves
        totals["events"] += out.events
        for key in ("contacts", "repeated"):
            totals[key] += meas[f"slips_{key}"]
        for key in ("slip_distance", "friction_work"):
            totals[key] += meas[key]
    totals["wall"] = time.perf_counter() - t0
    totals["timesteps"] = sim.force_evaluations - evals0
    totals["evaluations"] = totals["timesteps"] + sim.single_evaluations - singles0
    totals["p_window"] = start[2].p_last / start[2].p_turn  # where it began, of Pmax
    return totals, (sim.state.copy(), walls.to_array(), history)


def unit_costs(cfg, start) -> str:
    """What one exact event costs at least, against one timestep of relaxation: a kernel
    evaluation (the move to the event) and a triangular solve with the LU (the response
    after it); what the event stepper's prediction costs, and what both steppers spend on
    a step's measurements (`start_step`, `measure_packing`); best of 5."""
    cfg, sim, walls = at_start(cfg, start, "event")
    stepper = EventStepper(sim, walls, cfg)
    solver = TangentSolver(sim, cfg, stepper.wall_motion(), measure.contacts(sim))
    rhs = np.ones(solver.sysm.jff.shape[0])

    def best(f, k):
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(k):
                f()
            times.append((time.perf_counter() - t0) / k)
        return min(times)

    step = best(lambda: sim.run(10), 20) / 10
    kernel = best(sim.contact_forces, 200)
    solve = best(lambda: solver.lu.solve(rhs), 200)
    predict = best(lambda: stepper.prediction(measure.contacts(sim)), 50)
    measured = best(lambda: measure_packing(sim, walls, cfg, start_step(sim, cfg)), 50)
    return (f"unit costs: timestep {step * 1e6:.0f} us, kernel evaluation {kernel * 1e6:.0f} us, "
            f"LU solve {solve * 1e6:.0f} us ({len(rhs)} unknowns), prediction "
            f"{predict * 1e6:.0f} us, a step's measurements {measured * 1e6:.0f} us: an exact "
            f"event costs >= {(kernel + solve) / step:.1f} timesteps, the event stepper's "
            f"prediction alone {predict / step:.0f}, a step's measurements {measured / step:.0f}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[500, 2000])
    ap.add_argument("--eta", type=float, nargs="+", default=[0.001],
                    help="step fractions (each from the same turnarounds)")
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--seeds", type=int, default=1, help="independent packings per N")
    ap.add_argument("--skip", type=int, default=0,
                    help="relax steps from the turnaround before the window (further down the leg)")
    args = ap.parse_args()
    keys = ("evaluations", "timesteps", "linear_solves", "events", "wall", "contacts",
            "slip_distance", "friction_work")
    print(f"{'N':>5} {'eta':>6} {'P/Pmax':>6} {'stepper':>7} {'strain':>9} {'evals/e':>9} "
          f"{'tsteps/e':>9} {'LU/e':>8} {'events/e':>9} {'wall s/e':>9} {'slips/e':>18} "
          f"{'repeat':>6} {'slip/e':>16} {'work/e':>16} {'relax/event':>11}")
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            for eta in args.eta:
                per = {"relax": [], "event": []}
                for seed in range(1, args.seeds + 1):
                    cfg, run = turnaround(n, eta, tmp, seed)
                    start = (run.state, run.walls.to_array(),
                             LegHistory(run.cur.p_last, affine_overlap_rate(run.sim, cfg)))
                    if args.skip:
                        start = decompress(cfg, start, "relax", args.skip)[1]
                    if seed == 1:
                        print(f"N = {n}, eta = {eta:g}: {unit_costs(cfg, start)}", flush=True)
                        for name in per:  # compiled code loaded before anything is timed
                            decompress(cfg, start, name, 1)
                    for name in per:
                        per[name].append(decompress(cfg, start, name, args.steps)[0])
                means = {}
                for name, rows in per.items():
                    rates = {k: np.array([r[k] / r["strain"] for r in rows]) for k in keys}
                    means[name] = {k: v.mean() for k, v in rates.items()}
                    err = {k: (v.std(ddof=1) / np.sqrt(len(v)) if len(v) > 1 else 0.0)
                           for k, v in rates.items()}
                    m = means[name]
                    ratio = means["relax"]["wall"] / m["wall"] if name == "event" else 1.0
                    repeat = (np.sum([r["repeated"] for r in rows])
                              / max(np.sum([r["contacts"] for r in rows]), 1))
                    strain = np.mean([r["strain"] for r in rows])
                    p_window = np.mean([r["p_window"] for r in rows])
                    print(f"{n:>5} {eta:6.0e} {p_window:6.2f} {name:>7} {strain:9.3g} "
                          f"{m['evaluations']:9.3g} {m['timesteps']:9.3g} "
                          f"{m['linear_solves']:8.3g} {m['events']:9.3g} {m['wall']:9.3g} "
                          f"{m['contacts']:9.3g}+-{err['contacts']:7.2g} "
                          f"{repeat:6.2f} {m['slip_distance']:8.3g}+-{err['slip_distance']:6.2g} "
                          f"{m['friction_work']:8.3g}+-{err['friction_work']:6.2g} "
                          f"{ratio:11.3g}", flush=True)


if __name__ == "__main__":
    main()
