"""Bad inputs get a clear error naming the field and the fix, and nothing already on disk is
touched: outputs that never clobber, empty configs, runs too large for the machine, NaN/inf."""

import subprocess
import sys

import pytest
from conftest import tiny

from granslip import config
from granslip.protocol import experiment
from granslip.sweep import run_sweep


def cli(*args):
    return subprocess.run([sys.executable, "-m", "granslip.cli", *args], capture_output=True,
                          text=True)


def listing(folder):
    return sorted((p.relative_to(folder).as_posix(), p.read_bytes() if p.is_file() else b"")
                  for p in folder.rglob("*"))


def test_out_holding_someone_elses_files_is_refused(tmp_path):
    theirs = tmp_path / "results"
    theirs.mkdir()
    (theirs / "thesis.tex").write_text("do not touch")
    cfgfile = tmp_path / "tiny.toml"
    cfgfile.write_text(config.dump(tiny()))
    before = listing(theirs)
    res = cli("run", str(cfgfile), "--out", str(theirs))
    assert res.returncode == 2
    assert "is not a granslip run" in res.stderr and "thesis.tex" in res.stderr
    assert "nothing was written" in res.stderr
    assert listing(theirs) == before


def test_an_empty_out_folder_is_fine(tmp_path):
    (tmp_path / "empty").mkdir()
    experiment.run(tiny(protocol={"cycles": 1, "discard_cycles": 0}), tmp_path / "empty",
                   stream=open("/dev/null", "w"))
    assert (tmp_path / "empty" / "steps.csv").exists()


def test_a_sweep_never_writes_into_a_foreign_folder_or_point(tmp_path):
    (tmp_path / "base.toml").write_text(config.dump(tiny(protocol={"cycles": 1,
                                                                    "discard_cycles": 0})))
    spec = tmp_path / "sweep.toml"
    spec.write_text('base = "base.toml"\n[grid]\n"system.n" = [80, 100]\n')
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "data.csv").write_text("1,2\n")
    with pytest.raises(FileExistsError, match="not a granslip sweep"):
        run_sweep(spec, foreign, workers=1)
    assert listing(foreign) == [("data.csv", b"1,2\n")]
    # a point folder that holds something else fails alone, untouched; the other point runs
    out = tmp_path / "sweep"
    (out / "points" / "n=80").mkdir(parents=True)
    (out / "points" / "n=80" / "notes.txt").write_text("mine")
    (out / "sweep.toml").write_text(spec.read_text())
    status = {r["point"]: r for r in run_sweep(spec, out, workers=1)}
    assert status["n=100"]["status"] == "done"
    assert status["n=80"]["status"] == "failed"
    assert "not a granslip run" in status["n=80"]["error"]
    assert listing(out / "points" / "n=80") == [("notes.txt", b"mine")]
    # a point that holds a run of another config is not resumed with this one
    spec.write_text('base = "base.toml"\n[overrides]\n"contact.xmu" = 0.3\n'
                    '[grid]\n"system.n" = [100]\n')
    before = listing(out / "points" / "n=100")
    status = run_sweep(spec, out, workers=1)[0]
    assert status["status"] == "failed" and "another config" in status["error"]
    assert listing(out / "points" / "n=100") == before


def test_an_empty_config_points_to_a_preset(tmp_path):
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    res = cli("run", str(empty), "--out", str(tmp_path / "run"))
    assert res.returncode == 2
    assert "granslip config --preset quick" in res.stderr
    assert not (tmp_path / "run").exists()


def test_a_run_too_large_for_the_machine_is_refused_before_anything(tmp_path):
    cfg = tiny(system={"n": 1_000_000_000})
    cfgfile = tmp_path / "huge.toml"
    cfgfile.write_text(config.dump(cfg))
    res = cli("run", str(cfgfile), "--out", str(tmp_path / "run"))
    assert res.returncode == 2
    assert "system.n = 1000000000" in res.stderr
    assert "GiB" in res.stderr and "available" in res.stderr
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("key, value", [
    ("contact.kn", "inf"), ("contact.xmu", "nan"), ("protocol.p_max", "inf"),
    ("relax.ke_tol", "inf"), ("system.box", "[inf, 102.0]"),
    ("relax.viscous_rotation", "inf"), ("protocol.step_fraction", "nan")])
def test_nan_and_inf_are_refused_with_the_field(tmp_path, key, value):
    section, name = key.split(".")
    path = tmp_path / "c.toml"
    path.write_text(f"[{section}]\n{name} = {value}\n")
    with pytest.raises(config.ConfigError) as err:
        config.load(path)
    assert key in str(err.value) and "finite" in str(err.value)


@pytest.mark.parametrize("data, field, hint", [
    ({"protocol": {"decompress_step": "volume"}}, "protocol.decompress_step", "'overlap'"),
    ({"protocol": {"step_fraction": 0.7}}, "protocol.step_fraction", "less than 0.5"),
    ({"protocol": {"min_strain_step": 1e-2, "max_strain_step": 1e-3}}, "min_strain_step",
     "below protocol.max_strain_step"),
    ({"protocol": {"stepper": "event"}}, "stepper", "affine_shear = true"),
    ({"relax": {"tolerance": "adaptive"}}, "relax.tolerance", "'step'"),
    ({"relax": {"step_tolerance": 0.0}}, "relax.step_tolerance", "greater than 0"),
    ({"slips": {"count": "flicker"}}, "slips.count", "'moved'"),
    ({"slips": {"moved_length": -1e-7}}, "slips.moved_length", "greater than 0"),
])
def test_new_keys_are_validated(data, field, hint):
    with pytest.raises(config.ConfigError) as err:
        config.from_dict(data, "test.toml")
    assert field in str(err.value) and hint in str(err.value)
