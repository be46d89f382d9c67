"""The same sweep on a Dask cluster as on local processes: identical numbers?

    python benchmarks/sweep_executors.py examples/scaling.toml runs/scaling runs/scaling-dask

Runs the sweep on a `distributed.LocalCluster` (loopback, two single-threaded workers),
unless ``DASK`` holds it already, then compares every point's per-step table with the local
run's, column by column except the timing columns.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from granslip.protocol.record import deterministic_rows
from granslip.sweep import run_sweep


def main() -> None:
    spec, local, dask_out = (Path(a) for a in sys.argv[1:4])
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        t0 = time.perf_counter()
        results = run_sweep(spec, dask_out, scheduler=cluster.scheduler_address)
        print(f"Dask sweep: {time.perf_counter() - t0:.0f} s, "
              f"{sum(r['status'] == 'done' for r in results)} points done")
    same = 0
    for d in sorted((local / "points").iterdir()):
        a, b = d / "steps.csv", dask_out / "points" / d.name / "steps.csv"
        equal = deterministic_rows(a) == deterministic_rows(b)
        same += equal
        print(f"{d.name:>24}: {'identical' if equal else 'DIFFERENT'}")
    print(f"{same} of {len(list((local / 'points').iterdir()))} points identical")


if __name__ == "__main__":
    main()
