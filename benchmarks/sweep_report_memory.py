"""Peak memory of the sweep report against the size of its points' cluster tables.

    python benchmarks/sweep_report_memory.py [--before REV] [--points 6] [--rows 2000000]

Makes one run of the quick preset and copies it into POINTS sweep points, each with a
``clusters.csv`` of ROWS rows (the run's rows repeated; a long study's point holds 10^7 and
more). Then it writes the sweep's report with the working tree's code, and with REV's where
``--before`` is given, each in a fresh process, and prints the peak resident memory and the
wall time of each, and whether the two results.json are identical.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from overhead import source_tree

REPORT = ("import resource, sys; from granslip.analysis.sweep_report import sweep_report; "
          "sweep_report(sys.argv[1], sys.argv[2], bootstrap=20); "
          "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)")


def make_sweep(work: Path, points: int, rows: int) -> Path:
    run = work / "quick"
    subprocess.run([sys.executable, "-m", "granslip.cli", "run", "--preset", "quick",
                    "--out", str(run), "--no-report"], check=True, capture_output=True)
    lines = (run / "clusters.csv").read_text().splitlines(keepends=True)
    head, body = lines[0], lines[1:]
    sweep = work / "sweep"
    for k in range(points):
        point = sweep / "points" / f"p{k}"
        shutil.copytree(run, point, ignore=shutil.ignore_patterns("seeds"))
        with open(point / "clusters.csv", "w") as fh:
            fh.write(head)
            for start in range(0, rows, len(body)):
                fh.writelines(body[:rows - start])
    return sweep


def report(src: Path, sweep: Path, out: Path) -> tuple[float, float]:
    env = dict(os.environ, PYTHONPATH=str(src))
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", REPORT, str(sweep), str(out)], env=env,
                          check=True, capture_output=True, text=True)
    return int(done.stdout.split()[-1]) / 2**20, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", help="a git revision to compare with")
    ap.add_argument("--points", type=int, default=6)
    ap.add_argument("--rows", type=int, default=2_000_000, help="cluster rows per point")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        sweep = make_sweep(work, args.points, args.rows)
        mb = sum(f.stat().st_size for f in sweep.glob("points/*/clusters.csv")) / 1e6
        print(f"{args.points} points x {args.rows} cluster rows ({mb:.0f} MB of clusters.csv)")
        print(f"{'code':>12} | {'peak resident (GB)':>18} | {'wall (s)':>8}")
        codes = [("working tree", None)] + ([(args.before, args.before)] if args.before else [])
        results = {}
        for label, rev in codes:
            out = work / f"report-{label.replace(' ', '_')}"
            peak, wall = report(source_tree(rev, work), sweep, out)
            results[label] = json.loads((out / "results.json").read_text())
            print(f"{label:>12} | {peak:18.2f} | {wall:8.1f}")
        if args.before:
            same = results["working tree"] == results[args.before]
            print("results.json identical" if same else "results.json DIFFERS")


if __name__ == "__main__":
    main()
