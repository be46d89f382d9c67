"""Sweeps: expansion, local and Dask executors give the same numbers, reruns skip, failures
are reported; the combined scaling report."""

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import tiny

from granslip import config
from granslip.analysis.sweep_report import sweep_report
from granslip.io.rundir import read_table
from granslip.protocol.record import CORE_COLUMNS, deterministic_rows
from granslip.sweep import expand, load_spec, run_sweep

SWEEP = """
base = "base.toml"
name = "test"
[overrides]
"relax.method" = "fire"
[grid]
"system.n" = [80, 120, 160]
"protocol.p_max" = [0.5, 1.0]
[[points]]
case = { label = "never-jams", "system.n" = 64, "system.box" = [57.0, 400.0], "protocol.loose_strain_step" = 0.01, "protocol.max_steps_per_leg" = 97 }
"""  # noqa: E501 - the last point: a compression that does not jam within its step budget


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    (d / "base.toml").write_text(config.dump(tiny()))
    (d / "sweep.toml").write_text(SWEEP)
    return d / "sweep.toml"


def test_expand_makes_the_grid_and_the_points(sweep_file):
    spec, base_dir = load_spec(sweep_file)
    pts = expand(spec, base_dir)
    assert len(pts) == 7
    names = [n for n, _ in pts]
    assert "n=80,p_max=0.5" in names and "never-jams" in names
    cfg = dict(pts)["n=160,p_max=1.0"]
    assert cfg.system.n == 160 and cfg.protocol.p_max == 1.0 and cfg.relax.method == "fire"


def test_unknown_sweep_key_is_refused(tmp_path):
    (tmp_path / "s.toml").write_text('base = "quick"\n[grid]\n"system.nn" = [1, 2]\n')
    spec, base_dir = load_spec(tmp_path / "s.toml")
    with pytest.raises(config.ConfigError, match="system.nn"):
        expand(spec, base_dir)


