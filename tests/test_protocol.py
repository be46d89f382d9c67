"""The compression-decompression protocol end to end on a tiny packing: physics of the legs,
determinism, and exact resumption after a kill or Ctrl-C."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import tiny

from granslip import config
from granslip.io import lammps
from granslip.io.rundir import load_checkpoint, read_table, save_checkpoint
from granslip.protocol import experiment
from granslip.protocol.record import deterministic_rows


@pytest.fixture(scope="module")
def reference(tiny_run):
    return tiny_run




def test_legs_follow_the_protocol(reference):
    t = read_table(reference / "steps.csv")
    comp = t["direction"] == "compress"
    dec = t["direction"] == "decompress"
    for cycle in (0, 1):
        c = comp & (t["cycle"] == cycle)
        d = dec & (t["cycle"] == cycle)
        # compression ends at the first step at or above p_max, not before
        assert t["pressure"][c][-1] >= 1.0 and np.all(t["pressure"][c][:-1] < 1.0)
        # decompression starts below the turnaround and ends unjammed near P = 0
        p = t["pressure"][d]
        assert p[0] < t["pressure"][c][-1]
        assert p[-1] < 1e-3 * t["pressure"][c][-1] or t["z"][d][-1] < 2.0
        # the packing fraction falls as the walls open
        assert np.all(np.diff(t["phi"][d]) < 0)
        # slips happen on decompression, and onsets are at least the distinct contacts
        assert t["slips_contacts"][d].sum() > 0
        assert np.all(t["slips_onsets"][d] >= t["slips_contacts"][d])
    assert set(t["measured"][t["cycle"] == 0]) == {0} and set(t["measured"][t["cycle"] == 1]) == {1}
    # every converged step really is static
    ok = t["converged"] == 1
    assert np.all(t["force_residual"][ok] < 1e-3) and np.all(t["ke"][ok] < 1e-9)


def _is_halving_of(steps, base):
    """Each step is ``base`` or ``base`` halved a whole number of times (a refined step)."""
    k = np.log2(base / np.asarray(steps))
    return np.all(np.abs(k - np.round(k)) < 1e-9) and np.all(k > -1e-9)


def test_jamming_is_crossed_in_loose_steps(reference):
    """Each compression leg takes loose steps (loose_strain_step, relaxations cut after
    loose_relax_time and recorded as unjammed) until a relaxation reaches static equilibrium
    above the floor, or ends above loose_exit * p_max without, then regular steps; an
    overshooting step is redone at half the strain, so the turnaround lands within
    p_max_tolerance."""
    cfg = tiny()
    pc = cfg.protocol
    t = read_table(reference / "steps.csv")
    for cycle in (0, 1):
        c = np.where((t["direction"] == "compress") & (t["cycle"] == cycle))[0]
        p = t["pressure"][c]
        ends = ((p >= pc.p_floor * pc.p_max) & (t["converged"][c] == 1)) | (
            p >= pc.loose_exit * pc.p_max)
        first = int(np.argmax(ends))
        assert ends.any() and first < len(c) - 1
        loose, regular = c[: first + 1], c[first + 1:]
        assert _is_halving_of(t["strain_step"][loose], pc.loose_strain_step)
        assert np.all((t["converged"][loose] == 1) | (t["unjammed"][loose] == 1))
        assert _is_halving_of(t["strain_step"][regular], pc.compress_strain_step)
        p_turn = t["pressure"][c[-1]]
        assert pc.p_max <= p_turn <= pc.p_max * (1 + pc.p_max_tolerance)


def test_compression_lands_on_its_target_for_any_tolerance(tmp_path):
    """Tight tolerances once left every loose relaxation unconverged, so the loose phase ran
    on to 6x p_max. Now the loose phase also ends on the state's pressure (loose_exit) and
    overshooting steps are refined."""
    cfg = tiny(relax={"force_tol": 1e-6, "torque_tol": 1e-6, "ke_tol": 1e-15,
                      "max_steps": 20000}, protocol={"cycles": 1, "discard_cycles": 0})
    experiment.run(cfg, tmp_path / "tight", stream=open(os.devnull, "w"))
    t = read_table(tmp_path / "tight" / "steps.csv")
    comp = t["direction"] == "compress"
    p_turn = t["pressure"][comp][-1]
    assert cfg.protocol.p_max <= p_turn <= cfg.protocol.p_max * 1.05
    assert "ERROR" not in (tmp_path / "tight" / "log.txt").read_text()


def test_run_directory_is_complete(reference):
    assert (reference / "config.toml").exists() and (reference / "log.txt").exists()
    meta = (reference / "meta.json").read_text()
    assert '"granslip_version"' in meta and '"seeds": [\n    3\n  ]' in meta
    cfg = config.load(reference / "config.toml")
    assert cfg == tiny()
    snaps = sorted((reference / "seeds" / "seed_3" / "snapshots").glob("*.contacts.dump"))
    assert len(snaps) >= 4
    frame = lammps.read_dump(snaps[0])[0]
    assert {"id1", "id2", "fn", "ftx", "fty", "mufn", "truncated"} <= set(frame)
    particles = lammps.read_dump(str(snaps[0]).replace(".contacts.", ".particles."))[0]
    assert set(frame["id1"]) <= set(particles["id"])


def test_same_seed_same_table(reference, tmp_path):
    experiment.run(tiny(), tmp_path / "again", stream=open(os.devnull, "w"))
    again = deterministic_rows(tmp_path / "again" / "steps.csv")
    assert again == deterministic_rows(reference / "steps.csv")


def test_a_run_without_its_cluster_table_keeps_every_other_table(reference, tmp_path):
    """output.clusters = false leaves clusters.csv (a run's largest file at small steps) with
    its header only and changes no other table."""
    out = tmp_path / "no-clusters"
    experiment.run(tiny(output={"clusters": False}), out, stream=open(os.devnull, "w"))
    header = (reference / "clusters.csv").read_text().splitlines()[0]
    assert len((reference / "clusters.csv").read_text().splitlines()) > 1
    assert (out / "clusters.csv").read_text().splitlines() == [header]
    for name in ("steps.csv", "avalanches.csv", "cores.csv"):
        assert deterministic_rows(out / name) == deterministic_rows(reference / name), name


@pytest.mark.slow
def test_seeds_added_to_a_run_give_the_run_started_with_all(reference, tiny_ensemble,
                                                             tmp_path):
    """Seed 3's run given seed 4 by a sweep point and seed 5 on the command line (3 again is
    ignored) has the tables of the run started with [3, 4, 5], row for row; its config says
    so and meta.json records the seeds added. The same point again is then skipped."""
    import json
    import shutil

    from granslip.sweep import run_point

    out = tmp_path / "run"
    shutil.copytree(reference, out)
    assert run_point(tiny(seeds=[3, 4]).model_dump(mode="json"), str(out))["status"] == "done"
    res = subprocess.run([sys.executable, "-m", "granslip.cli", "run", "--resume", str(out),
                          "--add-seeds", "5", "3"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    for name in ("steps.csv", "clusters.csv", "avalanches.csv"):
        assert deterministic_rows(out / name) == deterministic_rows(tiny_ensemble / name), name
    assert config.load(out / "config.toml") == tiny(seeds=[3, 4, 5])
    meta = json.loads((out / "meta.json").read_text())
    assert meta["seeds"] == [3, 4, 5]
    assert [a["seeds"] for a in meta["seeds_added"]] == [[4], [5]]
    assert "seeds 5 added" in (out / "log.txt").read_text()
    from granslip.analysis.report import Analysis
    from granslip.analysis.report_page import _made_by

    made_by = Analysis([out]).compute().results["made_by"]
    assert [a["seeds"] for a in made_by[str(out)]["seeds_added"]] == [[4], [5]]
    assert "(seeds 4 added by" in _made_by(made_by)
    data = tiny(seeds=[3, 4, 5]).model_dump(mode="json")
    assert run_point(data, str(out))["status"] == "skipped"


def test_a_run_gains_seeds_but_never_changes_otherwise(reference, tmp_path):
    """Only appended seeds extend a run: fewer seeds, another order or another key is
    another config, and a sweep point holding it fails without touching it."""
    from granslip.sweep import run_point

    started = tiny()
    assert experiment.adds_seeds(started, tiny(seeds=[3, 4]))
    for other in (tiny(seeds=[4, 3]), tiny(seeds=[3]), tiny(seeds=[3, 4], system={"n": 100})):
        assert not experiment.adds_seeds(started, other)
    before = (reference / "steps.csv").read_bytes()
    res = run_point(tiny(seeds=[3, 4], system={"n": 100}).model_dump(mode="json"),
                    str(reference))
    assert res["status"] == "failed" and "may only gain seeds" in res["error"]
    assert (reference / "steps.csv").read_bytes() == before
    assert not (reference / "seeds" / "seed_4").exists()
    cli = subprocess.run([sys.executable, "-m", "granslip.cli", "run", "--preset", "quick",
                          "--out", str(tmp_path / "x"), "--add-seeds", "2"],
                         capture_output=True, text=True)
    assert cli.returncode != 0 and "--add-seeds goes with --resume" in cli.stderr
    assert not (tmp_path / "x").exists()


def test_existing_run_is_not_overwritten(reference):
    with pytest.raises(FileExistsError, match="--resume"):
        experiment.run(tiny(), reference)


def _interrupted_run(tmp_path, sig, rows_before_signal):
    cfgfile = tmp_path / "tiny.toml"
    cfg = tiny(output={"checkpoint_seconds": 0.05})
    cfgfile.write_text(config.dump(cfg))
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "granslip.cli", "run", str(cfgfile), "--out",
                             str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    table = out / "seeds" / "seed_3" / "steps.csv"
    deadline = time.time() + 300
    while time.time() < deadline:
        if table.exists() and len(table.read_text().splitlines()) > rows_before_signal:
            break
        time.sleep(0.05)
    proc.send_signal(sig)
    proc.wait(timeout=60)
    assert proc.returncode != 0  # it really was interrupted
    assert not (out / "seeds" / "seed_3" / "done").exists()
    return out


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_resume_after_interrupt_gives_same_numbers(reference, tmp_path, sig):
    out = _interrupted_run(tmp_path, sig, rows_before_signal=25)
    _, cursor = load_checkpoint(out / "seeds" / "seed_3" / "checkpoint.npz")
    assert cursor["rows"] > 0
    res = subprocess.run([sys.executable, "-m", "granslip.cli", "run", "--resume", str(out)],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert deterministic_rows(out / "steps.csv") == deterministic_rows(reference / "steps.csv")
    assert "resumed" in (out / "log.txt").read_text()


@pytest.mark.slow
def test_a_checkpoint_written_by_0_2_resumes_to_the_same_table(reference, tmp_path):
    """The cursor of a 0.2 checkpoint (no schema, no avalanche table) is migrated: the
    resumed run's step table is the uninterrupted one's."""
    out = _interrupted_run(tmp_path, signal.SIGKILL, rows_before_signal=25)
    ckpt = out / "seeds" / "seed_3" / "checkpoint.npz"
    arrays, cursor = load_checkpoint(ckpt)
    del cursor["schema"], cursor["avalanche_rows"]
    save_checkpoint(ckpt, arrays, cursor)
    res = subprocess.run([sys.executable, "-m", "granslip.cli", "run", "--resume", str(out)],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert deterministic_rows(out / "steps.csv") == deterministic_rows(reference / "steps.csv")


@pytest.mark.slow
@pytest.mark.parametrize("workers", ["1", "2"])  # in this process, and in a worker process
def test_corrupt_checkpoint_is_named(tmp_path, workers):
    out = _interrupted_run(tmp_path, signal.SIGKILL, rows_before_signal=25)
    ck = out / "seeds" / "seed_3" / "checkpoint.npz"
    ck.write_bytes(ck.read_bytes()[:100])
    table_before = (out / "seeds" / "seed_3" / "steps.csv").read_text()
    res = subprocess.run([sys.executable, "-m", "granslip.cli", "run", "--resume", str(out),
                          "--workers", workers], capture_output=True, text=True)
    assert res.returncode == 2
    assert "checkpoint" in res.stderr and "unreadable" in res.stderr and "Delete it" in res.stderr
    # one clear line, as the CLI gives it in-process: no worker's traceback around it
    errors = [line for line in res.stderr.splitlines() if line.startswith("granslip: error:")]
    assert len(errors) == 1 and "Traceback" not in res.stderr
    # nothing already written was lost
    assert (out / "seeds" / "seed_3" / "steps.csv").read_text() == table_before


@pytest.mark.slow
def test_parallel_seeds_give_the_same_tables(tmp_path):
    cfg = tiny(seeds=[3, 4])
    experiment.run(cfg, tmp_path / "serial", stream=open(os.devnull, "w"), workers=1)
    experiment.run(cfg, tmp_path / "parallel", stream=open(os.devnull, "w"), workers=2)
    assert deterministic_rows(tmp_path / "serial" / "steps.csv") == deterministic_rows(
        tmp_path / "parallel" / "steps.csv")
    t = read_table(tmp_path / "parallel" / "steps.csv")
    assert set(t["seed"]) == {3, 4}


def test_walls_carry_the_stress():
    """In static equilibrium the top wall's reaction force over the width equals syy."""
    from conftest import compressed_walled_packing

    from granslip.engine import measure
    from granslip.protocol.packing import TOP

    sim, walls = compressed_walled_packing(tiny(), 0.3)
    st = sim.state
    sigma = measure.stress_tensor(measure.contacts(sim), walls.area)
    _, ft = sim.contact_forces()
    f_top = measure.wall_forces(st, ft)[TOP][1]  # the packing pushes the top wall up
    x0, x1, _, _ = walls.region
    assert sigma[1, 1] > 0
    assert f_top / (x1 - x0) == pytest.approx(sigma[1, 1], rel=0.05)


