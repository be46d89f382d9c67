"""The study store: the data behind a study, kept in the repository, one compact file per
sweep point (``docs/studies/data/<study>/<point>.json.gz``).

A point's file holds what its studies read, at a size that does not grow with the step:

* ``legs``: every measured decompression leg, **condensed** to at most `MAX_NODES` of its
  steps, evenly spaced in step number (every k-th step and the last; a leg of fewer steps
  whole), so that a fit over a leg's steps (ψ, γ) sees the same steps, thinned. At a node
  it keeps the state (P, strain, φ, Z, ...) of that step and the sums of every slip
  measure, of the strain and of the contacts that started and stopped sliding since the
  previous node: what the studies sum over steps (N_s, rates per unit strain and per ln P,
  counts per step) is kept exactly at the nodes; ``steps`` is the leg's real number of
  steps (C). Whether the leg reached its target (`slips.decompression_legs`' ``whole``)
  travels with it.
* ``avalanches`` and ``cores``: the rows of the measured legs' avalanche and core tables.
* ``summary``: the point's results (`report.Analysis`) as its run directory gave them.
* ``config``, the version that ran it and the one that stored it (with its git commit).

`write_point` stores a finished run directory, `StoredPoint` reads a file back as a computed
`report.Analysis` (its legs the condensed ones), and `stored_config_matches` lets a sweep skip
a point whose stored config is the point's, so that a grid is completed point by point, in
several runs, on several machines. `granslip study STORE` regenerates the studies' tables
and figures from a store.
"""

from __future__ import annotations

import gzip
import json
import subprocess
from pathlib import Path

import numpy as np

from granslip import __version__
from granslip import config as config_mod
from granslip.analysis.report import Analysis
from granslip.analysis.run_summary import TABLE_SUMMARY
from granslip.analysis.slips import MEASURE_COLUMNS
from granslip.io.lammps import atomic_write_text
from granslip.io.rundir import read_table

FORMAT = 1
MAX_NODES = 400
# per-step columns of a leg kept as the node step's own value, and those summed between nodes
STATE = ("pressure", "strain", "phi", "z", "mobilized", "contacts", "rattlers", "mean_overlap",
         "sliding_end", "slipped_fraction", "overlap_change")
SUMMED = ("strain_step", "started_sliding", "stopped_sliding", "relax_steps", "wall_time")
DIGITS = 9  # significant digits a stored float keeps


def _round(values) -> list:
    return [float(f"{v:.{DIGITS}g}") for v in np.asarray(values, dtype=float)]


