"""The run configuration: a TOML file, validated on load.

Every choice that changes the science (strain step, damping, relaxation tolerances, the slip
definition) is a field here, and every run directory stores the resolved config it ran with.
Unknown keys, wrong types and non-physical values are rejected with the field's name and a fix.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

import tomli_w
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from granslip.engine.laws import MODELS, ContactLaw
from granslip.engine.timestep import default_timestep, stable_timestep


class Strict(BaseModel):
    # unknown keys, and NaN or infinity anywhere (TOML writes them as nan, inf), are errors
    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)


class System(Strict):
    n: int = Field(500, ge=16, description="number of free disks (half of diameter 1, "
                   "half 1.4, unit mass)")
    box: tuple[float, float] = Field((57.0, 102.0), description="box (width, height) for "
                                     "N = 4000; both scale with sqrt(N / 4000)")
    side_walls: Literal["particles", "periodic"] = Field(
        "particles", description="the sides perpendicular to the compression: walls of "
        "particles (the paper) or periodic")
    wall_diameter: float = Field(1.0, gt=0, description="diameter of wall particles")
    wall_spacing: float = Field(0.5, gt=0, description="centre spacing of wall particles, in "
                                "wall diameters (< 1: overlapping, a bumpy, frictional surface)")
    density: float | None = Field(None, gt=0, description="unset: unit mass per disk (the "
                                  "paper); set: mass = density * pi r^2 (area density)")
    inertia: Literal["disk", "sphere"] = Field("disk", description="I = m r^2/2 (disk) or "
                                               "2/5 m r^2 (sphere, LAMMPS' default)")
    phi_init: float = Field(0.75, gt=0.1, lt=0.84, description="the box height is extended "
                            "if needed so the random initial placement is at most this dense")
    placement_overlap: float = Field(0.02, gt=0, le=0.2, description="largest overlap (in "
                                     "diameters) allowed by the random initial placement")


class Contact(Strict):
    model: str = Field(
        "hertz", description="contact law, one of the registered laws (granslip.engine.laws): "
        + "; ".join(f"'{m.name}': {m.description}" for m in MODELS.values()))
    kn: float = Field(1.0e4, gt=0, description="normal stiffness (LAMMPS kn); P0 = kn")
    kt: float | None = Field(None, gt=0, description="tangential stiffness; default 2/7 kn")
    gamman: float = Field(50.0, ge=0, description="normal damping (LAMMPS gamman)")
    gammat: float | None = Field(None, ge=0, description="tangential damping; default gamman/2")
    xmu: float = Field(0.1, ge=0, description="friction coefficient mu")
    dampflag: Literal[0, 1] = Field(1, description="LAMMPS dampflag: 0 switches the "
                                    "tangential damping off")
    limit_damping: bool = Field(False, description="LAMMPS limit_damping: no attractive "
                                "normal force from the damping")

    @field_validator("model")
    @classmethod
    def _registered(cls, value: str) -> str:
        if value not in MODELS:
            raise ValueError(f"'{value}' is not a contact law; use "
                             + " or ".join(f"'{m}'" for m in MODELS))
        return value

    def law(self) -> ContactLaw:
        return ContactLaw(model=self.model, kn=self.kn, kt=self.kt, gamman=self.gamman,
                          gammat=self.gammat, xmu=self.xmu, dampflag=self.dampflag,
                          limit_damping=self.limit_damping)


class Integration(Strict):
    dt: float | None = Field(None, gt=0, description="timestep; default the contact time "
                             "at max_overlap divided by 50")
    max_overlap: float = Field(0.05, gt=0, le=0.5, description="largest overlap (in "
                               "diameters) the timestep must resolve; larger overlaps stop "
                               "the run")
    skin: float = Field(0.3, gt=0, le=2.0, description="Verlet skin")
    threads: int = Field(1, ge=1, le=256, description="threads of the timestep loop, at most: "
                         "each run of it uses one thread or this many, whichever has been "
                         "faster lately (another process holding a core makes more threads "
                         "slower); the numbers are the same for every count")


class Relax(Strict):
    method: Literal["damped", "fire", "cundall"] = Field(
        "damped", description="relaxation to static equilibrium: 'damped' = dynamics with "
        "global viscous damping (the paper's method, LAMMPS fix viscous); 'cundall' = "
        "dynamics with Cundall's local non-viscous damping (LAMMPS fix damping/cundall, YADE's "
        "NewtonIntegrator damping); 'fire' = FIRE with rotations, see granslip.engine.fire")
    viscous: float = Field(0.5, gt=0, description="global viscous damping gamma_v (damped, "
                           "constant schedule): F -= gamma_v v")
    viscous_rotation: float = Field(
        0.0, ge=0, description="rotational viscous damping gamma_r on free disks, tau -= "
        "gamma_r omega (LAMMPS fix viscous/sphere), with 'damped' or 'cundall'. Without it only "
        "friction removes spin: with undamped contacts (gamman = 0 or dampflag = 0) spinning "
        "rattlers keep rubbing their neighbours and relaxations may never settle")
    cundall_linear: float = Field(0.7, ge=0, lt=1, description="cundall: F_k *= 1 - "
                                  "gamma_l sign(F_k v_k) per component (PFC's default 0.7)")
    cundall_angular: float = Field(0.7, ge=0, lt=1, description="cundall: tau *= 1 - "
                                   "gamma_a sign(tau omega)")
    viscous_schedule: Literal["constant", "critical"] = Field(
        "constant", description="damped: 'constant' uses viscous; 'critical' sets gamma_v at "
        "every relaxation to critical_fraction times the critical damping 2 m omega_min of the "
        "slowest mode, omega_min = pi a sqrt(k/m) / H, from the current mean contact stiffness "
        "k and wall gap H (Hertz contacts soften as P falls, so the damping falls with them)")
    critical_fraction: float = Field(0.5, gt=0, le=5, description="'critical' schedule: "
                                     "this fraction of the slowest mode's critical damping")
    adaptive_dt: bool = Field(True, description="damped, cundall: set the timestep of each "
                              "relaxation from the current largest overlap (dt_fraction of "
                              "its contact time), never below integration.dt")
    dt_fraction: float = Field(
        0.2, gt=0, le=0.3, description="largest timestep as a fraction of the shorter of the "
        "contact and damping times at the current largest overlap (fire, and damped with "
        "adaptive_dt); Hertz at N = 4000: 0.4 is at the edge of stability, 0.5 blows up")
    fire_n_delay: int = Field(5, ge=0, description="FIRE: steps of positive power before "
                              "the timestep grows")
    fire_f_inc: float = Field(1.1, gt=1, le=2, description="FIRE: timestep growth")
    fire_f_dec: float = Field(0.5, gt=0, lt=1, description="FIRE: timestep shrink on a stop")
    fire_alpha0: float = Field(0.1, gt=0, lt=1, description="FIRE: velocity mixing")
    fire_f_alpha: float = Field(0.99, gt=0, lt=1, description="FIRE: decay of the mixing")
    check_every: int = Field(25, ge=1, description="timesteps between convergence tests: a "
                             "quick test on the last timestep's forces; when it passes, a "
                             "full check on a read-only force evaluation decides")
    full_check_every: int = Field(250, ge=1, description="timesteps between full checks while "
                                  "the quick test fails (they also test unjamming and refresh "
                                  "the adaptive timestep)")
    max_steps: int = Field(200_000, ge=1, description="timestep budget of one relaxation")
    tolerance: Literal["fixed", "step"] = Field(
        "fixed", description="'fixed': the tolerances below; 'step': for every quasistatic "
        "step the force and torque tolerances are step_tolerance times the step's own "
        "perturbation (the largest net force the strain caused, over <F_c>) where smaller, "
        "ke_tol with the square of the ratio: a tiny step is relaxed well below what it "
        "perturbed, not accepted unrelaxed")
    step_tolerance: float = Field(0.1, gt=0, le=1, description="'step' tolerance: fraction "
                                  "of the step's perturbation")
    refinement_tolerance: Literal["planned", "own"] = Field(
        "planned", description="'step' tolerance of a jump's refinement and of the event "
        "stepper's fallback to dynamics: 'planned', the planned step's, so the jump test "
        "compares equally deep relaxations; 'own', their own strain's (before 0.3: the deeper "
        "relaxation frees what a sliding region lagged, counted as a jump)")
    ke_tol: float = Field(1e-9, gt=0, description="translational kinetic energy per free "
                          "particle, in units of <F_c> a (mean contact force times diameter)")
    force_tol: float = Field(1e-3, gt=0, description="largest net force on a free particle "
                             "over the mean contact force")
    torque_tol: float = Field(1e-3, gt=0, description="largest net torque over <F_c> <R>")

    @property
    def holds_planned(self) -> bool:  # a step's re-settlings keep its planned tolerances
        return self.refinement_tolerance == "planned"

    def damping(self):
        """The post-force damping of the relaxation dynamics (FIRE steers velocities
        itself and uses none)."""
        from granslip.engine.damping import Damping

        if self.method == "cundall":
            return Damping(viscous_rotation=self.viscous_rotation,
                           cundall_linear=self.cundall_linear,
                           cundall_angular=self.cundall_angular)
        if self.method == "fire":
            return Damping()
        return Damping(viscous=self.viscous, viscous_rotation=self.viscous_rotation)


class Protocol(Strict):
    strain_mode: Literal["affine", "wall"] = Field(
        "affine", description="affine: free particles follow the strain step affinely "
        "before relaxing; wall: only the moving wall is displaced")
    affine_shear: bool = Field(
        False, description="true: the step's imposed displacement loads the tangential "
        "springs as the same motion integrated in time would (the quasistatic path, what "
        "linear response follows); false: it only moves positions, as LAMMPS fix deform "
        "remap x, so the affine part of each contact's tangential displacement never reaches "
        "its spring (granslip 0.1 and the paper presets)")
    stepper: Literal["relax", "event"] = Field(
        "relax", description="'relax': strain step, then damped relaxation; 'event': linear "
        "response of the static packing between contact events, damped dynamics only where "
        "that path fails (granslip.protocol.steppers.event): the reference without a relaxation "
        "transient, slower than 'relax' except for steps eta <= 1e-4 near the turnaround "
        "(README, event-driven stepping)")
    event_down_to: float = Field(0.0, ge=0, lt=1, description="stepper 'event': the relax "
                                 "stepper takes a leg's steps below P = event_down_to * Pmax")
    event_conditioning: bool = Field(True, description="stepper 'event': false gives the "
                                     "conditioning cycles' decompressions to the relax stepper")
    moving_walls: Literal["top", "both"] = Field("top", description="which compression "
                                                  "walls move")
    compress_strain_step: float = Field(5e-4, gt=0, lt=0.1, description="strain of one "
                                        "compression step")
    decompress_step: Literal["strain", "overlap", "pressure", "pressure_drop"] = Field(
        "strain", description="size of a decompression step: 'strain' = "
        "decompress_strain_step every step (the paper); 'overlap' = the step that lowers the "
        "mean overlap of the load-bearing contacts by the fraction step_fraction (predicted "
        "from the previous step's measured rate; the first from the affine estimate); "
        "'pressure' = the step with Delta P / P = step_fraction; 'pressure_drop' = the step "
        "with the same Delta P = step_fraction * P_turn every step (see "
        "granslip.protocol.step_policies)")
    decompress_strain_step: float = Field(1e-4, gt=0, lt=0.1, description="strain of one "
                                          "decompression step ('strain' mode)")
    step_fraction: float = Field(0.01, gt=0, lt=0.5, description="'overlap' and 'pressure' "
                                 "modes: the relative change of every step")
    rate_window: Literal["all", "smooth"] = Field(
        "all", description="the steps whose median rate predicts the next: 'all', the last "
        "three; 'smooth', those of them not kept as jumps (a jump's change is a "
        "rearrangement's, its strain a refinement's), also the bound's factor-2 reference")
    step_fraction_band: float = Field(
        0.3, gt=0, le=1, description="'overlap', 'pressure': a step that changes its "
        "quantity by more than (1 + band) step_fraction is undone and redone at half the "
        "strain, at most jump_refinements times; one that still does holds an avalanche that "
        "no smaller step splits and is kept, marked 'jump' in the step table")
    jump_refinements: int = Field(0, ge=0, le=20, description="a step beyond the band is "
                                  "redone at half the strain this many times before it is "
                                  "kept as a jump")
    min_strain_step: float = Field(1e-9, gt=0, description="'overlap', 'pressure': bounds "
                                   "of a predicted step")
    max_strain_step: float = Field(1e-2, gt=0, lt=0.1, description="largest predicted step")
    loose_strain_step: float = Field(2e-3, gt=0, lt=0.1, description="compression step "
                                     "while the packing is loose: until a relaxation of the "
                                     "leg reaches static equilibrium at P >= p_floor * p_max "
                                     "(nothing is measured there)")
    loose_relax_time: float = Field(
        30.0, gt=0, description="relaxation budget while loose, in simulated time (15 "
        "damping times 1/viscous at the default): below jamming there is no static state to "
        "wait for, and at the jamming point P decays towards the floor for up to 50,000 "
        "timesteps per step (measured, N = 4000), so jamming is crossed in loose steps; "
        "such a step is recorded as unjammed, and a compression never turns around on one")
    loose_exit: float = Field(
        0.02, gt=0, le=1, description="the loose phase ends at the first relaxation that "
        "reaches static equilibrium at P >= p_floor * p_max, or that ends at P >= "
        "loose_exit * p_max without, its non-rattler Z at least z_floor (tight tolerances "
        "may never let a loose relaxation converge; the Z test keeps the transient of the "
        "placement's overlaps from ending it); near the jamming point P fluctuates about "
        "the floor, and a phase that ended there would wait at jamming in regular steps "
        "(measured: 4.6-6x the first compression's timesteps with loose_exit = p_floor, "
        "paper-hertz)")
    refine_below: float = Field(0.1, ge=0, le=1, description="below P = refine_below * "
                                "Pmax the decompression step is multiplied by refine_factor")
    refine_factor: float = Field(
        1.0, gt=0, le=1, description="1 keeps the step uniform; a smaller step makes more "
        "steps, and each step has its own slips, so N_s depends on it")
    p_max: float | None = Field(2.18, gt=0, description="turn around at this pressure")
    p_max_tolerance: float = Field(
        0.05, gt=0, le=1, description="a compression step that ends more than this fraction "
        "above p_max is undone and redone at half the strain (up to max_refinements times), "
        "so the turnaround lands within it; a turnaround above it anyway is an error in the "
        "log and the results")
    max_refinements: int = Field(12, ge=0, le=40, description="halvings of a compression "
                                 "step that overshoots p_max, at most")
    strain_max: float | None = Field(None, gt=0, lt=0.9, description="or at this "
                                     "compressive strain (if p_max is not set)")
    p_floor: float = Field(1e-3, gt=0, lt=1, description="unjamming: P below p_floor * Pmax")
    z_floor: float = Field(2.0, ge=0, description="unjamming: non-rattler Z below this "
                           "(while P is below settling_pressure)")
    settling_pressure: float = Field(
        0.02, gt=0, le=1, description="a relaxation whose packing carries P above this share "
        "of its leg's pressure scale (p_max compressing, P_turn decompressing) is jammed and "
        "settling, never unjammed by its non-rattler Z: the rattler removal of a state in "
        "motion can strip a jammed network (granslip.protocol.relaxation.Unjamming)")
    cycles: int = Field(3, ge=1, description="compression-decompression cycles per packing")
    discard_cycles: int = Field(2, ge=0, description="first cycles discarded as "
                                "conditioning")
    max_steps_per_leg: int | None = Field(
        None, ge=1, description="step budget of a leg: a leg that reaches it is cut (its "
        "last row's leg_end is 'step_budget'; the fits leave it out). Unset: 3 times the "
        "steps its schedule needs, estimated from the strain steps, decompress_step, p_max "
        "and p_floor, + 100 (granslip.protocol.leg_budget); a budget below 3/4 of that "
        "estimate is refused")

    @model_validator(mode="after")
    def _turnaround(self):
        if self.p_max is None and self.strain_max is None:
            raise ValueError("protocol: set p_max (a pressure) or strain_max (a strain) to "
                             "turn the compression around")
        if self.min_strain_step >= self.max_strain_step:
            raise ValueError(f"protocol.min_strain_step ({self.min_strain_step:g}) must be "
                             f"below protocol.max_strain_step ({self.max_strain_step:g})")
        if self.stepper == "event" and not self.affine_shear:
            raise ValueError("protocol.stepper = 'event' follows the quasistatic path, which "
                             "loads the tangential springs by every displacement: set "
                             "protocol.affine_shear = true (a 'relax' run to compare with "
                             "needs it too)")
        if self.discard_cycles >= self.cycles:
            raise ValueError(f"protocol.discard_cycles ({self.discard_cycles}) must be less "
                             f"than protocol.cycles ({self.cycles}), or nothing is measured")
        return self


class Slips(Strict):
    count: Literal["contacts", "onsets", "new", "moved"] = Field(
        "contacts", description="what the analysis counts as the slips of a step: "
        "'contacts' = distinct contacts that reached the Coulomb limit during the step; "
        "'onsets' = stick-to-slip transitions (a contact that stays at the limit while it "
        "slides counts once; one that flickers counts each time); 'new' = contacts that "
        "reached the limit and were not mobilized (within mobilized_eps) in the equilibrium "
        "the step started from; 'moved' = contacts whose plastic slip in the step exceeds "
        "moved_length. Every measure is in the step table, with slip_distance (the plastic "
        "slip, summed over contacts) and friction_work (the energy friction dissipated)")
    moved_length: float = Field(1e-7, gt=0, description="'moved': plastic slip (in diameters) "
                                "above which a contact slid in the step (one flickering at "
                                "the limit by round-off-sized increments did not)")
    mobilized_eps: float = Field(1e-3, ge=0, lt=1, description="mobilized contact: |F_t| >= "
                                 "mu F_n (1 - eps)")
    rattler_contacts: Annotated[int, Field(ge=1)] | Literal["auto"] = Field(
        "auto", description="free particles with fewer contacts are rattlers (removed "
        "recursively); 'auto': d + 1 = 3 for frictionless disks (contact.xmu = 0, whose "
        "stable particles need 3 contacts), 2 with friction (a frictional disk can be held "
        "by 2 contacts)")
    avalanche_length: float = Field(
        1e-3, gt=0, description="an avalanche (a decompression step that jumped) moves the free "
        "disks whose non-affine displacement in the step exceeds this (in diameters): a smooth "
        "step of relative size eta moves them by about eta times an overlap; the event "
        "stepper's damped dynamics that move no disk beyond it are a correction, not a fallback")
    core_threshold: float = Field(
        0.1, gt=0, le=1, description="an avalanche's cores (cores.csv): connected disks "
        "whose D2min (the misfit of the best local affine map of the step's displacements "
        "over their first shell) passes this share of the step's largest, each then "
        "holding the disks above this share of its own largest")
    core_disks: int = Field(3, ge=1, description="a core is found where this many disks pass "
                            "the threshold (a lone disk above it is noise)")


class Output(Strict):
    snapshot_every: int = Field(10, ge=0, description="contact-resolved snapshot every k "
                                "quasistatic steps (0: only at turnaround and leg ends)")
    snapshot_dlnp: float = Field(0.0, ge=0, description="also a snapshot whenever ln P "
                                 "changed by this much since the last one (0: off); with "
                                 "snapshot_every = 0 a leg's snapshots do not grow as 1/eta")
    checkpoint_seconds: float = Field(30.0, ge=0, description="longest time between checkpoints, s")
    report: bool = Field(True, description="write the report at the end of the run")
    clusters: bool = Field(True, description="write clusters.csv, a row per slip cluster of a "
                           "step (at small steps a run's largest file; false: header only)")
    energy_balance: bool = Field(
        True, description="book each step's energy balance (work_imposed, energy_truncated, "
        "energy_damped, energy_dashpots, energy_residual, and the avalanches' energies): the "
        "dissipation of the dashpots, the damping and the sliding contacts is booked inside "
        "the timestep loop, at a cost in its speed (docs/performance.md); false: those "
        "columns are NaN, every other number is the same")


class Config(Strict):
    seeds: list[int] = Field([1], min_length=1, description="one independent packing per seed")

    @field_validator("seeds")
    @classmethod
    def _distinct(cls, seeds: list[int]) -> list[int]:
        twice = sorted({s for s in seeds if seeds.count(s) > 1})
        if twice:
            raise ValueError(f"seed(s) {', '.join(map(str, twice))} appear more than once: a "
                             "seed is one packing, and a second copy would count its legs "
                             "twice as independent; give distinct seeds")
        return seeds
    system: System = System()
    contact: Contact = Contact()
    integration: Integration = Integration()
    relax: Relax = Relax()
    protocol: Protocol = Protocol()
    slips: Slips = Slips()
    output: Output = Output()

    @model_validator(mode="after")
    def _timestep(self):
        law = self.contact.law()
        bound = stable_timestep(law, self.integration.max_overlap)
        default = default_timestep(law, self.integration.max_overlap)
        if self.integration.dt is not None and self.integration.dt > bound:
            raise ValueError(
                f"integration.dt = {self.integration.dt:g} exceeds the stability bound "
                f"{bound:.3g} set by contact.kn = {law.kn:g} at an overlap of "
                f"integration.max_overlap = {self.integration.max_overlap:g}; use dt <= "
                f"{bound:.3g} (or leave dt unset for {default:.3g})")
        from granslip.protocol.leg_budget import problems

        if found := problems(self):
            raise ValueError("; and ".join(found))
        return self

    @property
    def rattler_contacts(self) -> int:
        """The rattler rule in force (`Slips.rattler_contacts`, 'auto' resolved)."""
        rule = self.slips.rattler_contacts
        return rule if rule != "auto" else (3 if self.contact.xmu == 0 else 2)

    def canonical(self) -> Config:
        """This config with every 'auto' resolved: configs that run the same physics compare
        equal."""
        return self.with_changes({"slips.rattler_contacts": self.rattler_contacts})

    @property
    def dt(self) -> float:
        return self.integration.dt or default_timestep(self.contact.law(),
                                                       self.integration.max_overlap)

    # -- the Python API's constructors ------------------------------------------------------
    @classmethod
    def preset(cls, name: str) -> Config:
        """A preset: ``quick``, ``paper-hertz`` or ``paper-hooke``."""
        return preset(name)

    @classmethod
    def load(cls, path) -> Config:
        """A TOML config file, validated."""
        return load(path)

    def with_changes(self, changes: dict) -> Config:
        """A validated copy with ``changes`` applied: dotted keys as in a sweep file, e.g.
        ``{"system.n": 1000, "protocol.p_max": 1.0}``; the original is unchanged."""
        data = self.model_dump(mode="json")
        for dotted, value in changes.items():
            set_dotted(data, dotted, value)
        return from_dict(data, "with_changes")

    def dump(self) -> str:
        """The config as TOML (what a run directory's config.toml holds)."""
        return dump(self)


def set_dotted(data: dict, dotted: str, value, source: str = "") -> None:
    """Set the key ``dotted`` ("section.key", or a top-level key) of a config's data to
    ``value``: how a sweep and `Config.with_changes` change a config. An unknown key is an
    error naming it."""
    node, keys = data, dotted.split(".")
    where = f"{source} key " if source else ""
    for k in keys[:-1]:
        if not isinstance(node.get(k), dict):
            raise ConfigError(f"{where}'{dotted}': '{k}' is not a config section")
        node = node[k]
    if keys[-1] not in node:
        raise ConfigError(f"{where}'{dotted}': no such config key (granslip config --preset "
                          "quick prints every key)")
    node[keys[-1]] = value


class ConfigError(ValueError):
    pass


def _format_errors(err: ValidationError, source: str) -> str:
    lines = [f"{source}: invalid configuration"]
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"]) or "(top level)"
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "extra_forbidden":
            msg = "unknown key; remove it or check its spelling (granslip config --preset " \
                  "quick prints every key)"
        lines.append(f"  {loc}: {msg}")
    return "\n".join(lines)


def load(path) -> Config:
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    if not data:
        raise ConfigError(f"{path}: the file sets nothing (every value would be a default, "
                          "which is rarely what a run means); start from a full, commented "
                          f"config: granslip config --preset quick > {path}")
    return from_dict(data, str(path))


def from_dict(data: dict, source: str = "config") -> Config:
    try:
        return Config.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_format_errors(exc, source)) from None


def dump(cfg: Config) -> str:
    return tomli_w.dumps(cfg.model_dump(mode="json", exclude_none=True))


PRESETS = ("quick", "paper-hertz", "paper-hooke")


def preset_source(name: str) -> str:
    """The preset file's text (values only; `config_text.preset_text` adds the meanings)."""
    if name not in PRESETS:
        raise ConfigError(f"preset '{name}': choose one of {', '.join(PRESETS)}")
    return resources.files("granslip").joinpath(f"presets/{name}.toml").read_text()


def preset(name: str) -> Config:
    return from_dict(tomllib.loads(preset_source(name)), f"preset {name}")