def test_a_turnaround_far_above_p_max_is_an_error_in_the_log(tmp_path):
    cfg = tiny(protocol={"cycles": 1, "discard_cycles": 0, "max_refinements": 0,
                         "compress_strain_step": 0.02, "loose_strain_step": 0.02})
    experiment.run(cfg, tmp_path / "coarse", stream=open(os.devnull, "w"))
    t = read_table(tmp_path / "coarse" / "steps.csv")
    p_turn = t["pressure"][t["direction"] == "compress"][-1]
    assert p_turn > 1.05 * cfg.protocol.p_max
    log = (tmp_path / "coarse" / "log.txt").read_text()
    assert "ERROR" in log and "turned around" in log and "compress_strain_step" in log


@pytest.mark.slow
def test_energy_columns_balance_for_hooke_steps(tmp_path):
    """Each quasistatic step of a Hooke run: the work of its strain equals the change of the
    elastic and kinetic energy plus what sliding and damping dissipated, to the integrator's
    error; decompression returns energy (negative imposed work) and sliding dissipates it."""
    cfg = tiny(contact={"model": "hooke"}, protocol={"p_max": 2.0, "decompress_strain_step": 2e-5})
    with open(os.devnull, "w") as devnull:
        experiment.run(cfg, tmp_path / "run", stream=devnull)
    t = read_table(tmp_path / "run" / "steps.csv")
    scale = np.abs(t["work_imposed"]) + t["energy_truncated"] + t["energy_damped"]
    static = t["converged"] == 1
    assert static.sum() > 20
    rel = np.abs(t["energy_residual"][static]) / scale[static]
    # the dashpots booked at half-step velocities err by the kinetic energy a step starts or
    # ends with (a relaxation stops at a tolerance, not at rest); an unbooked channel is O(1)
    assert np.max(rel) < 1e-2 and np.median(rel) < 1e-3  # measured 4.7e-3, 1.6e-4
    dec = static & (t["direction"] == "decompress")
    assert np.all(t["work_imposed"][dec] < 0) and np.all(t["energy_truncated"][dec] > 0)
    assert np.all(t["energy_dashpots"] <= t["energy_damped"] + 1e-15)
    assert np.all(t["elastic_tangential"] <= t["elastic_energy"])


