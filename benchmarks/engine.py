"""Engine speed: granslip vs LAMMPS on the same dense packings, in the same run.

    python benchmarks/engine.py [--sizes 1000 4000 16000 64000] [--steps 2000]
    python benchmarks/engine.py --busy [--sizes 4000]

For each N: a packing at phi = 0.85 (Z about 4), small random velocities, viscous damping;
the same data file runs in granslip (1 and 2 threads, the count forced) and LAMMPS (1 and 2
MPI ranks), best of three runs each. Prints particle-steps per second, the ratios to LAMMPS,
and the bytes per particle of granslip's state (contact history and slip measures included).

``--busy`` runs a CPU-bound process on one core meanwhile and compares granslip on one
thread, on two threads forced, and on two threads as a run chooses them (the default:
`ThreadChooser`), over many short runs as a relaxation makes them.

``--process`` times whole processes as a user starts them, start-up included: ``granslip md``
(1 and 2 threads) against ``lmp`` (1 and 2 ranks) on the same data file for ``--steps``
timesteps (default 20000 at every size), best of three, and what each spends before its
first timestep (the same command with 0 timesteps).
"""

from __future__ import annotations

import argparse
import math
import re
import tempfile
import time
from pathlib import Path

import numpy as np

from granslip.engine import ContactLaw, Simulation
from granslip.io import lammps
from granslip.protocol.packing import periodic_packing
from granslip.testing import lammps_ref

PAIRS = {
    "hertz": "gran/hertz/history 2e4 NULL 50 NULL 0.5 1",
    "hooke": "gran/hooke/history 2e3 NULL 5 NULL 0.5 1",
}
DT, VISCOUS, SKIN = 1e-3, 0.1, 0.3
REPEATS = 3  # best of three, for granslip and LAMMPS alike


def state_bytes(st) -> int:
    total = sum(getattr(st, a).nbytes for a in st.ARRAYS)
    c = st.pairs
    total += sum(a.nbytes for a in (c.i, c.j, c.shift, c.shear, c.flags, c.onsets,
                                    c.row_start, c.slip, c.work, c.band_start))
    return total


def granslip_rate(datafile, pair, steps, threads, adaptive=False, energy=False):
    st = lammps.read_data(datafile, disc=True)
    sim = Simulation(st, ContactLaw.from_lammps(pair), DT, skin=SKIN, viscous=VISCOUS,
                     threads=threads, adaptive_threads=adaptive, energy=energy)
    sim.run(50)  # compile (cached after the first call) and settle
    best = float("inf")
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        sim.run(steps)
        best = min(best, time.perf_counter() - t0)
    return st.n * steps / best, state_bytes(st) / st.n


def lammps_rate(workdir, datafile, pair, steps, ranks):
    out = lammps_ref.run(workdir, lammps_ref.script(str(datafile), pair, DT, steps,
                                                    viscous=VISCOUS, disc=True, skin=SKIN),
                         ranks=ranks)
    m = re.search(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms",
                  out)
    wall, n = float(m.group(1)), int(m.group(4))
    return n * steps / wall


def best_lammps_rate(workdir, datafile, pair, steps, ranks):
    return max(lammps_rate(workdir, datafile, pair, steps, ranks) for _ in range(REPEATS))


