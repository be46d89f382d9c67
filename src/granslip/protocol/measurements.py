"""The measurements of a quasistatic step: the equilibrium a step starts from (`StepStart`,
`start_step`), the packing at its end (`measure_packing`), the step's energy balance and
the overlap guard.

One *quasistatic step* (`granslip.protocol.quasistatic_step`): reset the slip marks, choose
the step's strain (`granslip.protocol.step_policies`), apply it and settle
(`granslip.protocol.steppers`: damped relaxation, or the event-driven stepper), then measure
(`measure_packing`). The slips
of the step are the contacts the force kernel truncated at any timestep of the step: counted
exactly, not sampled.

A *leg* is one compression (P from ~0 up to Pmax) or one decompression (Pmax down to
unjamming). Cycles alternate them; the first ``discard_cycles`` are conditioning.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from granslip.engine import measure
from granslip.engine.simulation import Simulation
from granslip.engine.state import DAMPING, DASHPOTS, TRUNCATIONS, PairList
from granslip.protocol.packing import TOP, Walls


@nb.njit(cache=True, inline="always")
def _clipped_overlap(x, radius, shift, i, j, p):
    """Pair p's overlap, clipped at 0, as `measure.pair_overlaps` computes it."""
    bx, by = measure.branch_vector(x, shift, i, j, p)
    return max((radius[i] + radius[j]) - np.hypot(bx, by), 0.0)


@nb.njit(cache=True)
def _overlaps_now(sorted_keys, order, tag, x, radius, pi, pj, shift):
    """Per start contact (in the start's order) its overlap now, clipped at 0 (0: no longer
    a listed pair); overlaps as `measure.pair_overlaps` computes them."""
    now = np.zeros(sorted_keys.shape[0])
    for p in range(pi.shape[0]):
        i = pi[p]
        j = pj[p]
        a, b = tag[i], tag[j]
        key = (np.int64(min(a, b)) << 32) | np.int64(max(a, b))
        k = np.searchsorted(sorted_keys, key)
        if k < sorted_keys.shape[0] and sorted_keys[k] == key:
            now[order[k]] = _clipped_overlap(x, radius, shift, i, j, p)
    return now


@nb.njit(cache=True)
def _overlaps_at(pairs, x, radius, pi, pj, shift):
    """`_overlaps_now` where the pair list is still the start's: the start contacts are
    the pairs ``pairs`` of it."""
    now = np.empty(pairs.shape[0])
    for k in range(pairs.shape[0]):
        p = pairs[k]
        now[k] = _clipped_overlap(x, radius, shift, pi[p], pj[p], p)
    return now


@dataclass(frozen=True)
class StepStart:
    """The load-bearing contacts of the equilibrium a step starts from (by pair key, and by
    index into the pair list ``pairs`` of then) and their overlaps, what the step's overlap
    change is measured on; its elastic and kinetic energy, the start of the step's energy
    balance; the contacts mobilized there (a redo of the step resets its slip marks with
    them); and what an avalanche is measured against (`protocol.avalanche`): the particles'
    tags and unwrapped positions in tag order (`tags`, `x`), the walls' gap (bottom y,
    height) and the keys of the touching contacts."""

    keys: np.ndarray
    overlap: np.ndarray
    elastic: float = 0.0
    kinetic: float = 0.0
    mobilized: np.ndarray | None = None  # pairs (list indices) at the Coulomb limit there
    state_tags: np.ndarray | None = None  # the particles' tags, in the state's order then
    state_x: np.ndarray | None = None  # and their unwrapped positions
    gap: tuple[float, float] | None = None
    contact_keys: np.ndarray | None = None
    pairs: PairList | None = None  # the state's pair list then
    pair_index: np.ndarray | None = None  # the contacts' indices into it

    def __post_init__(self) -> None:
        object.__setattr__(self, "_total", float(self.overlap.sum()))

    @functools.cached_property
    def _by_key(self) -> tuple[np.ndarray, np.ndarray]:
        order = np.argsort(self.keys, kind="stable")
        return order, self.keys[order]

    @functools.cached_property
    def _tag_order(self) -> np.ndarray:
        return np.argsort(self.state_tags, kind="stable")

    @property
    def tags(self) -> np.ndarray | None:
        """The particles' tags, sorted."""
        return None if self.state_tags is None else self.state_tags[self._tag_order]

    @property
    def x(self) -> np.ndarray | None:
        """The particles' unwrapped positions, in tag order."""
        return None if self.state_x is None else self.state_x[self._tag_order]

    def overlap_change(self, state) -> float:
        """The relative fall of these contacts' total overlap, sum(d0 - d1) / sum(d0), with
        d1 = 0 for a contact that opened. Measured on the same contacts, it does not jump
        when a contact opens or forms (a mean over the current contacts does)."""
        total = self._total
        if not total:
            return 0.0
        c = state.pairs
        if c is self.pairs and self.pair_index is not None:  # no rebuild since: same pairs
            now = _overlaps_at(self.pair_index, state.x, state.radius, c.i, c.j, c.shift)
        else:
            order, sorted_keys = self._by_key
            now = _overlaps_now(sorted_keys, order, state.tag, state.x, state.radius, c.i,
                                c.j, c.shift)
        return (total - float(now.sum())) / total


