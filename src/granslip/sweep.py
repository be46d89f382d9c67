"""Parameter sweeps: a grid over a base config, one run directory per point, on local cores or
on a Dask cluster.

A sweep file::

    base = "quick"                  # a preset name, or a config file (relative to this file)
    name = "scaling"
    [overrides]                     # applied to every point (dotted keys)
    "relax.method" = "fire"
    [grid]                          # the cartesian product of these
    "system.n" = [250, 500, 1000]
    "protocol.p_max" = [1.0, 2.18]
    law = [                         # a value may bundle several keys (and name itself)
      { label = "hertz", "contact.model" = "hertz" },
      { label = "hooke", "contact.model" = "hooke", "protocol.p_max" = 5.7 },
    ]
    [[points]]                      # and/or explicit points
    "contact.model" = "hooke"

Each point is an ordinary run directory under ``OUT/points/<name>``; a point whose run has
finished is skipped on a rerun, one that fails is reported with its error and the others go on.
Every point is a deterministic computation, so the results do not depend on the executor.

With ``store = "FOLDER"`` (or ``granslip sweep --store FOLDER``) every finished point is also
written to that study store (`granslip.analysis.store`), and a point the store already holds
with the same config is not run at all: a grid too large for one machine's afternoon is
completed in parts, and ``granslip study FOLDER`` makes its tables from the store.
"""

from __future__ import annotations

import copy
import itertools
import os
import tomllib
import traceback
from pathlib import Path
from typing import Any

from pydantic import Field

from granslip import config as config_mod
from granslip._workers import run_tasks
from granslip.config import Strict
from granslip.io.lammps import atomic_write_text
from granslip.io.rundir import RunDir


class SweepSpec(Strict):
    base: str = Field("quick", description="preset name or config path")
    name: str = "sweep"
    overrides: dict[str, Any] = Field(default_factory=dict)
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    points: list[dict[str, Any]] = Field(default_factory=list)
    store: str | None = Field(None, description="a study store folder (relative to the sweep "
                              "file): each finished point is stored there, and a point "
                              "stored with its config is not run again "
                              "(granslip.analysis.store)")


def _set(data: dict, dotted: str, value) -> None:
    config_mod.set_dotted(data, dotted, value, "sweep")


def _label(over: dict) -> str:
    parts = []
    for k, v in over.items():
        if isinstance(v, dict):
            parts.append(str(v.get("label", ",".join(f"{kk.split('.')[-1]}={vv}"
                                                      for kk, vv in v.items()))))
        else:
            parts.append(f"{k.split('.')[-1]}={v}")
    return ",".join(parts).replace("/", "_") or "base"


def _apply(data: dict, over: dict) -> None:
    """Overrides of a point: dotted keys, or bundles of them (a grid value that is a table)."""
    for k, v in over.items():
        if isinstance(v, dict):
            for kk, vv in v.items():
                if kk != "label":
                    _set(data, kk, vv)
        else:
            _set(data, k, v)


def load_spec(path) -> tuple[SweepSpec, Path]:
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
        return SweepSpec.model_validate(data), path.parent
    except (tomllib.TOMLDecodeError, ValueError) as exc:
        raise config_mod.ConfigError(f"{path}: {exc}") from None


def expand(spec: SweepSpec, base_dir: Path) -> list[tuple[str, config_mod.Config]]:
    """The sweep's points as (name, validated config)."""
    if spec.base in config_mod.PRESETS:
        base = config_mod.preset(spec.base).model_dump(mode="json")
    else:
        base = config_mod.load(base_dir / spec.base).model_dump(mode="json")
    for k, v in spec.overrides.items():
        _set(base, k, v)
    keys = list(spec.grid)
    combos = [dict(zip(keys, vals)) for vals in itertools.product(*spec.grid.values())]
    combos = combos if keys else []
    combos += [dict(p) for p in spec.points]
    if not combos:
        combos = [{}]
    out = []
    for over in combos:
        data = copy.deepcopy(base)
        _apply(data, over)
        name = _label(over)
        out.append((name, config_mod.from_dict(data, f"sweep point {name}")))
    names = [n for n, _ in out]
    if len(set(names)) != len(names):
        raise config_mod.ConfigError("sweep: two points have the same parameters")
    return out


def _on_the_cluster(tasks: list[tuple]) -> list[str]:
    """A point's packings as tasks of the Dask cluster its own task runs on; that task
    leaves the worker's pool while they run (`distributed.worker_client`)."""
    from distributed import wait, worker_client

    from granslip.protocol.experiment import seed_task

    with worker_client() as client:
        futures = [client.submit(seed_task, *task, pure=False) for task in tasks]
        wait(futures)  # all of them end (and keep their output) before an error is raised
        return client.gather(futures)


