"""The ``granslip`` command."""

from __future__ import annotations

import argparse
import sys
import time


def _cmd_md(args) -> int:
    from granslip.engine import ContactLaw, Simulation, measure
    from granslip.engine.damping import Damping
    from granslip.io import lammps

    law = ContactLaw.from_lammps(args.pair)
    periodic = tuple(b == "p" for b in args.boundary.split())
    if len(periodic) != 2:
        raise SystemExit("--boundary: give two letters, e.g. 'p p' or 'p f'")
    if args.fix_freeze and not args.freeze_types:
        raise SystemExit("--fix-freeze: name the frozen types with --freeze-types T ...")
    state = lammps.read_data(args.datafile, periodic=periodic, disc=args.disc,
                             freeze_types=args.freeze_types or ())
    gl, ga = args.cundall or (0.0, 0.0)
    damping = Damping(viscous=args.viscous, viscous_rotation=args.viscous_sphere,
                      cundall_linear=gl, cundall_angular=ga)
    sim = Simulation(state, law, dt=args.timestep, skin=args.skin, damping=damping, energy=False,
                     threads=args.threads, wall_takes_free_mass=args.fix_freeze)
    sim.setup()
    dump = open(args.dump, "w") if args.dump else None
    cdump = open(args.dump_contacts, "w") if args.dump_contacts else None
    every = args.dump_every or max(args.run, 1)

    def write_frames():
        if dump:
            dump.write(lammps.dump_custom_frame(state))
        if cdump:
            cdump.write(lammps.dump_local_frame(state, measure.contacts(sim)))

    t0 = time.perf_counter()
    try:
        write_frames()
        done = 0
        while done < args.run:
            n = min(every - state.step % every, args.run - done)
            sim.run(n)
            done += n
            if state.step % every == 0 or done == args.run:
                write_frames()
    finally:
        for fh in (dump, cdump):
            if fh:
                fh.close()
    wall = time.perf_counter() - t0
    rate = state.n * args.run / wall if wall > 0 else float("inf")
    print(f"granslip md: {args.run} steps of {state.n} disks ({law.to_lammps()}) in "
          f"{wall:.3f} s, {rate:.3g} particle-steps/s, {sim.neighbor_builds} neighbor builds")
    return 0


def _cmd_config(args) -> int:
    from granslip import config_text

    sys.stdout.write(config_text.preset_text(args.preset))
    return 0


def _cmd_run(args) -> int:
    from granslip import config
    from granslip.protocol import experiment

    if args.resume:
        if args.config or args.preset:
            raise SystemExit("granslip run --resume RUN_DIR takes no config: the run "
                             "directory holds it")
        out = args.resume
        cfg = None
    else:
        if bool(args.config) == bool(args.preset):
            raise SystemExit("granslip run: give a CONFIG.toml or --preset NAME (and --out)")
        if not args.out:
            raise SystemExit("granslip run: --out RUN_DIR is required")
        cfg = config.load(args.config) if args.config else config.preset(args.preset)
        out = args.out
    if args.add_seeds and not args.resume:
        raise SystemExit("granslip run: --add-seeds goes with --resume RUN_DIR, the run to "
                         "add packings to")
    try:
        if args.add_seeds:
            table = experiment.add_seeds(out, args.add_seeds, workers=args.workers)
        else:
            table = experiment.run(cfg, out, resume=bool(args.resume), workers=args.workers)
    except KeyboardInterrupt:
        print(f"\ninterrupted: everything up to the last checkpoint is kept; continue with "
              f"'granslip run --resume {out}'", file=sys.stderr)
        return 130
    cfg = config.load(f"{out}/config.toml")
    if cfg.output.report and not args.no_report:
        from granslip.analysis import report

        _say_report(report.write_report([out]))
    print(f"table: {table}")
    return 0


def _cmd_report(args) -> int:
    from granslip.analysis import report

    path = report.write_report(args.run_dirs, out=args.out, include_cut=args.include_cut)
    _say_report(path)
    return 0


def _say_report(path) -> None:
    """Where the report is, and what it could not draw."""
    import json

    print(f"report: {path}")
    not_drawn = json.loads(path.with_name("results.json").read_text()).get("not_drawn", {})
    for what, why in not_drawn.items():
        print(f"report: not drawn: {what}: {why}", file=sys.stderr)


def _cmd_sweep(args) -> int:
    from granslip import sweep

    results = sweep.run_sweep(args.sweep, args.out, scheduler=args.scheduler,
                              workers=args.workers, store=args.store)
    failed = [r for r in results if r["status"] == "failed"]
    for r in results:
        print(f"{r['point']}: {r['status']}" + (f" — {r['error']}" if "error" in r else ""))
    if not args.no_report:
        from granslip.analysis.sweep_report import sweep_report

        path = sweep_report(args.out)
        for name in ("schedules.md", "avalanches.md"):
            table = path.parent / name
            if table.exists():
                print(table.read_text())
        print(f"report: {path}")
    return 1 if failed else 0


