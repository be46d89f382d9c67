"""The house's golden runs: the step, cluster and avalanche tables of a few configs, made by a
git revision and by the working tree and compared cell by cell (timings aside). A change that
should change no number is checked with it.

    python benchmarks/golden.py [--before REV] [--only NAME ...] [--keep DIR]

The configs (the quick preset with the changes below; ``--before`` defaults to HEAD):

- ``quick``: the preset itself (500 Hertz disks, two cycles of strain steps), about 20 s;
- ``overlap500``: the step-overhead benchmark's point (`overhead.py`: N = 500, overlap steps
  of eta = 0.003, the quasistatic study's settings, one leg), about 40 s;
- ``event200``: the event stepper on 200 Hertz disks, overlap steps of eta = 0.02 with the
  avalanche study's jump refinements, one measured leg (both legs: 550 step rows), about 3 min;
- ``paper-hertz``, ``paper-hooke``: the paper presets themselves (N = 4000, 2 packings),
  5-10 min each per code on 2 cores; run only when named (``--only paper-hertz``).

Prints, per config and table, the rows each code wrote and whether they are identical (else
the columns that differ). Exit status 1 where a table differs.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from overhead import (
    TIMINGS,
    common_columns,
    run,
    source_tree,
    study_changes,
    table_rows,
    write_config,
)

# the quick preset with these changes (a "preset" key names another preset)
GOLDEN = {
    "quick": {},
    "overlap500": study_changes(500, 0.003, None),
    "event200": {"system.n": 200, "protocol.decompress_step": "overlap",
                 "protocol.step_fraction": 0.02, "protocol.affine_shear": True,
                 "relax.tolerance": "step", "protocol.stepper": "event",
                 "protocol.jump_refinements": 2, "protocol.loose_exit": 0.001,
                 "protocol.max_steps_per_leg": 20000, "output.snapshot_every": 0},
    "paper-hertz": {"preset": "paper-hertz"},
    "paper-hooke": {"preset": "paper-hooke"},
}
DEFAULT = ("quick", "overlap500", "event200")
TABLES = ("steps.csv", "clusters.csv", "avalanches.csv")


def compare(a: Path, b: Path) -> list[tuple[str, int, int, str]]:
    """(table, rows of a, rows of b, "identical" or the differing columns) per table."""
    out = []
    for name in TABLES:
        pa, pb = a / name, b / name
        if not (pa.exists() and pb.exists()):
            out.append((name, 0, 0, "missing" if pa.exists() != pb.exists() else "identical"))
            continue
        common = common_columns([pa, pb])
        ra, rb = table_rows(pa, common), table_rows(pb, common)
        verdict = "identical"
        if ra != rb:
            kept = [c for c in common if c not in TIMINGS]
            cells = [(x.split(","), y.split(",")) for x, y in zip(ra[1:], rb[1:])]
            differ = [c for k, c in enumerate(kept) if any(x[k] != y[k] for x, y in cells)]
            verdict = "DIFFERENT: " + (", ".join(differ[:8]) or "row count")
        out.append((name, len(ra) - 1, len(rb) - 1, verdict))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--before", default="HEAD", help="git revision of the reference code")
    ap.add_argument("--only", nargs="+", choices=list(GOLDEN), default=list(DEFAULT))
    ap.add_argument("--keep", default=None, help="folder to keep the runs in")
    args = ap.parse_args()
    work = Path(args.keep or tempfile.mkdtemp(prefix="granslip-golden-"))
    work.mkdir(parents=True, exist_ok=True)
    before, after = source_tree(args.before, work), source_tree(None, work)
    same = True
    print(f"{'config':11s} {'table':15s} {args.before:>10s} {'working':>10s}  verdict")
    for name in args.only:
        cfg = work / f"{name}.toml"
        changes = {k: v for k, v in GOLDEN[name].items() if k != "preset"}
        write_config(cfg, dict(changes, **{"output.report": False}), before,
                     GOLDEN[name].get("preset", "quick"))
        dirs = []
        for label, src in (("before", before), ("after", after)):
            out = work / f"{name}-{label}"
            run(src, cfg, out)
            dirs.append(out)
        for table, na, nb, verdict in compare(*dirs):
            same &= verdict == "identical"
            print(f"{name:11s} {table:15s} {na:10d} {nb:10d}  {verdict}", flush=True)
    print(f"\nruns in {work}")
    sys.exit(0 if same else 1)


if __name__ == "__main__":
    main()