@pytest.mark.slow
def test_without_the_energy_balance_every_other_number_is_the_same(tmp_path):
    """``output.energy_balance = false`` (the paper presets) drops the bookkeeping from the
    timestep loop: its columns are NaN, and every other cell of the step table, the forces'
    last bits included, is the booked run's."""
    booked = tiny(contact={"model": "hooke"},
                  protocol={"p_max": 2.0, "decompress_strain_step": 2e-5})
    unbooked = booked.with_changes({"output.energy_balance": False})
    tables = {}
    for name, cfg in (("booked", booked), ("unbooked", unbooked)):
        with open(os.devnull, "w") as devnull:
            experiment.run(cfg, tmp_path / name, stream=devnull)
        tables[name] = read_table(tmp_path / name / "steps.csv")
    a, b = tables["booked"], tables["unbooked"]
    bookkeeping = {"work_imposed", "energy_truncated", "energy_damped", "energy_dashpots",
                   "energy_residual"}
    timings = {"wall_time", "dynamics_time"}
    assert len(a["step"]) == len(b["step"]) > 50
    for column in set(a) - bookkeeping - timings:
        assert np.array_equal(a[column], b[column]), column
    for column in bookkeeping:
        assert np.all(np.isnan(b[column])) and np.all(np.isfinite(a[column][1:])), column
