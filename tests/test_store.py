"""The study store: a sweep stores its finished points, skips the points its store holds with
their config, and the studies made from the store are those made from the run directories
(exactly where legs are shorter than the store's grid; sums kept exactly where not)."""

import json
import math

import numpy as np
import pytest
from conftest import TINY

from granslip import cli
from granslip.analysis.report import Analysis
from granslip.analysis.store import MAX_NODES, StoredPoint, condense, point_path, read_point
from granslip.analysis.sweep_report import store_report, sweep_report
from granslip.sweep import run_sweep

POINTS = {"strain": {"protocol.decompress_step": "strain"},
          "pdrop": {"protocol.decompress_step": "pressure_drop", "protocol.step_fraction": 0.02},
          "overlap": {"protocol.decompress_step": "overlap", "protocol.step_fraction": 0.01}}
SWEEP = ('base = "base.toml"\nstore = "store"\n[overrides]\nseeds = [3, 4]\n'
         '"output.report" = false\n'
         + "".join(f'[[points]]\nschedule = {{ label = "{name}", '
                   + ", ".join(f'"{k}" = {v!r}'.replace("'", '"') for k, v in keys.items())
                   + " }\n" for name, keys in POINTS.items()))


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    from granslip import config

    here = tmp_path_factory.mktemp("store")
    (here / "base.toml").write_text(config.from_dict(TINY).dump())
    (here / "sweep.toml").write_text(SWEEP)
    results = run_sweep(here / "sweep.toml", here / "out", workers=2)
    assert [r["status"] for r in results] == ["done"] * 3, results
    return here


@pytest.mark.slow
def test_a_sweep_stores_its_points_and_skips_what_its_store_holds(swept, capsys):
    store = swept / "store"
    assert sorted(p.name for p in store.glob("*.json.gz")) == [
        "overlap.json.gz", "pdrop.json.gz", "strain.json.gz"]
    index = json.loads((store / "index.json").read_text())
    assert [e["legs"] for e in index] == [2, 2, 2]
    data = read_point(point_path(store, "strain"))
    assert data["config"]["seeds"] == [3, 4] and data["ran_with"]["granslip_version"]
    # a second machine, a fresh out: nothing runs
    assert cli.main(["sweep", str(swept / "sweep.toml"), "--out", str(swept / "again"),
                     "--no-report"]) == 0
    assert capsys.readouterr().out.splitlines()[:3] == [
        "strain: stored", "pdrop: stored", "overlap: stored"]
    assert not any((swept / "again" / "points").iterdir())


@pytest.mark.slow
def test_the_studies_from_the_store_are_those_from_the_runs(swept):
    """The strain and pressure-drop legs are shorter than MAX_NODES: stored whole, the same
    rows; the overlap point's are condensed: the same within its intervals."""
    sweep_report(swept / "out")
    out = store_report(swept / "store", swept / "from-store")
    from_runs = json.loads((swept / "out" / "report" / "results.json").read_text())
    from_store = json.loads((out / "results.json").read_text())
    runs = {r["point"]: r for r in from_runs["schedules"]["rows"]}
    stored = {r["point"]: r for r in from_store["schedules"]["rows"]}
    for name in ("strain", "pdrop"):  # the same to the store's 9 digits
        assert _numbers(stored[name]) == pytest.approx(_numbers(runs[name]), rel=1e-7)
    a, b = stored["overlap"], runs["overlap"]
    assert a["C"] == b["C"] and a["ns_over_c"]["end"][0] == pytest.approx(
        b["ns_over_c"]["end"][0], rel=1e-9)
    for key in ("x", "x_window", "x_predicted"):
        assert abs(a[key] - b[key]) < 0.25 * (b[f"{key}_ci95"][1] - b[f"{key}_ci95"][0]), key


def _numbers(tree) -> list[float]:
    if isinstance(tree, dict):
        return [v for k in sorted(tree) for v in _numbers(tree[k])]
    if isinstance(tree, list | tuple):
        return [v for item in tree for v in _numbers(item)]
    return [float(tree)] if isinstance(tree, int | float) and tree is not None else []


@pytest.mark.slow
def test_a_long_leg_keeps_its_sums_at_the_nodes(swept):
    """The overlap point's legs (eta = 0.01: ~460 steps) are longer than the grid: the
    nodes are steps of the leg, and N_s, the strain and the step count sum exactly."""
    run = swept / "out" / "points" / "overlap"
    raw = Analysis([run]).compute()
    leg = raw.legs[0]
    assert leg["steps"] > MAX_NODES
    stored = condense(leg)
    k = np.cumsum(stored["step_count"]) - 1  # the node steps
    assert len(k) <= MAX_NODES + 1 and k[-1] == leg["steps"] - 1
    assert np.allclose(stored["state"]["pressure"], leg["pressure"][k], rtol=1e-8)
    assert np.allclose(np.cumsum(stored["measures"]["contacts"]), leg["cumulative"][k])
    assert math.isclose(sum(stored["summed"]["strain_step"]), leg["strain_step"].sum(),
                        rel_tol=1e-8)
    a = StoredPoint(point_path(swept / "store", "overlap")).compute()
    assert a.results["C"] == raw.results["C"]
    assert [leg["cumulative"][-1] for leg in a.legs] == [leg["cumulative"][-1]
                                                         for leg in raw.legs]
    assert abs(a.x - raw.x) < 0.01 and abs(a.psi - raw.psi) < 0.02


@pytest.mark.slow
def test_the_avalanche_records_travel_with_the_point(swept):
    """The overlap point's avalanches and cores: the store holds the measured legs' rows,
    and the avalanche study counts the same avalanches per leg from it."""
    from granslip.analysis.avalanches import AvalancheStudy

    run = swept / "out" / "points" / "overlap"
    raw = Analysis([run]).compute()
    stored = StoredPoint(point_path(swept / "store", "overlap")).compute()
    rows = raw.records("avalanches")
    measured = rows["cycle"] >= raw.cfg.protocol.discard_cycles if rows else []
    assert len(stored.records("avalanches").get("step", [])) == int(np.sum(measured))
    a = AvalancheStudy(samples=50).compute([("overlap", run, raw)]).rows[0]
    b = AvalancheStudy(samples=50).compute([("overlap", None, stored)]).rows[0]
    assert a["per_leg"] == b["per_leg"] and a["legs"] == b["legs"]
