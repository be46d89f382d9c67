"""Where a quasistatic run's wall time goes: compiled dynamics, or everything around it.

    python benchmarks/overhead.py [--before REV] [--sizes 500 2000] [--eta 0.01 0.001]
                                  [--max-steps K] [--repeat R]

Each point is a whole ``granslip run`` process (start-up included) of the quasistatic study's
settings (`examples/quasistatic.toml`: overlap steps, springs loaded by the step, relaxation
tolerances that follow the step, no snapshots) for one packing of N disks through one
compression and one decompression leg, at the step fraction eta; ``--max-steps`` ends each
leg after that many steps (for the large points). It is run with the code of ``--before``
(a git revision, from ``git archive``; default granslip 0.2, commit 1615c8c) and with the
working tree, one after the other on the same machine, after a warm-up run of each that
loads their compiled code. Printed per point and code: quasistatic steps, timesteps per
step, wall time per step, the share of the process's wall time spent in the compiled
timestep loops (the step table's ``dynamics_time`` summed, over the process's wall time),
the overhead per step in timesteps' worth (wall time outside the dynamics per step over the
time of one timestep), and whether the two step tables are identical (timings aside, in the
columns both have).

0.2's ``dynamics_time`` also counted the Python set-up of every timestep loop (about three
timesteps' worth per call), so its share is slightly flattering.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]

STUDY = {  # examples/quasistatic.toml's overrides, one packing, one cycle
    "seeds": [1], "protocol.cycles": 1, "protocol.discard_cycles": 0,
    "protocol.decompress_step": "overlap", "protocol.affine_shear": True,
    "protocol.loose_exit": 0.001, "relax.tolerance": "step",
    "protocol.max_steps_per_leg": 20000, "output.snapshot_every": 0, "output.report": False,
}


def source_tree(rev: str | None, workdir: Path) -> Path:
    """The ``src`` folder of ``rev`` (None: the working tree)."""
    if rev is None:
        return ROOT / "src"
    dest = workdir / f"src-{rev.replace('/', '_')}"
    if not dest.exists():
        dest.mkdir(parents=True)
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "src"],
                                 check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest / "src"


def study_changes(n: int, eta: float, max_steps: int | None) -> dict:
    """The study's overrides for one point of N disks at the step fraction eta."""
    changes = dict(STUDY, **{"system.n": n, "protocol.step_fraction": eta})
    if max_steps:
        changes["protocol.max_steps_per_leg"] = max_steps
    return changes


def write_config(path: Path, changes: dict, src: Path, preset: str = "quick") -> None:
    """The ``preset`` with ``changes`` (dotted keys), written by the code in ``src`` (the
    oldest: newer code reads older configs)."""
    code = ("import sys, json; from granslip import config; "
            "cfg = config.preset(sys.argv[3]).with_changes(json.loads(sys.argv[1])); "
            "open(sys.argv[2], 'w').write(cfg.dump())")
    subprocess.run([sys.executable, "-c", code, json.dumps(changes), str(path), preset],
                   check=True, env=dict(os.environ, PYTHONPATH=str(src)))


def run(src: Path, cfg: Path, out: Path) -> float:
    """Wall seconds of a whole ``granslip run`` process with the code in ``src``."""
    env = dict(os.environ, PYTHONPATH=str(src))
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "granslip.cli", "run", str(cfg), "--out", str(out),
                    "--no-report"], check=True, env=env, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


TIMINGS = ("wall_time", "dynamics_time")  # the columns that differ between identical runs


def table_rows(path: Path, columns: list[str]) -> list[str]:
    """The table's ``columns`` (in that order), timings aside."""
    lines = path.read_text().splitlines()
    head = lines[0].split(",")
    keep = [head.index(c) for c in columns if c not in TIMINGS]
    return [",".join(line.split(",")[k] for k in keep) for line in lines]


def common_columns(paths) -> list[str]:
    """The columns every table has (a newer version adds columns, removes none)."""
    heads = [p.read_text().split("\n", 1)[0].split(",") for p in paths]
    return [c for c in heads[0] if all(c in h for h in heads[1:])]


def measure(wall: float, steps_csv: Path) -> dict:
    t = pd.read_csv(steps_csv)
    dyn = float(t.dynamics_time.sum())
    timesteps = int(t.relax_steps.sum())
    per_timestep = dyn / timesteps
    return {"steps": len(t), "timesteps/step": timesteps / len(t),
            "wall/step ms": 1e3 * wall / len(t), "dynamics %": 100 * dyn / wall,
            "overhead/step (timesteps)": (wall - dyn) / len(t) / per_timestep,
            "wall s": wall}


RELEASE_0_2 = "1615c8c"  # main when granslip 0.2 was measured


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--before", default=None, help="git revision of the 'before' code")
    ap.add_argument("--sizes", type=int, nargs="+", default=[500, 2000])
    ap.add_argument("--eta", type=float, nargs="+", default=[0.01, 0.001])
    ap.add_argument("--max-steps", type=int, default=None)
    ap.add_argument("--repeat", type=int, default=1, help="runs per point (the fastest)")
    ap.add_argument("--keep", default=None, help="folder to keep the runs in")
    args = ap.parse_args()
    before = args.before or RELEASE_0_2
    work = Path(args.keep or tempfile.mkdtemp(prefix="granslip-overhead-"))
    work.mkdir(parents=True, exist_ok=True)
    codes = {f"before ({before})": source_tree(before, work), "after": source_tree(None, work)}
    warm = work / "warm.toml"
    oldest = codes[f"before ({before})"]
    write_config(warm, study_changes(100, 0.05, 30), oldest)
    for name, src in codes.items():  # load (or compile) each code's kernels once
        run(src, warm, work / f"warm-{len(name)}-{time.time_ns()}")
    rows = []
    for n in args.sizes:
        for eta in args.eta:
            cfg = work / f"n{n}_eta{eta}.toml"
            write_config(cfg, study_changes(n, eta, args.max_steps), oldest)
            tables = {}
            for name, src in codes.items():
                best = None
                for k in range(args.repeat):
                    out = work / f"n{n}_eta{eta}_{'before' if 'before' in name else 'after'}_{k}"
                    wall = run(src, cfg, out)
                    m = measure(wall, out / "steps.csv")
                    if best is None or m["wall s"] < best["wall s"]:
                        best = m
                    tables[name] = out / "steps.csv"
                rows.append({"N": n, "eta": eta, "code": name, **best})
            common = common_columns(list(tables.values()))
            same = len({tuple(table_rows(p, common)) for p in tables.values()}) == 1
            for r in rows[-len(codes):]:
                r["tables identical"] = "yes" if same else "NO"
            print(pd.DataFrame(rows[-len(codes):]).to_string(index=False, float_format="%.3g"),
                  flush=True)
    print()
    print(pd.DataFrame(rows).to_string(index=False, float_format="%.3g"))
    print(f"\nruns in {work}")


if __name__ == "__main__":
    main()