def _cmd_study(args) -> int:
    from granslip.analysis.sweep_report import store_report

    out = store_report(args.store, args.out)
    for table in sorted(out.glob("*.md")):
        print(table.read_text())
    print(f"tables, figures and results.json: {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from granslip import __version__

    p = argparse.ArgumentParser(prog="granslip", description=__doc__)
    p.add_argument("--version", action="version", version=f"granslip {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    md = sub.add_parser("md", help="run a LAMMPS data file with LAMMPS' granular pair syntax")
    md.add_argument("datafile")
    md.add_argument("--pair", required=True,
                    help="e.g. 'gran/hertz/history 2e5 NULL 500 NULL 0.5 1'")
    md.add_argument("--timestep", type=float, required=True)
    md.add_argument("--run", type=int, required=True, help="number of timesteps")
    md.add_argument("--viscous", type=float, default=0.0, help="fix viscous gamma")
    md.add_argument("--viscous-sphere", type=float, default=0.0, metavar="G",
                    help="fix viscous/sphere gamma: torque -= G omega")
    md.add_argument("--cundall", type=float, nargs=2, metavar=("GL", "GA"),
                    help="fix damping/cundall gamma_lin gamma_ang (local damping)")
    md.add_argument("--freeze-types", type=int, nargs="+", metavar="T",
                    help="atom types that never move (a wall group left out of the "
                    "integrator); they must be at rest in the data file")
    md.add_argument("--fix-freeze", action="store_true",
                    help="the frozen types are also a LAMMPS 'fix freeze' group: contacts "
                    "with them take the moving particle's mass as effective mass")
    md.add_argument("--disc", action="store_true", help="disk inertia (fix nve/sphere disc)")
    md.add_argument("--skin", type=float, default=0.3, help="neighbor skin (neighbor bin)")
    md.add_argument("--boundary", default="p p", help="'p p', 'p f', 'f p' or 'f f'")
    md.add_argument("--dump", help="dump custom file (id type x y vx vy omegaz fx fy tqz "
                    "radius)")
    md.add_argument("--dump-every", type=int, default=0)
    md.add_argument("--dump-contacts", help="per-contact dump local file")
    md.add_argument("--threads", type=int, default=1)
    md.set_defaults(func=_cmd_md)

    cf = sub.add_parser("config", help="print a full, commented config to start from")
    cf.add_argument("--preset", default="quick", help="quick, paper-hertz or paper-hooke")
    cf.set_defaults(func=_cmd_config)

    run = sub.add_parser("run", help="compression-decompression cycles from a config")
    run.add_argument("config", nargs="?", help="CONFIG.toml")
    run.add_argument("--preset", help="run a preset directly (quick, paper-hertz, "
                     "paper-hooke)")
    run.add_argument("--out", help="run directory to create")
    run.add_argument("--resume", metavar="RUN_DIR", help="continue an interrupted run")
    run.add_argument("--add-seeds", type=int, nargs="+", metavar="SEED",
                     help="with --resume: run these packings too (the run's own are kept)")
    run.add_argument("--no-report", action="store_true", help="skip the report at the end")
    run.add_argument("--workers", type=int, help="processes running seeds side by side "
                     "(default: one per core); the numbers do not depend on it")
    run.set_defaults(func=_cmd_run)

    sw = sub.add_parser("sweep", help="a grid of runs over a base config, then one report")
    sw.add_argument("sweep", help="SWEEP.toml")
    sw.add_argument("--out", required=True, help="sweep directory")
    sw.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786 "
                    "(default: local processes)")
    sw.add_argument("--workers", type=int,
                    help="local processes (default: one per core); with fewer points "
                    "than processes, each point's packings share the spare ones")
    sw.add_argument("--no-report", action="store_true")
    sw.add_argument("--store", help="a study store folder: finished points are stored there, "
                    "and points it holds with their config are not run (overrides the sweep "
                    "file's store)")
    sw.set_defaults(func=_cmd_sweep)

    st = sub.add_parser("study", help="the studies' tables and figures from a study store "
                        "(docs/studies/data/<study>)")
    st.add_argument("store", help="the store folder")
    st.add_argument("--out", help="output folder (default runs/study-<STORE's name>)")
    st.set_defaults(func=_cmd_study)

    rp = sub.add_parser("report", help="figures, fits and report.html from run directories")
    rp.add_argument("run_dirs", nargs="+")
    rp.add_argument("--out", help="report folder (default RUN_DIR/report)")
    rp.add_argument("--include-cut", action="store_true",
                    help="keep the measured legs that did not reach their target (cut by "
                    "their step budget, unfinished) in the fits and figures")
    rp.set_defaults(func=_cmd_report)
    return p


def _headless_plots() -> None:
    """The command writes figures to files: the non-interactive backend, for this process
    and the workers it starts (the library leaves the choice to its user, so that a
    notebook can show its figures). Set, not imported: a run without a report never loads
    matplotlib."""
    import os

    os.environ["MPLBACKEND"] = "Agg"


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.func in (_cmd_run, _cmd_report, _cmd_sweep, _cmd_study):
        _headless_plots()
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, FileExistsError, RuntimeError, MemoryError) as exc:
        print(f"granslip: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
