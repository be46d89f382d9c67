"""The event stepper's corrector on a window of the quasistatic path: how each step left the
linear path (`EventStepper.classify`) with the corrector's constants set per variant.

    python benchmarks/corrector.py [--n 500] [--eta 0.004] [--steps 60] [--skip 0]
                                   [--set NAME=VALUE[,NAME=VALUE...] ...]

From one turnaround of the quick preset's packing (`quasistatic.py`'s: Hertz, mu = 0.1, the
study's settings), ``--steps`` decompression steps of the event stepper (after ``--skip``
steps of the relax stepper), once per ``--set`` variant (module constants of
`granslip.protocol.steppers.event.stepper`, e.g. ``CONSISTENCY=0``; none: the code as it is).
Prints per variant the steps by first departure (linear to the end, numerical:WHY,
instability:WHY), the failed correctors that damped dynamics only finished (``finished``: no
departure), the slips of the window, the pressure it reached and the wall time.
"""

from __future__ import annotations

import argparse
import collections
import copy
import tempfile
import time

from quasistatic import at_start, decompress, turnaround

from granslip.protocol.measurements import affine_overlap_rate
from granslip.protocol.quasistatic_step import QuasistaticStep
from granslip.protocol.step_policies import LegHistory, step_policy
from granslip.protocol.steppers import make_stepper
from granslip.protocol.steppers.event import stepper as event_stepper


def window(cfg, start, steps: int) -> tuple[collections.Counter, int, float]:
    """(first departures, slipped contacts, final P) of ``steps`` event-stepper steps."""
    cfg, sim, walls = at_start(cfg, start, "event")
    step = QuasistaticStep(sim, walls, cfg, make_stepper(sim, walls, cfg))
    history = LegHistory.from_json(copy.deepcopy(start[2].to_json()))
    policy = step_policy(cfg.protocol, sim.law.alpha)
    kinds, slips, p = collections.Counter(), 0, float("nan")
    for _ in range(steps):
        strain = policy.next_strain(history)
        taken = step.take(-strain, None)
        m = taken.measurements
        history.record(strain, m["overlap_change"], m["pressure"])
        kinds[taken.outcome.fallback or "linear"] += 1
        kinds["finished"] += taken.outcome.dynamics_corrections
        slips += m["slips_contacts"]
        p = m["pressure"]
    return kinds, slips, p


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=500)
    ap.add_argument("--eta", type=float, default=0.004)
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--skip", type=int, default=0)
    ap.add_argument("--set", nargs="*", default=[""], dest="variants")
    args = ap.parse_args()
    defaults = {k: getattr(event_stepper, k) for k in dir(event_stepper) if k.isupper()}
    with tempfile.TemporaryDirectory() as tmp:
        cfg, run = turnaround(args.n, args.eta, tmp, 1)
        cfg = cfg.with_changes({"protocol.jump_refinements": 0})
        start = (run.state, run.walls.to_array(),
                 LegHistory(run.cur.p_last, affine_overlap_rate(run.sim, cfg)))
        if args.skip:
            start = decompress(cfg, start, "relax", args.skip)[1]
        print(f"N = {args.n}, eta = {args.eta}, {args.steps} steps from P = "
              f"{start[2].p_turn:.4g} (after {args.skip} relax steps)")
        for variant in args.variants:
            for k, v in defaults.items():
                setattr(event_stepper, k, v)
            for item in filter(None, variant.split(",")):
                name, value = item.split("=")
                setattr(event_stepper, name, type(defaults[name])(value))
            t0 = time.perf_counter()
            kinds, slips, p = window(cfg, start, args.steps)
            print(f"{variant or 'as is':30s} {dict(sorted(kinds.items()))}  N_s = {slips}  "
                  f"P -> {p:.4g}  {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
