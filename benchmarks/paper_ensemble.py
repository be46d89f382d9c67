"""The paper's ensemble end to end, and where its time goes.

    python benchmarks/paper_ensemble.py [--preset paper-hertz] [--out runs/paper-hertz]

Runs the preset (unless ``--out`` already holds a finished run, which is then only read),
writes the report, and prints the end-to-end wall time and the breakdown per leg direction:
quasistatic steps x timesteps per quasistatic step x time per timestep, with the time inside
the compiled timestep loops (force kernel and integrator) apart from the checks,
measurements and snapshots around them. The step times are summed over the seeds (CPU time);
the end-to-end time is the wall clock of the whole run on ``--workers`` processes.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from granslip import config
from granslip.analysis.report import write_report
from granslip.protocol import experiment


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="paper-hertz")
    ap.add_argument("--out", default="runs/paper-hertz")
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()
    out = Path(args.out)
    stamp = out / "wall_seconds"
    if not stamp.exists():
        cfg = config.preset(args.preset)
        t0 = time.perf_counter()
        with open(os.devnull, "w") as devnull:
            experiment.run(cfg, out, stream=devnull, workers=args.workers)
            write_report([out])
        stamp.write_text(f"{time.perf_counter() - t0}\n")
    wall = float(stamp.read_text())
    res = json.loads((out / "report" / "results.json").read_text())
    cfg = config.load(out / "config.toml")
    print(f"{args.preset}: N = {res['N']}, {len(cfg.seeds)} seeds x {cfg.protocol.cycles} "
          f"cycles ({res['legs']} measured legs), relax.method = {cfg.relax.method}, "
          f"dt_fraction = {cfg.relax.dt_fraction}, check_every = {cfg.relax.check_every}")
    print(f"end to end (run + report): {wall:.0f} s on {os.cpu_count()} cores")
    print(f"{'legs':>16} {'quasistatic steps':>18} {'timesteps/step':>15} "
          f"{'us/timestep (loops)':>20} {'us/timestep (all)':>18} {'CPU s (loops)':>14} "
          f"{'CPU s (all)':>12}")
    for direction, c in res["cost"].items():
        print(f"{c['legs']:>5} {direction:>10} {c['quasistatic_steps']:18d} "
              f"{c['timesteps_per_quasistatic_step']:15.0f} "
              f"{c['dynamics_microseconds_per_timestep']:20.0f} "
              f"{c['microseconds_per_timestep']:18.0f} {c['dynamics_seconds']:14.0f} "
              f"{c['seconds']:12.0f}")
    fit = res["fit"]
    xlo, xhi = fit["x_ci95_bootstrap"]
    print(f"fit: x = {fit['x']:.3f} [{xlo:.3f}, {xhi:.3f}], A/C = {fit['A_over_C']:.4g}, "
          f"C = {res['C']:.1f}, Pmax = {res['P_max']:.3f}, "
          f"{res['relaxations_not_converged']} relaxations missed their budget")


if __name__ == "__main__":
    main()
