"""The two quasistatic steppers on the same packings: cost per unit strain, and slips.

    python benchmarks/quasistatic.py [--sizes 500 2000] [--eta 0.001] [--steps 40]

For each N: the quick preset's packing (Hertz, mu = 0.1) compressed to Pmax once with the
relax stepper, then from that same turnaround ``--steps`` decompression steps of the overlap
policy at step fraction ``--eta`` with each stepper (the study's settings: springs loaded by
every displacement, tolerances that follow the step). Prints, per unit of decompressive
strain, the timesteps of damped dynamics (read-only force evaluations are not counted),
the linear solves (factorizations), the wall time, and the slip measures of the window, and
the ratio relax / event of the wall time.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

from granslip import config
from granslip.io.rundir import RunDir
from granslip.protocol.experiment import SeedRun
from granslip.protocol.quasistatic import affine_overlap_rate, measure_packing, start_step
from granslip.protocol.steppers import make_stepper
from granslip.protocol.steps import LegHistory, step_policy


def turnaround(n: int, eta: float, tmp: str):
    cfg = config.preset("quick").with_changes({
        "system.n": n, "protocol.decompress_step": "overlap", "protocol.step_fraction": eta,
        "protocol.affine_shear": True, "relax.tolerance": "step", "protocol.cycles": 1,
        "protocol.discard_cycles": 0, "output.report": False, "output.snapshot_every": 0})
    out = os.path.join(tmp, f"n{n}")
    RunDir(out).create(cfg.dump(), {"seeds": [1]})
    run = SeedRun(cfg, 1, out)
    run._start()
    run._compression_leg()
    return cfg, run


def decompress(cfg, run, stepper_name: str, steps: int) -> dict:
    cfg = cfg.with_changes({"protocol.stepper": stepper_name})
    state = run.state.copy()
    walls_array = run.walls.to_array()
    from granslip.protocol.experiment import _make_sim
    from granslip.protocol.packing import Walls

    sim = _make_sim(cfg, state)
    sim.resume()
    walls = Walls.from_array(walls_array)
    stepper = make_stepper(sim, walls, cfg)
    history = LegHistory(run.cur["p_last"], affine_overlap_rate(sim, cfg))
    policy = step_policy(cfg.protocol, sim.law.alpha)
    totals = {"strain": 0.0, "timesteps": 0, "linear_solves": 0, "events": 0, "contacts": 0,
              "repeated": 0, "slip_distance": 0.0, "friction_work": 0.0}
    evals0 = sim.force_evaluations
    t0 = time.perf_counter()
    for _ in range(steps):
        strain = policy.next_strain(history)
        start = start_step(sim, cfg)
        out = stepper.advance(-strain, None)
        meas = measure_packing(sim, walls, cfg, start)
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
    totals["p_end"] = meas["pressure"]
    return totals


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[500, 2000])
    ap.add_argument("--eta", type=float, default=0.001)
    ap.add_argument("--steps", type=int, default=40)
    args = ap.parse_args()
    print(f"{'N':>5} {'stepper':>7} {'strain':>9} {'P end':>7} {'timesteps/e':>11} "
          f"{'solves/e':>9} {'events/e':>9} {'wall s/e':>9} {'slips/e':>9} {'repeat':>6} "
          f"{'slip/e':>8} {'work/e':>8} {'relax/event':>11}")
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            cfg, run = turnaround(n, args.eta, tmp)
            rows = {name: decompress(cfg, run, name, args.steps) for name in ("relax", "event")}
            for name, r in rows.items():
                e = r["strain"]
                ratio = rows["relax"]["wall"] / rows["event"]["wall"] if name == "event" else 1.0
                print(f"{n:>5} {name:>7} {e:9.3g} {r['p_end']:7.3g} {r['timesteps'] / e:11.3g} "
                      f"{r['linear_solves'] / e:9.3g} {r['events'] / e:9.3g} "
                      f"{r['wall'] / e:9.3g} {r['contacts'] / e:9.3g} "
                      f"{r['repeated'] / max(r['contacts'], 1):6.2f} "
                      f"{r['slip_distance'] / e:8.3g} {r['friction_work'] / e:8.3g} "
                      f"{ratio:11.2f}", flush=True)


if __name__ == "__main__":
    main()