def run_point(cfg_data: dict, point_dir: str, workers: int = 1, on_dask: bool = False,
              store: str | None = None) -> dict:
    """Run one point (a task for a process pool or a Dask worker), its packings in
    ``workers`` processes side by side, or as tasks of the Dask cluster. Never raises.

    A point folder that holds a run of this config is resumed (or skipped when done), one of
    this config with fewer seeds gets the others (`experiment.add_seeds`); one that holds a
    run of another config, or anything that is not a run, is left untouched and the point
    fails with the reason. With a ``store``, a finished point is stored there at once."""
    from granslip.protocol import experiment

    point = Path(point_dir)
    rd = RunDir(point)
    try:
        cfg = config_mod.from_dict(cfg_data)
        resume = rd.is_run()
        started = config_mod.load(rd.config_path).canonical() if resume else None
        cfg = cfg.canonical() if resume else cfg
        if resume and started != cfg and not experiment.adds_seeds(started, cfg):
            raise FileExistsError(
                f"{point} holds a run of another config (a point may only gain seeds, "
                "appended to its own); move it away or give the sweep another --out")
        if resume and started == cfg and (point / "steps.csv").exists() and all(
                (point / "seeds" / f"seed_{s}" / "done").exists() for s in cfg.seeds):
            _store(point, store)
            return {"point": point.name, "status": "skipped"}
        where = {"workers": workers, "run_seeds": _on_the_cluster if on_dask else None}
        with open(os.devnull, "w") as devnull:
            if resume and started != cfg:
                experiment.add_seeds(point, cfg.seeds, stream=devnull, **where)
            else:
                experiment.run(None if resume else cfg, point, resume=resume, stream=devnull,
                               **where)
        _store(point, store)
        return {"point": point.name, "status": "done"}
    except Exception as exc:  # a failed point is reported, the sweep goes on
        return {"point": point.name, "status": "failed",
                "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc(limit=5)}


def _store(point: Path, store: str | None) -> None:
    if store:
        from granslip.analysis import store as study_store

        study_store.write_point(point, store, point.name)


def check_sweep_dir(out: Path) -> None:
    """A sweep writes into a new or empty folder, or into a sweep folder (its points then
    resume or are skipped); anything else is refused before anything is written."""
    if not out.exists():
        return
    if not out.is_dir():
        raise FileExistsError(f"{out} is a file, not a sweep directory; choose another --out")
    entries = sorted(p.name for p in out.iterdir())
    if entries and not ((out / "sweep.toml").exists() and (out / "points").is_dir()):
        shown = ", ".join(entries[:3]) + (" ..." if len(entries) > 3 else "")
        raise FileExistsError(f"{out} exists and is not a granslip sweep (it holds "
                              f"{len(entries)} {'entry' if len(entries) == 1 else 'entries'}: "
                              f"{shown}); nothing was written. Choose a new or empty folder "
                              "for --out")


def run_sweep(spec_path, out, scheduler: str | None = None,
              workers: int | None = None, store=None) -> list[dict]:
    """Run every point of the sweep ``spec_path`` into ``out/points/NAME``; returns each
    point's status (done, skipped, failed with the reason). Locally ``workers`` processes
    (default: one per core) run the points, and where there are fewer points than processes
    each point's packings share the spare ones; with ``scheduler`` (a Dask address) each point
    is a task that hands its packings to the cluster. A finished point is skipped, an
    unfinished one resumed, and one whose seeds the sweep file extends gains the others.
    With a ``store`` (or the sweep file's), a point it holds with the point's config is
    "stored" and not run, and every finished point is stored."""
    from granslip.analysis import store as study_store

    spec, base_dir = load_spec(spec_path)
    points = expand(spec, base_dir)
    store = Path(store) if store else (base_dir / spec.store if spec.store else None)
    out = Path(out)
    check_sweep_dir(out)
    (out / "points").mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "sweep.toml", Path(spec_path).read_text())
    stored = [{"point": name, "status": "stored"} for name, cfg in points
              if store and study_store.stored_config_matches(store, name, cfg)]
    points = [(n, c) for n, c in points if n not in {r["point"] for r in stored}]
    tasks = [(cfg.model_dump(mode="json"), str(out / "points" / name)) for name, cfg in points]
    where = str(store.resolve()) if store else None
    if scheduler:
        from distributed import Client

        with Client(scheduler) as client:
            futures = [client.submit(run_point, data, d, 1, True, where, pure=False)
                       for data, d in tasks]
            results = client.gather(futures)
    else:
        if workers is not None and workers < 1:
            raise ValueError(f"--workers: at least 1 process runs the points, got {workers}")
        workers = workers or os.cpu_count() or 1
        # fewer points than processes: the spare ones run each point's packings side by side
        # (a point of slow packings, e.g. the event stepper's, is then not one process long)
        at_once = min(len(tasks), workers)
        tasks = [(data, d, max(1, min(workers // at_once, len(data["seeds"]))), False, where)
                 for data, d in tasks]
        if at_once <= 1:
            results = [run_point(*task) for task in tasks]
        else:
            results = run_tasks("granslip.sweep:run_point", tasks, at_once)
    if store and results:
        study_store.write_index(store)
    results = stored + results
    lines = [f"{r['point']}: {r['status']}" + (f" ({r['error']})" if "error" in r else "")
             for r in results]
    atomic_write_text(out / "status.txt", "\n".join(lines) + "\n")
    return results
