"""One quasistatic step as a typed record: the step table's schema in one place.

`StepRecord` has one field per column of ``steps.csv``, in the table's order, each with what
it holds (the documentation's column reference is generated from these). The experiment
builds one record per step and hands it to its reporters (`granslip.io.reporters`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np


def _column(doc: str):
    return field(metadata={"doc": doc})


@dataclass(frozen=True)
class StepRecord:
    """A row of the step table."""

    seed: int = _column("the packing's seed")
    cycle: int = _column("compression-decompression cycle, from 0")
    measured: int = _column(
        "1 if the cycle is measured, 0 in the conditioning cycles "
        "(discard_cycles)")
    direction: str = _column("'compress' or 'decompress': the leg")
    step: int = _column("quasistatic step within the leg, from 0")
    strain: float = _column("compressive strain of the walls' gap since the start, 1 - h/h0")
    strain_step: float = _column(
        "the strain the step applied (compressive > 0, so < 0 on decompression)")
    height: float = _column("gap between the compression walls' centre lines (length)")
    phi: float = _column(
        "packing fraction: disk area of the free disks over the area between "
        "the walls")
    pressure: float = _column("P = tr(sigma)/2 from the contact stress tensor (force per length)")
    p_over_p0: float = _column("P / P0 with P0 = kn, the theory's dimensionless pressure")
    sxx: float = _column("stress tensor sigma_xx (force per length)")
    syy: float = _column("stress tensor sigma_yy")
    sxy: float = _column("(sigma_xy + sigma_yx)/2")
    z: float = _column("mean coordination of the free non-rattler disks")
    z_all: float = _column("mean coordination of all free disks (rattlers included)")
    rattlers: int = _column(
        "free disks with fewer than slips.rattler_contacts contacts (removed "
        "recursively)")
    contacts: int = _column("touching contacts (free-free and free-wall)")
    mean_overlap: float = _column("mean overlap of the load-bearing contacts (length)")
    overlap_change: float = _column(
        "relative fall of the total overlap of the load-bearing contacts the "
        "step started from")
    mobilized: int = _column(
        "free-free contacts at the Coulomb limit, |F_t| >= mu F_n (1 - "
        "slips.mobilized_eps), at the end of the step")
    slips_contacts: int = _column(
        "distinct contacts Coulomb-truncated at some timestep of the step")
    slips_onsets: int = _column("stick-to-slip transitions in the step")
    slips_new: int = _column("slipped contacts that were not mobilized when the step started")
    slips_moved: int = _column("contacts whose plastic slip in the step exceeds slips.moved_length")
    slips_repeated: int = _column("slipped contacts that had slipped in the previous step too")
    slipped_fraction: float = _column(
        "slips_contacts over the contacts that touched during the step")
    slip_distance: float = _column("plastic slip of the step summed over contacts (length)")
    friction_work: float = _column(
        "energy friction dissipated in the step, sum of mu F_n times the slip")
    clusters: int = _column("slip clusters of the step (slipped contacts sharing a free disk)")
    largest_cluster: int = _column("slipped contacts in the largest cluster")
    relax_steps: int = _column("timesteps the step took (relaxations, correctors, undone attempts)")
    refinements: int = _column("times the step was undone and redone at half the strain")
    jump: int = _column("1 if the step stayed beyond its band after the refinements (a jump)")
    events: int = _column("contact events crossed (event stepper)")
    linear_solves: int = _column("solves with the tangent stiffness (event stepper)")
    fallback: str = _column(
        "event stepper: why the step first left the linear path for damped dynamics; "
        "'instability:unstable' (a mode of negative stiffness), 'instability:vanishing' (a "
        "zero mode, a mechanism), 'instability:flutter' (a complex pair of the "
        "non-symmetric tangent), 'instability:statuses' (no consistent contact statuses), "
        "or 'numerical:WHY' (none of these: moves, floppy, corrector, changes, singular); "
        "empty where it did not")
    dynamics_corrections: int = _column(
        "event stepper: failed Newton correctors that damped dynamics completed without "
        "leaving the path (no free disk moved beyond slips.avalanche_length): not fallbacks")
    perturbation: float = _column("largest net force right after the strain, over <F_c>")
    force_tol: float = _column("the force tolerance the step was settled to, over <F_c>")
    converged: int = _column("1 if the relaxation reached static equilibrium within its budget")
    unjammed: int = _column("1 if the packing unjammed in the step (P or Z below the floors)")
    leg_end: str = _column(
        "on a leg's last step, why it ended: 'p_max' or 'strain_max' (a compression that "
        "reached its turnaround), 'unjammed', 'p_floor' or 'z_floor' (a decompression that "
        "reached unjamming: the relaxation found it unjammed, P fell below p_floor P_turn, "
        "or the non-rattler Z below z_floor), or 'step_budget' (cut: the leg's step budget "
        "ran out first, protocol.max_steps_per_leg); empty on every other step, so a leg "
        "without one did not end (the run stopped in it)")
    ke: float = _column("translational kinetic energy per free disk at the end, over <F_c> a")
    ke_rot: float = _column("rotational kinetic energy per free disk at the end, over <F_c> a")
    force_residual: float = _column(
        "largest net contact force on a free disk at the end, over <F_c>")
    torque_residual: float = _column("largest net contact torque on a free disk, over <F_c> <R>")
    sliding_contacts: int = _column("contacts Coulomb-truncated at the last evaluation")
    worst_particle: int = _column(
        "tag of the free disk with the largest residual over its tolerance")
    miss_cause: str = _column(
        "why a relaxation missed its budget (spin, rattler, sliding, slow); "
        "empty when it did not")
    top_wall_force: float = _column("push of the packing on the top wall along +y (force)")
    snapshot: str = _column("name of the step's snapshot files under snapshots/ (empty: none)")
    wall_time: float = _column("wall-clock seconds of the step (not reproducible)")
    dynamics_time: float = _column(
        "of them, seconds inside the compiled timestep loops (not reproducible)")
    sliding_end: int = _column(
        "contacts (wall contacts included) at the Coulomb limit at the end of "
        "the step, within slips.mobilized_eps: n_sl, the sliding population")
    started_sliding: int = _column(
        "of them, contacts that were not at the limit when the step started")
    stopped_sliding: int = _column(
        "contacts at the limit when the step started that are no longer (below "
        "it, or opened)")
    elastic_energy: float = _column(
        "energy stored in the contact springs at the end of the step, normal and "
        "tangential (force x length)")
    elastic_tangential: float = _column(
        "of it, in the tangential springs (Hertz: at the current stiffness, which has no "
        "potential)")
    work_imposed: float = _column(
        "work of the step's imposed moves (the strain; the event stepper's moves): the "
        "elastic energy each move stored before its truncations")
    energy_truncated: float = _column(
        "spring energy the Coulomb truncations of the step removed: what sliding "
        "dissipated (friction_work is mu F_n times the slip, the same to first order)")
    energy_damped: float = _column(
        "energy the contact dashpots and the relaxation's damping (viscous, Cundall, or "
        "FIRE's velocity mixing) dissipated in the step")
    energy_dashpots: float = _column("of it, by the contact dashpots (gamman, gammat)")
    energy_residual: float = _column(
        "work_imposed - change of elastic_energy - change of kinetic energy - "
        "energy_truncated - energy_damped: zero up to the integrator's O(dt^2) for Hooke "
        "contacts; for Hertz also the work of the Mindlin stiffness changing under a "
        "loaded spring")

    def as_row(self) -> dict:
        # the fields are scalars: no deep copy (`dataclasses.asdict`) on every step
        return {name: getattr(self, name) for name in COLUMNS}


COLUMNS = tuple(f.name for f in fields(StepRecord))
COLUMN_DOCS = {f.name: f.metadata["doc"] for f in fields(StepRecord)}
# wall-clock seconds of the step, and of them inside the compiled timestep loops
TIMING_COLUMNS = ("wall_time", "dynamics_time")

# clusters.csv: one row per slip cluster of a decompression step
CLUSTER_COLUMNS = ("seed", "cycle", "direction", "step", "pressure", "size", "particles", "rg",
                   "x", "y")
CLUSTER_DOCS = {
    "seed": "the packing's seed", "cycle": "cycle", "direction": "'decompress'",
    "step": "the step", "pressure": "P at the end of the step",
    "size": "slipped contacts in the cluster", "particles": "free disks in the cluster",
    "rg": "radius of gyration of its contact points (length)",
    "x": "centre of its contact points, x", "y": "centre, y",
}


# avalanches.csv: one row per avalanche (a decompression step that jumped)
AVALANCHE_COLUMNS = ("seed", "cycle", "step", "p_start", "pressure", "strain", "strain_step",
                     "jump_size", "energy_released", "energy_truncated", "energy_damped",
                     "started_sliding", "stopped_sliding", "opened", "closed", "grains",
                     "rg", "largest_cluster", "max_nonaffine", "participation", "extent",
                     "cores", "x", "y", "snapshot")
AVALANCHE_DOCS = {
    "seed": "the packing's seed", "cycle": "cycle", "step": "the decompression step",
    "p_start": "P at the start of the step (the onset)",
    "pressure": "P at its end", "strain": "compressive strain at its end",
    "strain_step": "the strain the step applied (< 0)",
    "jump_size": "the step's measured change over the policy's target (overlap change / eta,"
                 " or pressure change / eta)",
    "energy_released": "elastic energy lost beyond the work of the strain: work_imposed - "
                       "change of elastic_energy",
    "energy_truncated": "of it, dissipated by sliding contacts",
    "energy_damped": "of it, removed by the dashpots and the relaxation's damping",
    "started_sliding": "contacts at the Coulomb limit at the end that were not at the start",
    "stopped_sliding": "contacts at the limit at the start that are no longer",
    "opened": "contacts touching at the start and not at the end",
    "closed": "contacts touching at the end and not at the start",
    "grains": "free disks whose non-affine displacement exceeds slips.avalanche_length",
    "rg": "radius of gyration of those disks (their start positions; length)",
    "largest_cluster": "disks in the largest cluster of them connected by contacts",
    "max_nonaffine": "the largest non-affine displacement of a free disk (length)",
    "participation": "participation number of the non-affine field, (sum d^2)^2 / sum d^4 "
                     "over the free disks: how many disks the rearrangement effectively "
                     "moves (grains also counts its elastic far field above the threshold)",
    "extent": "radius of gyration of the free disks weighted by d^4 (the participation "
              "number's weight), at the step's start: the size of the rearranging core",
    "cores": "its rearranging cores (rows of cores.csv; slips.core_threshold, core_disks)",
    "x": "centre of the moved disks, x", "y": "centre, y",
    "snapshot": "its snapshot in the seed's snapshots/ folder (LAMMPS dump files; the "
                "particles' file has the non-affine displacement as columns dxna, dyna)",
}

# cores.csv: one row per rearranging core of an avalanche (`protocol.avalanche.nonaffine_cores`)
CORE_COLUMNS = ("seed", "cycle", "step", "pressure", "p_start", "jump_size", "core", "disks",
                "rg", "d2min", "max_nonaffine", "x", "y")
CORE_DOCS = {
    "seed": "the packing's seed", "cycle": "cycle", "step": "the avalanche's step",
    "pressure": "P at the end of the step", "p_start": "P at its start",
    "jump_size": "the step's (as in avalanches.csv)",
    "core": "the core's rank in its step (0: the largest D2min)",
    "disks": "disks of the core: connected through their first shells, with D2min at least "
             "slips.core_threshold times the core's largest",
    "rg": "their radius of gyration (at the step's end, as its snapshot shows; length)",
    "d2min": "the core's largest D2min (Falk-Langer; length^2)",
    "max_nonaffine": "the largest non-affine displacement of its disks (length)",
    "x": "centre of its disks, x", "y": "centre, y",
}


# a leg's ends (`StepRecord.leg_end`): the targets it may reach, and the cut
LEG_TARGETS = {"compress": ("p_max", "strain_max"), "decompress": ("unjammed", "p_floor",
                                                                   "z_floor")}
STEP_BUDGET = "step_budget"


@dataclass(frozen=True)
class LegEnd:
    """How a leg of a step table ended: ``end`` is its last row's ``leg_end`` ('' where the
    table has no such row: the run stopped in the leg), at ``step`` and ``pressure``."""

    seed: int
    cycle: int
    direction: str
    end: str
    step: int
    pressure: float

    @property
    def reached(self) -> bool:
        return self.end in LEG_TARGETS.get(self.direction, ())

    def sentence(self) -> str:
        how = {STEP_BUDGET: "cut by its step budget", "": "not finished"}.get(
            self.end, f"reached {self.end}")
        return (f"seed {self.seed} cycle {self.cycle} {self.direction}: {how} after "
                f"{self.step + 1} steps, at P = {self.pressure:.4g}")


def leg_ends(table: dict) -> list[LegEnd] | None:
    """How each leg of ``table`` (columns as arrays) ended, in table order; None for a
    table written before the step table said so (granslip 0.3 and older)."""
    if "leg_end" not in table:
        return None
    seed, cycle, direction = table["seed"], table["cycle"], table["direction"]
    if len(seed) == 0:
        return []
    # a leg's rows are contiguous (a seed's table is written in order; joined, seed by seed)
    starts = np.r_[True, (seed[1:] != seed[:-1]) | (cycle[1:] != cycle[:-1])
                   | (direction[1:] != direction[:-1])]
    last = np.r_[np.flatnonzero(starts)[1:] - 1, len(seed) - 1]
    return [LegEnd(int(seed[k]), int(cycle[k]), str(direction[k]), str(table["leg_end"][k]),
                   int(table["step"][k]), float(table["pressure"][k])) for k in last]


def columns_markdown() -> str:
    """The tables' reference of the documentation
    (``docs/reference/columns.md``)."""
    out = ["# Table columns", "",
           "Generated from `granslip.protocol.record` (`python docs/generate.py` regenerates "
           "this page; a test checks it is current).",
           "", "## steps.csv: one row per quasistatic step", "", "| column | meaning |",
           "| --- | --- |"]
    out += [f"| `{c}` | {COLUMN_DOCS[c]} |" for c in COLUMNS]
    out += ["", "## clusters.csv: one row per slip cluster of a decompression step", "",
            "| column | meaning |", "| --- | --- |"]
    out += [f"| `{c}` | {CLUSTER_DOCS[c]} |" for c in CLUSTER_COLUMNS]
    out += ["", "## avalanches.csv: one row per avalanche (a decompression step that jumped)",
            "", "| column | meaning |", "| --- | --- |"]
    out += [f"| `{c}` | {AVALANCHE_DOCS[c]} |" for c in AVALANCHE_COLUMNS]
    out += ["", "## cores.csv: one row per rearranging core of an avalanche", "",
            "| column | meaning |", "| --- | --- |"]
    out += [f"| `{c}` | {CORE_DOCS[c]} |" for c in CORE_COLUMNS]
    return "\n".join(out) + "\n"


def deterministic_rows(path) -> list[str]:
    """The lines of a step table without its timing columns: what two runs of the same
    config and seed must reproduce exactly."""
    lines = Path(path).read_text().splitlines()
    head = lines[0].split(",")
    drop = {head.index(c) for c in TIMING_COLUMNS if c in head}
    return [",".join(c for n, c in enumerate(line.split(",")) if n not in drop)
            for line in lines]


