"""What the step tables say of runs beyond their decompression legs: where they came from,
how their relaxations went, where the time went, where the compressions turned around (the
`TABLE_SUMMARY` keys of a report's results, which a stored point keeps as they were)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def made_by(run_dir: Path) -> dict:
    """The version that started a run and the seeds added to it later (its meta.json)."""
    path = run_dir / "meta.json"
    meta = json.loads(path.read_text()) if path.exists() else {}
    return {"granslip_version": meta.get("granslip_version"), "started": meta.get("started"),
            "seeds_added": meta.get("seeds_added", [])}


TABLE_SUMMARY = ("runs", "made_by", "relaxations_not_converged",
                 "relaxation_steps_per_quasistatic_step", "cost", "cpu_seconds",
                 "turnarounds_above_tolerance")


def table_summary(run_dirs, tables, configs) -> dict:
    """What the step tables say of the runs beyond their legs (the `TABLE_SUMMARY` keys of
    the results): provenance, relaxations, where the time went, turnarounds."""
    return {
        "runs": [str(d) for d in run_dirs],
        "made_by": {str(d): made_by(d) for d in run_dirs},
        "relaxations_not_converged": int(sum(
            np.sum((t["converged"] == 0) & (t["unjammed"] == 0)) for t in tables)),
        "relaxation_steps_per_quasistatic_step": float(np.mean(np.concatenate(
            [t["relax_steps"] for t in tables]))),
        "cost": cost(tables),
        "cpu_seconds": float(sum(np.sum(t["wall_time"]) for t in tables)),
        "turnarounds_above_tolerance": turnarounds_above(tables, configs),
    }


def cost(tables) -> dict:
    """Where the time went, per leg direction: quasistatic steps x timesteps per step x time
    per timestep. ``seconds`` is the steps' wall time (with their checks, measurements and
    snapshots), ``dynamics_seconds`` the part inside the compiled timestep loops; both are
    summed over seeds, so with several workers they are CPU time, not the run's wall time."""
    out = {}
    for direction in ("compress", "decompress"):
        rows = [t["direction"] == direction for t in tables]
        steps = np.concatenate([t["relax_steps"][m] for t, m in zip(tables, rows)])
        wall = np.concatenate([t["wall_time"][m] for t, m in zip(tables, rows)])
        # tables of granslip 0.1 have no dynamics_time column
        dyn = np.concatenate([t["dynamics_time"][m] if "dynamics_time" in t
                              else np.full(np.count_nonzero(m), np.nan)
                              for t, m in zip(tables, rows)])
        legs = sum(len({(s, c) for s, c in zip(t["seed"][m], t["cycle"][m])})
                   for t, m in zip(tables, rows))
        total = float(steps.sum())
        out[direction] = {
            "legs": int(legs), "quasistatic_steps": int(len(steps)), "timesteps": int(total),
            "timesteps_per_quasistatic_step": total / max(len(steps), 1),
            "seconds": float(wall.sum()), "dynamics_seconds": float(dyn.sum()),
            "microseconds_per_timestep": 1e6 * float(wall.sum()) / max(total, 1.0),
            "dynamics_microseconds_per_timestep": 1e6 * float(dyn.sum()) / max(total, 1.0)}
    return out


def turnarounds_above(tables, configs) -> list[dict]:
    """Compression legs that turned around above p_max (1 + p_max_tolerance)."""
    out = []
    for t, cfg in zip(tables, configs):
        pc = cfg.protocol
        if pc.p_max is None:
            continue
        comp = t["direction"] == "compress"
        for seed, cycle in sorted({(int(s_), int(c)) for s_, c in zip(t["seed"][comp],
                                                                     t["cycle"][comp])}):
            m = comp & (t["seed"] == seed) & (t["cycle"] == cycle)
            p_turn = float(t["pressure"][m][np.argmax(t["step"][m])])
            if p_turn > pc.p_max * (1.0 + pc.p_max_tolerance):
                out.append({"seed": seed, "cycle": cycle, "P_turn": p_turn,
                            "p_max": pc.p_max})
    return out


def join_tables(tables: list[dict]) -> dict:
    keys = tables[0].keys()
    joined = {k: np.concatenate([t[k] for t in tables]) for k in keys}
    # seeds from different runs stay apart
    offset = 0
    seeds = []
    for t in tables:
        seeds.append(t["seed"] + offset)
        offset += int(t["seed"].max()) + 1
    joined["seed"] = np.concatenate(seeds)
    return joined
