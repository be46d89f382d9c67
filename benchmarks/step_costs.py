"""What each part of a quasistatic step costs: wall-clock timers around named functions of one
whole ``granslip run`` process (no profiler, whose per-call cost would inflate the Python
parts), printed as a table.

    python benchmarks/step_costs.py CONFIG.toml [--out DIR] [--functions MODULE:QUALNAME ...]

Default functions: the step (`QuasistaticStep.take`), its compiled timestep loops
(`Simulation.run_checked`), its measurements (`measure_packing`, `start_step`), the
relaxation's full checks and diagnosis, the strain's move, the record and its reporters.
A function is timed where it is looked up (``granslip.protocol.relaxation:measure.equilibrium``
times the full checks the relaxation calls). Nested timers overlap: the step includes
everything inside it. The table also gives the time before the first timestep loop (imports,
set-up) and the process's total; a function's first call is shown apart (it may load
compiled code from numba's cache).
"""

from __future__ import annotations

import argparse
import atexit
import functools
import importlib
import sys
import tempfile
import time

T0 = time.perf_counter()

DEFAULT = [
    "granslip.protocol.experiment:SeedRun.prepare",
    "granslip.protocol.quasistatic_step:QuasistaticStep.take",
    "granslip.engine.simulation:Simulation.run_checked",
    "granslip.protocol.quasistatic_step:measure_packing",
    "granslip.protocol.quasistatic_step:start_step",
    "granslip.protocol.relaxation:measure.equilibrium",
    "granslip.protocol.relaxation:diagnose",
    "granslip.protocol.steppers.relax:RelaxStepper.apply_strain",
    "granslip.protocol.experiment:SeedRun._record",
    "granslip.protocol.experiment:measure.slip_clusters",
    "granslip.io.reporters:StepTable.report",
    "granslip.io.reporters:ClusterTable.report",
    "granslip.io.reporters:Progress.report",
    "granslip.protocol.experiment:SeedRun.checkpoint",
]


def wrap(target: str, totals: dict, first: dict) -> None:
    module, qualname = target.split(":")
    owner = importlib.import_module(module)
    *path, name = qualname.split(".")
    for part in path:
        owner = getattr(owner, part)
    fn = getattr(owner, name)

    @functools.wraps(fn)
    def timed(*args, **kwargs):
        t = time.perf_counter()
        first.setdefault(qualname, t - T0)
        try:
            return fn(*args, **kwargs)
        finally:
            spent = time.perf_counter() - t
            entry = totals.setdefault(qualname, [0.0, 0, spent])  # the first call's apart:
            entry[0] += spent  # it may load compiled code from numba's cache
            entry[1] += 1

    setattr(owner, name, timed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config")
    ap.add_argument("--out", default=None, help="run directory (default: a new temporary one)")
    ap.add_argument("--functions", nargs="+", default=DEFAULT)
    args = ap.parse_args()
    out = args.out or tempfile.mkdtemp(prefix="granslip-step-costs-") + "/run"
    from granslip import cli

    totals: dict = {}
    first: dict = {}
    for target in args.functions:
        wrap(target, totals, first)

    def table() -> None:
        total = time.perf_counter() - T0
        loop = first.get("Simulation.run_checked", float("nan"))
        print(f"\nprocess {total:.2f} s; first timestep loop at {loop:.2f} s")
        print(f"{'function':45s} {'seconds':>8s} {'share':>6s} {'calls':>7s} {'first ms':>8s} "
              f"{'ms/call after':>13s}")
        for name, (t, n, t1) in sorted(totals.items(), key=lambda kv: -kv[1][0]):
            after = f"{1e3 * (t - t1) / (n - 1):13.3f}" if n > 1 else f"{'':13s}"
            print(f"{name:45s} {t:8.3f} {100 * t / total:5.1f}% {n:7d} {1e3 * t1:8.1f} {after}")

    atexit.register(table)
    sys.argv = ["granslip", "run", args.config, "--out", out]
    cli.main()


if __name__ == "__main__":
    main()
