"""Does a faster relaxation change the physics? Damped MD (fixed dt, constant damping, the
paper's method) against adaptive-dt damped MD at timestep fractions 0.02 ... 0.2 (0.2 is the
default), adaptive-dt with the critical damping schedule, and FIRE.

    python benchmarks/relaxation.py [--n 500] [--seeds 1 2 3 4] [--out runs/relaxation]

The same seeds (so the same initial packings) run the same protocol with each relaxation
method. Printed per method: force evaluations per quasistatic step, wall time, the fitted x
and A/C with bootstrap intervals, N_s at P = Pmax/2 and at the end, the mean non-rattler Z and
mobilized fraction along the measured decompression legs, each with the leg-to-leg spread,
and the difference to the damped reference in units of that spread.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from granslip import config
from granslip.analysis.report import Analysis
from granslip.io.rundir import read_table
from granslip.protocol import experiment

METHODS = {
    "damped": {"method": "damped", "adaptive_dt": False},
    "adaptive-dt 0.02": {"method": "damped", "adaptive_dt": True, "dt_fraction": 0.02},
    "adaptive-dt 0.05": {"method": "damped", "adaptive_dt": True, "dt_fraction": 0.05},
    "adaptive-dt 0.1": {"method": "damped", "adaptive_dt": True, "dt_fraction": 0.1},
    "adaptive-dt 0.2": {"method": "damped", "adaptive_dt": True, "dt_fraction": 0.2},
    "adaptive+critical": {"method": "damped", "adaptive_dt": True, "dt_fraction": 0.2,
                          "viscous_schedule": "critical", "critical_fraction": 0.5},
    "fire": {"method": "fire", "dt_fraction": 0.1},
}


def run_method(name, over, args):
    out = Path(args.out) / name
    if not (out / "steps.csv").exists():
        base = config.preset("quick").model_dump(mode="json")
        base["seeds"] = args.seeds
        base["system"]["n"] = args.n
        base["relax"].update(over)
        base["protocol"]["cycles"] = args.cycles
        base["protocol"]["discard_cycles"] = args.cycles - 1
        base["output"]["report"] = False
        cfg = config.from_dict(base)
        t0 = time.perf_counter()
        with open(os.devnull, "w") as devnull:
            experiment.run(cfg, out, stream=devnull, workers=args.workers)
        (out / "wall_seconds").write_text(f"{time.perf_counter() - t0}\n")
    wall = float((out / "wall_seconds").read_text())
    t = read_table(out / "steps.csv")
    a = Analysis([out], bootstrap=200).compute()
    legs = a.legs
    frac_mob = [np.mean(leg["mobilized"] / np.maximum(leg["contacts"], 1)) for leg in legs]
    z = [np.mean(leg["z"]) for leg in legs]
    half = np.argmin(np.abs(a.curve.pressure - 0.5 * a.curve.p_max))
    per_leg = a.curve.per_leg
    return {
        "evals_per_step": float(np.mean(t["relax_steps"])),
        "nonconverged": int(np.sum((t["converged"] == 0) & (t["unjammed"] == 0))),
        "wall": wall,
        "x": a.fit.x, "x_ci": a.fit.x_boot_ci,
        "A/C": a.fit.a / a.curve.c, "A/C_ci": tuple(v / a.curve.c for v in a.fit.a_boot_ci),
        "Ns_half": (per_leg[:, half].mean(), per_leg[:, half].std(ddof=1)),
        "Ns_end": (per_leg[:, 0].mean(), per_leg[:, 0].std(ddof=1)),
        "Z": (np.mean(z), np.std(z, ddof=1)),
        "mobilized": (np.mean(frac_mob), np.std(frac_mob, ddof=1)),
        "legs": a.curve.n_legs, "C": a.curve.c,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=500)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4])
    ap.add_argument("--cycles", type=int, default=2)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--out", default="runs/relaxation")
    args = ap.parse_args()
    res = {name: run_method(name, over, args) for name, over in METHODS.items()}
    ref = res["damped"]
    print(f"N = {args.n}, seeds {args.seeds}, {ref['legs']} measured legs per method")
    print(f"{'method':>20} {'evals/step':>10} {'speed-up':>8} {'wall s':>7} {'x [95%]':>22} "
          f"{'A/C [95%]':>26} {'N_s(Pmax/2)':>16} {'N_s(end)':>16} {'Z':>12} "
          f"{'mobilized':>14} {'C':>6}")
    for name, r in res.items():
        def pm(v):
            return f"{v[0]:.4g}±{v[1]:.2g}"
        print(f"{name:>20} {r['evals_per_step']:10.0f} "
              f"{ref['evals_per_step'] / r['evals_per_step']:8.1f} {r['wall']:7.0f} "
              f"{r['x']:.3f} [{r['x_ci'][0]:.3f},{r['x_ci'][1]:.3f}] "
              f"{r['A/C']:9.4g} [{r['A/C_ci'][0]:.4g},{r['A/C_ci'][1]:.4g}] "
              f"{pm(r['Ns_half']):>16} {pm(r['Ns_end']):>16} {pm(r['Z']):>12} "
              f"{pm(r['mobilized']):>14} {r['C']:6.1f}")
    print("difference to damped, in units of the damped leg-to-leg spread:")
    for name, r in res.items():
        if name == "damped":
            continue
        diffs = {k: (r[k][0] - ref[k][0]) / max(ref[k][1], 1e-300)
                 for k in ("Ns_half", "Ns_end", "Z", "mobilized")}
        print(f"{name:>20} " + "  ".join(f"{k} {v:+.2f}" for k, v in diffs.items()))


if __name__ == "__main__":
    main()