def condense(leg: dict) -> dict:
    """A leg of `slips.decompression_legs` at most `MAX_NODES` of its steps (the module)."""
    n = len(leg["pressure"])
    stride = -(-n // MAX_NODES)
    nodes = np.unique(np.r_[np.arange(stride - 1, n, stride), n - 1])
    bounds = np.r_[0, nodes + 1]

    def summed(values):
        cum = np.cumsum(np.asarray(values, dtype=float))
        return _round(np.diff(np.r_[0.0, cum[nodes]]))

    return {
        "seed": leg["seed"], "cycle": leg["cycle"], "p_max": leg["p_max"],
        "steps": leg["steps"], "whole": leg["whole"], "cut": leg["cut"],
        "step_count": [int(k) for k in np.diff(bounds)],
        "state": {k: _round(leg[k][nodes]) for k in STATE if k in leg},
        "summed": {k: summed(leg[k]) for k in SUMMED if k in leg},
        "measures": {k: summed(v) for k, v in leg["measures"].items()},
    }


def expand(stored: dict, count: str, run: str) -> dict:
    """A condensed leg as a leg of `slips.decompression_legs`: one "step" per node, whose
    summed columns are the sums since the previous node and ``step_count`` its steps."""
    leg = {"run": run, **{k: stored[k] for k in ("seed", "cycle", "p_max", "steps", "whole",
                                                   "cut")}}
    leg.update({k: np.array(v) for k, v in stored["state"].items()})
    leg.update({k: np.array(v) for k, v in stored["summed"].items()})
    leg["measures"] = {k: np.array(v) for k, v in stored["measures"].items()}
    leg["slips"] = leg["measures"][count]
    leg["cumulative"] = np.cumsum(leg["slips"])
    leg["step_count"] = np.array(stored["step_count"])
    return leg


def code_version() -> dict:
    """The installed granslip's version and, from a git checkout, its commit (with
    ``dirty`` where the package's files in the work tree differ from it)."""
    here = Path(__file__).resolve().parents[1]  # the package
    out = {"granslip_version": __version__, "commit": None, "dirty": None}
    try:
        def git(*args):
            return subprocess.run(["git", *args], cwd=here, capture_output=True, text=True,
                                  timeout=10, check=True).stdout.strip()

        out["commit"] = git("rev-parse", "HEAD")
        out["dirty"] = bool(git("status", "--porcelain", "--untracked-files=no", "--", "."))
    except (OSError, subprocess.SubprocessError):
        pass
    return out


def _rows(path: Path, discard_cycles: int) -> dict:
    """The measured legs' rows of a record table, as columns and rows (JSON-able)."""
    if not path.exists():
        return {"columns": [], "rows": []}
    table = read_table(path)
    if not table:  # the header alone: the run recorded none
        return {"columns": path.read_text().splitlines()[0].split(","), "rows": []}
    keep = np.asarray(table["cycle"]) >= discard_cycles
    columns = list(table)
    cols = [table[c][keep] for c in columns]
    rows = [[float(f"{v:.{DIGITS}g}") if isinstance(v, float | np.floating) else str(v)
             for v in row] for row in zip(*cols)]
    return {"columns": columns, "rows": rows}


def point_path(store: Path, name: str) -> Path:
    return Path(store) / f"{name}.json.gz"


def write_point(run_dir, store, name: str) -> Path:
    """Store the finished run directory ``run_dir`` as the point ``name`` of ``store``."""
    run_dir = Path(run_dir)
    a = Analysis([run_dir], include_cut=True).compute()
    meta = json.loads((run_dir / "meta.json").read_text())
    discard = a.cfg.protocol.discard_cycles
    try:
        summary = Analysis([run_dir]).compute().results
    except ValueError:  # no leg reached its target: the legs say how they ended
        summary = {k: a.results[k] for k in TABLE_SUMMARY}
    data = {
        "format": FORMAT, "point": name, "config": a.cfg.model_dump(mode="json"),
        "ran_with": {"granslip_version": meta.get("granslip_version"),
                     "started": meta.get("started")},
        "stored_with": code_version(), "count_columns": MEASURE_COLUMNS,
        "summary": summary, "legs": [condense(leg) for leg in a.legs],
        "avalanches": _rows(run_dir / "avalanches.csv", discard),
        "cores": _rows(run_dir / "cores.csv", discard),
    }
    path = point_path(store, name)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(data, separators=(",", ":"), default=float)
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(gzip.compress(text.encode(), mtime=0))
    tmp.replace(path)
    return path


def read_point(path) -> dict:
    try:
        data = json.loads(gzip.decompress(Path(path).read_bytes()))
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a study store file ({exc})") from None
    if data.get("format") != FORMAT:
        raise ValueError(f"{path}: study store format {data.get('format')}, this granslip "
                         f"reads {FORMAT}")
    return data


def stored_config_matches(store, name: str, cfg) -> bool:
    """Whether ``store`` holds the point ``name`` with the config ``cfg``."""
    path = point_path(store, name)
    if not path.exists():
        return False
    stored = config_mod.from_dict(read_point(path)["config"], str(path))
    return stored.canonical() == cfg.canonical()


class StoredPoint(Analysis):
    """A point of a study store as a computed `report.Analysis`: the statistics of its
    condensed legs (``legs``, ``curve``, ``fit``, ``exponents``, ``results``); what came from
    the step tables (cost, relaxations, provenance) is the stored summary's. Panels that need
    the tables or snapshots (hysteresis, force chains) are not available."""

    def __init__(self, path, **kw):
        super().__init__([], **kw)
        self.path = Path(path)
        self.name = self.path.name.removesuffix(".json.gz")

    def _read(self) -> None:
        data = self.data = read_point(self.path)
        self.cfg = config_mod.from_dict(data["config"], str(self.path))
        self.configs = [self.cfg]
        self.count = self.count or self.cfg.slips.count
        self.tables = []
        self._select([expand(leg, self.count, str(self.path)) for leg in data["legs"]])
        self._summary = {k: data["summary"][k] for k in TABLE_SUMMARY}

    def has_records(self, table: str) -> bool:
        return bool(self.data[table]["columns"])

    def records(self, table: str) -> dict[str, np.ndarray]:
        """The stored rows of ``table`` ('avalanches' or 'cores') as columns (the measured
        legs' rows: what the studies read)."""
        t = self.data[table]
        if not t["rows"]:
            return {}
        return {c: np.array([row[k] for row in t["rows"]]) for k, c in enumerate(t["columns"])}


def stored_points(store) -> list[StoredPoint]:
    """Every point of ``store``, computed, in the order of their names."""
    paths = sorted(Path(store).glob("*.json.gz"))
    if not paths:
        raise FileNotFoundError(f"{store}: no stored points (*.json.gz)")
    return [StoredPoint(p).compute() for p in paths]


def write_index(store) -> Path:
    """``index.json`` of a store: each point's config digest, size and versions, for a
    reader who wants to see what is there without opening every file."""
    store = Path(store)
    entries = []
    for p in sorted(store.glob("*.json.gz")):
        data = read_point(p)
        entries.append({"point": data["point"], "bytes": p.stat().st_size,
                        "legs": len(data["legs"]), "ran_with": data["ran_with"],
                        "stored_with": data["stored_with"]})
    path = store / "index.json"
    atomic_write_text(path, json.dumps(entries, indent=1) + "\n")
    return path


def fits_table(points) -> str:
    """The paper's fit of every point, N_s/C = A [1 - (P/Pmax)^x], beside the theory's x and
    the paper's values (markdown)."""
    from granslip.analysis.html import markdown_table
    from granslip.analysis.schedules import interval_text

    rows = []
    for a in points:
        r = a.results
        f, paper = r["fit"], r["paper"]
        ci = f["A_ci95_bootstrap"]
        rows.append([f"{r['contact_model']}, {r['N']}", str(r["legs"]), f"{r['C']:.0f}",
                     interval_text((f["x"], f["x_ci95_bootstrap"]), 3),
                     interval_text((f["A_over_C"], None if ci is None else
                                    [v / r["C"] for v in ci]), 4),
                     f"{r['theory']['x']:.3g}", f"{paper['x']:g}, {paper['A']:g}"])
    return "\n".join(markdown_table(
        ["law, N", "legs", "C", "x [95 %]", "A of N_s/C [95 %]", "x theory", "paper: x, A"],
        rows)) + "\n"


def _schedule_tables(points, sliding: bool = True) -> str:
    from granslip.analysis.schedules import ScheduleStudy

    study = ScheduleStudy().compute([(a.name, a) for a in points])
    return study.table_markdown(sliding=sliding)


def _avalanche_tables(points) -> str:
    """The rearranging avalanches of the points that recorded them (relative steps)."""
    from granslip.analysis.avalanches import AvalancheStudy

    chosen = [(a.name, None, a) for a in points
              if a.cfg.protocol.decompress_step in ("overlap", "pressure")]
    return AvalancheStudy(rearranging=True).compute(chosen).table_markdown()


def _quasistatic_tables(points) -> str:
    """Per law and N, the points in relative steps from large η to small: N_s/C at the end,
    each η against the next larger one paired by packing and cycle, the slipped fraction,
    and the paper's x (the uniform strain step beside them as reference)."""
    from granslip.analysis import quasistatic as qs
    from granslip.analysis.html import markdown_table
    from granslip.analysis.schedules import interval_text

    groups: dict = {}
    for a in points:
        groups.setdefault((a.cfg.contact.model, a.cfg.system.n, a.cfg.relax.viscous,
                           a.cfg.protocol.stepper), []).append(a)
    out = []
    for (law, n, viscous, stepper), group in sorted(groups.items(), key=lambda kv: str(kv[0])):
        relative = sorted((a for a in group if a.cfg.protocol.decompress_step == "overlap"),
                          key=lambda a: -a.cfg.protocol.step_fraction)
        uniform = [a for a in group if a.cfg.protocol.decompress_step == "strain"]
        rows, previous = [], None
        for a in uniform + relative:
            legs, pc = a.legs, a.cfg.protocol
            step = (f"Δε = {pc.decompress_strain_step:g}" if pc.decompress_step == "strain"
                    else f"η = {pc.step_fraction:g}")
            paired = (qs.paired_difference(previous.legs, legs, qs.leg_ns_over_c)
                      if previous is not None and a in relative else None)
            change = "" if paired is None else (
                interval_text((100 * paired["change"], None if paired["change_ci95"] is None
                               else [100 * v for v in paired["change_ci95"]]), 2)
                + f" % ({paired['lower']} of {paired['pairs']} lower, "
                f"p = {paired['sign_test_p']:.2g})")
            rows.append([step, str(len(legs)), f"{a.results['C']:.0f}",
                         interval_text(qs.ns_over_c(legs), 3), change,
                         f"{qs.slipped_fraction_in_window(legs):.3f}",
                         interval_text((a.x, a.x_interval), 2)])
            if a in relative:
                previous = a
        out += [f"**{law}, N = {n}** (viscous = {viscous:g}, {stepper} stepper)", ""]
        out += markdown_table(["step", "legs", "C", "N_s/C (end)",
                               "against the larger η, paired", "slipped fraction (max)",
                               "x"], rows) + [""]
    return "\n".join(out)


TABLES = {"schedules": _schedule_tables, "fits": fits_table, "avalanches": _avalanche_tables,
          "quasistatic": _quasistatic_tables,
          "schedule-exponents": lambda points: _schedule_tables(points, sliding=False)}


def study_markdown(store, kind: str) -> str:
    """The tables of kind ``kind`` (a key of `TABLES`) made from the points of ``store``:
    what a study page shows between ``<!-- study-store: STORE KIND -->`` and
    ``<!-- /study-store -->`` (``python docs/generate.py`` fills them in)."""
    if kind not in TABLES:
        raise ValueError(f"study tables '{kind}': choose one of {', '.join(TABLES)}")
    return TABLES[kind](stored_points(store))