@dataclass(frozen=True)
class StepEnd:
    """What a step measured of the state it ended in: the step's measurements (`StepRecord`'s
    measured columns) and the packing and energies they came from, which are also the start
    of the next step if nothing moves the state in between (`start_step`'s ``end``)."""

    measurements: dict
    packing: measure.Packing
    elastic: float
    kinetic: float


def measure_packing(sim: Simulation, walls: Walls, cfg, start: StepStart | None = None,
                    evaluation: tuple | None = None) -> StepEnd:
    """Static measurements of the current state (`measure.packing`, from ``evaluation``
    where the caller has one of this state), the slip measures of the step so far
    (`State.slip_counts`), its energy balance (`energy_balance`) and, given the step's
    start, its overlap change."""
    st = sim.state
    pk = measure.packing(sim, walls.area, cfg.rattler_contacts,
                         cfg.slips.mobilized_eps, TOP, evaluation)
    sigma, p = pk.sigma, pk.pressure
    slips = st.slip_counts(cfg.slips.moved_length)
    normal, tangential = measure.elastic_energies(sim)
    kinetic = sum(measure.kinetic_energy(st))
    meas = {
        "phi": pk.phi, "pressure": p,
        "p_over_p0": p / sim.law.p0, "sxx": sigma[0, 0], "syy": sigma[1, 1],
        "sxy": 0.5 * (sigma[0, 1] + sigma[1, 0]), "z": pk.z, "z_all": pk.z_all,
        "rattlers": pk.rattlers, "contacts": pk.contacts,
        "mean_overlap": pk.mean_overlap,
        "overlap_change": start.overlap_change(st) if start is not None else 0.0,
        "mobilized": pk.mobilized,
        "slips_contacts": slips["contacts"], "slips_onsets": slips["onsets"],
        "slips_new": slips["new"], "slips_moved": slips["moved"],
        "slips_repeated": slips["repeated"],
        # over the contacts that touched at some time in the step (those that could slip)
        "slipped_fraction": slips["contacts"] / slips["touched"] if slips["touched"] else 0.0,
        "slip_distance": slips["slip_distance"], "friction_work": slips["friction_work"],
        # the push of the packing on the top wall, outward (+y): positive when compressed
        "top_wall_force": pk.wall_force_y,
        "sliding_end": pk.at_cap, "started_sliding": pk.started,
        "stopped_sliding": pk.stopped,
        **energy_balance(sim, start, normal, tangential, kinetic),
    }
    return StepEnd(meas, pk, normal + tangential, kinetic)


# the balance's columns that only the bookkeeping inside the timestep loop can give
BOOKED = ("work_imposed", "energy_truncated", "energy_damped", "energy_dashpots",
          "energy_residual")