def test_a_point_that_cannot_work_is_refused_before_the_sweep_runs(tmp_path):
    (tmp_path / "s.toml").write_text('base = "quick"\n[grid]\n'
                                     '"integration.max_overlap" = [0.05, 0.0001]\n')
    with pytest.raises(config.ConfigError, match="beyond integration.max_overlap = 0.0001"):
        run_sweep(tmp_path / "s.toml", tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_every_example_sweep_expands_to_valid_points():
    """The sweeps under examples/ name keys and values the config accepts."""
    examples = sorted((Path(__file__).parents[1] / "examples").glob("*.toml"))
    assert examples
    for path in examples:
        spec, base_dir = load_spec(path)
        assert expand(spec, base_dir), path.name


@pytest.fixture(scope="module")
def local_sweep(sweep_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "sw"
    return out, run_sweep(sweep_file, out, workers=2)


@pytest.mark.slow
def test_failed_point_is_reported_and_others_finish(local_sweep):
    out, results = local_sweep
    status = {r["point"]: r for r in results}
    assert status["never-jams"]["status"] == "failed"
    assert "did not jam within its step budget of 97 steps" in status["never-jams"]["error"]
    assert sum(r["status"] == "done" for r in results) == 6
    assert "failed" in (out / "status.txt").read_text()


@pytest.mark.slow
def test_rerun_skips_finished_points(sweep_file, local_sweep):
    out, _ = local_sweep
    again = run_sweep(sweep_file, out, workers=1)
    assert sum(r["status"] == "skipped" for r in again) == 6


@pytest.mark.slow
def test_dask_cluster_gives_identical_results(sweep_file, local_sweep, tmp_path):
    distributed = pytest.importorskip("distributed")
    out, _ = local_sweep
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        dask_out = tmp_path / "dask"
        results = run_sweep(sweep_file, dask_out, scheduler=cluster.scheduler_address)
    assert sum(r["status"] == "done" for r in results) == 6
    for d in (out / "points").iterdir():
        if (d / "steps.csv").exists():
            a = deterministic_rows(d / "steps.csv")
            b = deterministic_rows(dask_out / "points" / d.name / "steps.csv")
            assert a == b, d.name  # identical but for the timing columns


@pytest.mark.slow
def test_a_points_packings_share_the_spare_processes_or_the_cluster(tmp_path):
    """A sweep of one point of two packings runs them side by side: with two local
    processes, or as two tasks of a Dask cluster; its tables are those of the packings run
    one after the other."""
    distributed = pytest.importorskip("distributed")
    (tmp_path / "base.toml").write_text(config.dump(tiny(seeds=[1, 2])))
    (tmp_path / "s.toml").write_text('base = "base.toml"\nname = "one"\n')
    for workers in (1, 2):
        results = run_sweep(tmp_path / "s.toml", tmp_path / f"sw{workers}", workers=workers)
        assert [r["status"] for r in results] == ["done"]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client, distributed.get_task_stream(client) as ts:
            results = run_sweep(tmp_path / "s.toml", tmp_path / "dask",
                                scheduler=cluster.scheduler_address)
    assert [r["status"] for r in results] == ["done"]
    assert sum(str(t["key"]).startswith("seed_task") for t in ts.data) == 2
    one, two, dask = (next((tmp_path / d / "points").iterdir()) for d in ("sw1", "sw2", "dask"))
    assert "start with 1 worker(s)" in (one / "log.txt").read_text()
    assert "start with 2 worker(s)" in (two / "log.txt").read_text()
    assert "start with a cluster's workers" in (dask / "log.txt").read_text()
    for table in ("steps.csv", "clusters.csv"):
        assert deterministic_rows(one / table) == deterministic_rows(two / table), table
        assert deterministic_rows(one / table) == deterministic_rows(dask / table), table


@pytest.mark.slow
def test_combined_report(local_sweep):
    out, _ = local_sweep
    path = sweep_report(out, bootstrap=20)
    res = json.loads((out / "report" / "results.json").read_text())
    assert len(res["points"]) == 6
    groups = {tuple(g["group"])[2]: g for g in res["A_vs_N"]}
    assert set(groups) == {0.5, 1.0} and all(g["points"] == 3 for g in groups.values())
    assert len(res["A_vs_Pmax"]) == 3
    av = res["avalanches"][0]
    assert av["clusters"] > 0 and "slope" in av["d_s"]
    assert path.read_text().count("<img") == 5


@pytest.mark.slow
def test_sweep_through_a_scheduler_and_workers_in_their_own_processes(sweep_file, local_sweep,
                                                                      tmp_path):
    """As on a cluster: `dask scheduler` and `dask worker` started as separate processes (on
    loopback), and `granslip sweep --scheduler ADDRESS`: the same tables as the local run."""
    import json
    import shutil
    import subprocess
    import sys
    import time
    from pathlib import Path

    dask = shutil.which("dask", path=str(Path(sys.executable).parent))
    if dask is None:
        pytest.skip("the dask command (distributed) is not installed")
    out, _ = local_sweep
    info = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(info)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.time() + 60
        while not info.exists() and time.time() < deadline:
            time.sleep(0.2)
        address = json.loads(info.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(subprocess.Popen(
            [dask, "worker", "--scheduler-file", str(info), "--nworkers", "2", "--nthreads",
             "1", "--no-dashboard", "--local-directory", str(tmp_path / "worker")],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        res = subprocess.run([sys.executable, "-m", "granslip.cli", "sweep", str(sweep_file),
                              "--out", str(tmp_path / "cluster"), "--scheduler", address,
                              "--no-report"], capture_output=True, text=True, timeout=600)
    finally:
        for p in reversed(procs):
            p.terminate()
            p.wait(timeout=30)
    assert res.returncode == 1  # the one point built to fail, failed
    assert res.stdout.count(": done") == 6
    for d in (out / "points").iterdir():
        if (d / "steps.csv").exists():
            assert deterministic_rows(d / "steps.csv") == deterministic_rows(
                tmp_path / "cluster" / "points" / d.name / "steps.csv"), d.name


@pytest.mark.slow
def test_a_sweep_of_two_schedules_reports_both_studies(tmp_path):
    """Relative steps beside uniform strain steps make a quasistatic-limit study (its table)
    and a schedule comparison: the report shows both, not one in place of the other."""
    (tmp_path / "base.toml").write_text(config.dump(tiny(
        seeds=[1], protocol={"cycles": 2, "discard_cycles": 1, "affine_shear": True})))
    (tmp_path / "s.toml").write_text(
        'base = "base.toml"\nname = "two"\n[grid]\nstep = [\n'
        '  { label = "uniform", "protocol.decompress_step" = "strain" },\n'
        '  { label = "eta=0.05", "protocol.decompress_step" = "overlap", '
        '"protocol.step_fraction" = 0.05 },\n]\n')
    results = run_sweep(tmp_path / "s.toml", tmp_path / "sw", workers=1)
    assert all(r["status"] == "done" for r in results)
    page = sweep_report(tmp_path / "sw", bootstrap=20).read_text()
    assert "<h2>The quasistatic limit</h2>" in page
    assert "<h2>The step schedule and the exponent of N_s/C</h2>" in page


@pytest.mark.slow
def test_the_avalanche_study_over_packings_beside_the_one_over_legs(tmp_path, monkeypatch):
    """Points with packings enough get a second avalanche table whose bootstrap draws
    packings, each with all its legs; with fewer packings only the one over legs shows."""
    from granslip.analysis import sweep_studies

    (tmp_path / "base.toml").write_text(config.dump(tiny(
        seeds=[1, 2], protocol={"cycles": 2, "discard_cycles": 1, "affine_shear": True,
                                "decompress_step": "overlap", "step_fraction": 0.05})))
    (tmp_path / "s.toml").write_text('base = "base.toml"\nname = "aval"\n')
    assert all(r["status"] == "done" for r in run_sweep(tmp_path / "s.toml", tmp_path / "sw",
                                                        workers=1))
    page = sweep_report(tmp_path / "sw", bootstrap=20).read_text()
    assert "<h2>Avalanches of the quasistatic path</h2>" in page
    assert "Intervals over packings" not in page
    monkeypatch.setattr(sweep_studies, "MIN_PACKINGS", 2)
    page = sweep_report(tmp_path / "sw", bootstrap=20).read_text()
    assert "<h3>Intervals over packings</h3>" in page
    study = json.loads((tmp_path / "sw" / "report" / "results.json").read_text())[
        "avalanches_of_the_path"]
    assert [r["resample"] for r in study["rows"]] == ["legs"]
    assert [(r["resample"], r["packings"]) for r in study["over_packings"]["rows"]] == [
        ("packings", 2)]
    assert "Intervals over packings" in (tmp_path / "sw" / "report" / "avalanches.md").read_text()
    # and beside them the study with one avalanche per rearranging core
    assert "<h3>One avalanche per core</h3>" in page
    assert (tmp_path / "sw" / "report" / "avalanches_per_core.png").exists()
    per_core = study["per_core"]["rows"][0]
    cores = read_table(next((tmp_path / "sw" / "points").iterdir()) / "cores.csv")
    measured = int(np.count_nonzero(cores["cycle"] >= 1))
    assert per_core["size"] == "cores" and list(cores) == list(CORE_COLUMNS)
    assert per_core["per_leg"][0] * per_core["legs"] == pytest.approx(measured)
    # and the study of the avalanches that moved a disk by slips.avalanche_length
    assert "<h3>Rearranging avalanches</h3>" in page
    aval = read_table(next((tmp_path / "sw" / "points").iterdir()) / "avalanches.csv")
    moved = np.count_nonzero((aval["cycle"] >= 1) & (aval["max_nonaffine"] >= 1e-3))
    only = study["rearranging"]["rows"][0]
    assert only["per_leg"][0] * only["legs"] == pytest.approx(moved)