def busy(sizes, steps_at_4000) -> None:
    """granslip with another process holding a core."""
    import subprocess
    import sys

    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        print(f"{'N':>6} {'1 thread':>10} {'2 forced':>10} {'2 adaptive':>10}   (particle-steps/s, "
              "another process holding a core)")
        with tempfile.TemporaryDirectory() as tmp:
            for n in sizes:
                st = periodic_packing(n, 0.85, seed=1)
                st.v[:] = np.random.default_rng(2).normal(0, 0.01, st.v.shape)
                data = Path(tmp) / f"data{n}.lmp"
                lammps.write_data(data, st)
                rates = []
                for threads, adaptive in ((1, False), (2, False), (2, True)):
                    s2 = lammps.read_data(data, disc=True)
                    sim = Simulation(s2, ContactLaw.from_lammps(PAIRS["hertz"]), DT,
                                     skin=SKIN, viscous=VISCOUS, threads=threads,
                                     adaptive_threads=adaptive)
                    sim.run(50)
                    chunk = 25  # a relaxation's runs between its checks
                    calls = max(40, steps_at_4000 * 4000 // n // chunk)
                    t0 = time.perf_counter()
                    for _ in range(calls):
                        sim.run(chunk)
                    rates.append(s2.n * chunk * calls / (time.perf_counter() - t0))
                print(f"{n:>6} {rates[0]:10.3g} {rates[1]:10.3g} {rates[2]:10.3g}", flush=True)
    finally:
        hog.kill()


def process_seconds(cmd, env=None) -> float:
    import subprocess

    best = float("inf")
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
        best = min(best, time.perf_counter() - t0)
    return best


def processes(sizes, steps, model) -> None:
    """Whole ``granslip md`` and ``lmp`` processes on the same data file."""
    import sys

    print(f"{'N':>6} {'steps':>6} {'gs 1thr s':>9} {'gs 2thr s':>9} {'lmp 1rk s':>9} "
          f"{'lmp 2rk s':>9} {'1thr/1rk':>8} {'2thr/1rk':>8} {'2thr/2rk':>8} "
          f"{'gs start s':>10} {'lmp start s':>11}   (wall seconds of whole processes; "
          "ratios: LAMMPS time over granslip time)")
    pair = PAIRS[model]
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            st = periodic_packing(n, 0.85, seed=1)
            st.v[:] = np.random.default_rng(2).normal(0, 0.01, st.v.shape)
            data = Path(tmp) / f"data{n}.lmp"
            lammps.write_data(data, st)

            def gs(run, threads, data=data):
                return [sys.executable, "-m", "granslip.cli", "md", str(data), "--pair", pair,
                        "--timestep", repr(DT), "--run", str(run), "--viscous", repr(VISCOUS),
                        "--disc", "--skin", repr(SKIN), "--threads", str(threads)]

            def lmp(run, ranks, data=data, n=n):
                inp = Path(tmp) / f"in{n}_{run}.lmp"
                inp.write_text(lammps_ref.script(str(data), pair, DT, run, viscous=VISCOUS,
                                                 disc=True, skin=SKIN))
                cmd = [lammps_ref.lmp_executable(), "-in", str(inp), "-log", "none"]
                if ranks > 1:
                    cmd = [str(Path(sys.executable).parent / "mpirun"), "-np", str(ranks)] + cmd
                return cmd

            env = lammps_ref.lammps_env()
            g1, g2 = process_seconds(gs(steps, 1)), process_seconds(gs(steps, 2))
            l1, l2 = process_seconds(lmp(steps, 1), env), process_seconds(lmp(steps, 2), env)
            g0, l0 = process_seconds(gs(0, 1)), process_seconds(lmp(0, 1), env)
            print(f"{n:>6} {steps:>6} {g1:9.3f} {g2:9.3f} {l1:9.3f} {l2:9.3f} {l1 / g1:8.2f} "
                  f"{l1 / g2:8.2f} {l2 / g2:8.2f} {g0:10.3f} {l0:11.3f}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 4000, 16000, 64000])
    ap.add_argument("--steps", type=int, default=2000, help="timesteps at N = 4000")
    ap.add_argument("--models", nargs="+", default=["hertz", "hooke"])
    ap.add_argument("--busy", action="store_true", help="another process holds a core")
    ap.add_argument("--process", action="store_true",
                    help="whole processes, start-up included (granslip md against lmp)")
    args = ap.parse_args()
    if args.process:
        processes(args.sizes, args.steps, args.models[0])
        return
    if args.busy:
        busy(args.sizes, args.steps)
        return
    have_lammps = lammps_ref.available()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            st = periodic_packing(n, 0.85, seed=1)
            rng = np.random.default_rng(2)
            st.v[:] = rng.normal(0, 0.01, st.v.shape)
            data = Path(tmp) / f"data{n}.lmp"
            lammps.write_data(data, st)
            steps = max(500, args.steps * 4000 // n)  # about the same work per size
            for model in args.models:
                pair = PAIRS[model]
                g1, bpp = granslip_rate(data, pair, steps, 1)
                g2, _ = granslip_rate(data, pair, steps, 2)
                ge, _ = granslip_rate(data, pair, steps, 1, energy=True)
                l1 = best_lammps_rate(tmp, data, pair, steps, 1) if have_lammps else math.nan
                l2 = best_lammps_rate(tmp, data, pair, steps, 2) if have_lammps else math.nan
                rows.append((n, model, steps, g1, g2, l1, l2, bpp, ge))
                print_row(rows[-1], header=len(rows) == 1, flush=True)


def print_row(r, header=False, flush=False):
    if header:
        print(f"{'N':>6} {'law':>5} {'steps':>6} {'gs 1thr':>9} {'gs 2thr':>9} "
              f"{'lmp 1rk':>9} {'lmp 2rk':>9} {'1thr/1rk':>8} {'2thr/1rk':>8} "
              f"{'2thr/2rk':>8} {'B/part':>7} {'+energy':>8}   (particle-steps/s; +energy: "
              "1 thread with the energy bookkeeping, over without)")
    n, model, steps, g1, g2, l1, l2, bpp, ge = r
    print(f"{n:>6} {model:>5} {steps:>6} {g1:9.3g} {g2:9.3g} {l1:9.3g} {l2:9.3g} "
          f"{g1 / l1:8.2f} {g2 / l1:8.2f} {g2 / l2:8.2f} {bpp:7.0f} {ge / g1:8.2f}",
          flush=flush)


if __name__ == "__main__":
    main()