def energy_balance(sim: Simulation, start: StepStart | None, normal: float,
                   tangential: float, kinetic: float) -> dict:
    """The step's energy bookkeeping (`State.energy`), given the elastic energy at its end
    (normal and tangential springs) and the kinetic: the work of its imposed moves, the
    spring energy its Coulomb truncations removed, the energy damped (of it by the contact
    dashpots), and the balance's residual, imposed work - d(elastic) - d(kinetic) -
    truncated - damped; NaN where the simulation does not book them
    (``output.energy_balance``)."""
    st = sim.state
    elastic = normal + tangential
    if not sim.books_energy:
        return {"elastic_energy": elastic, "elastic_tangential": tangential,
                **dict.fromkeys(BOOKED, math.nan)}
    dashpots = float(st.energy[:, DASHPOTS].sum())
    damped = dashpots + float(st.energy[:, DAMPING].sum())
    truncated = float(st.energy[:, TRUNCATIONS].sum())
    residual = math.nan
    if start is not None:
        residual = (st.imposed_work - (elastic - start.elastic) - (kinetic - start.kinetic)
                    - truncated - damped)
    return {"elastic_energy": elastic, "elastic_tangential": tangential,
            "work_imposed": st.imposed_work, "energy_truncated": truncated,
            "energy_damped": damped, "energy_dashpots": dashpots,
            "energy_residual": residual}


def affine_overlap_rate(sim: Simulation, cfg) -> float:
    """The relative rate d ln(sum of overlaps)/d(strain) of the load-bearing contacts under an
    affine uniaxial strain along y (each overlap changes by strain * r_y^2 / r)."""
    con = measure.contacts(sim)
    bearing = measure.coordination(sim.state, con, cfg.rattler_contacts)["load_bearing"]
    if not bearing.any():
        return 1.0
    branch = con.branch[bearing]
    r = np.linalg.norm(branch, axis=1)
    return float(np.sum(branch[:, 1] ** 2 / r) / np.sum(con.overlap[bearing]))


def start_step(sim: Simulation, cfg, walls: Walls | None = None, end: StepEnd | None = None
               ) -> StepStart:
    """Reset the slip marks for a new step, remembering which contacts are mobilized in the
    equilibrium it starts from (so that `slips_new` counts only contacts the step brought to
    the Coulomb limit), and return the step's start (`StepStart`; with ``walls``, what an
    avalanche is measured against too). ``end``: the previous step's `StepEnd`, whose
    measurements are of this very state (nothing moved it since), so it is not evaluated
    again."""
    st = sim.state
    if end is None:
        pk = measure.packing(sim, 1.0, cfg.rattler_contacts, cfg.slips.mobilized_eps)
        elastic, kinetic = measure.elastic_energy(sim), sum(measure.kinetic_energy(st))
    else:
        pk, elastic, kinetic = end.packing, end.elastic, end.kinetic
    start = StepStart(pk.keys[pk.load_bearing], pk.overlap[pk.load_bearing], elastic, kinetic,
                      pk.pair[pk.mobilized_mask], **_avalanche_reference(st, walls, pk.keys),
                      pairs=st.pairs, pair_index=pk.pair[pk.load_bearing])
    st.reset_slip_marks(start.mobilized)
    return start


def _avalanche_reference(st, walls: Walls | None, contact_keys: np.ndarray) -> dict:
    if walls is None:
        return {}
    return {"state_tags": st.tag.copy(), "state_x": st.unwrapped(),
            "gap": (walls.y_bottom, walls.height), "contact_keys": contact_keys}


def check_overlaps(sim: Simulation, max_overlap: float) -> None:
    worst = measure.largest_overlap(sim.state)
    if worst > max_overlap:
        raise RuntimeError(
            f"an overlap of {worst:.3g} diameters exceeds integration.max_overlap = "
            f"{max_overlap:g}: the pressure is too high for this stiffness (lower "
            "protocol.p_max or raise contact.kn), or the strain step is too large")
