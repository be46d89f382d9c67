"""A run never presents what its protocol did not reach: configs that cannot work are refused
before the run, a leg cut by its step budget is recorded, said and left out of the fits, a
compression that never jams is an error, and the report of a degenerate run says what it
cannot draw."""

import io
import json
import math
import shutil

import pytest
from conftest import tiny

from granslip import cli, config
from granslip.analysis.report import Analysis, write_report
from granslip.io.rundir import read_table
from granslip.protocol import experiment
from granslip.protocol.leg_budget import DEFAULT_FACTOR, REFUSED_BELOW, LegSteps, step_budget
from granslip.protocol.record import leg_ends

HERTZ = 1.5  # F_n ~ overlap^alpha


def _refused(changes: dict, *phrases: str) -> str:
    with pytest.raises(config.ConfigError) as err:
        config.preset("quick").with_changes(changes)
    for phrase in phrases:
        assert phrase in str(err.value)
    return str(err.value)


@pytest.mark.parametrize("schedule, eta, steps", [
    # the overlaps fall by (1 - eta) a step, to p_floor^(1/alpha)
    ("overlap", 5e-4, math.log(1e-3) / (HERTZ * math.log(1 - 5e-4))),
    # P falls by (1 - eta) a step
    ("pressure", 1e-3, math.log(1e-3) / math.log(1 - 1e-3)),
    # the same Delta P = eta P_turn every step
    ("pressure_drop", 2e-3, (1 - 1e-3) / 2e-3),
])
def test_the_default_budget_follows_the_schedule(schedule, eta, steps):
    cfg = config.preset("quick").with_changes({"protocol.decompress_step": schedule,
                                               "protocol.step_fraction": eta})
    assert LegSteps.of(cfg).decompress == math.ceil(steps)
    assert step_budget(cfg, "decompress") >= DEFAULT_FACTOR * steps
    # the user: quick with eta = 5e-4 ran into a fixed 5000 and was cut at 2.6 %
    _refused({"protocol.decompress_step": schedule, "protocol.step_fraction": eta,
              "protocol.max_steps_per_leg": int(0.7 * steps)},
             f"protocol.max_steps_per_leg = {int(0.7 * steps)} is too small",
             f"a decompression leg about {math.ceil(steps)}")


def test_a_budget_too_small_for_the_compression_is_refused():
    msg = _refused({"protocol.max_steps_per_leg": 20}, "protocol.max_steps_per_leg = 20",
                   "compression leg takes about")
    need = LegSteps.of(config.preset("quick"))
    assert f"set at least {max(need.compress, need.decompress)}" in msg


def test_the_estimate_of_uniform_strain_steps_against_measured_legs(tiny_run):
    """The estimate (mean contact force -> overlap -> affine unloading strain) against the
    legs a run made: within the factor the refusal and the default budget allow."""
    cfg = config.load(tiny_run / "config.toml")
    need = LegSteps.of(cfg)
    ends = leg_ends(read_table(tiny_run / "steps.csv"))
    for e in ends:
        assert e.reached, e.sentence()
        steps = e.step + 1
        if e.direction == "decompress":
            assert REFUSED_BELOW * need.decompress <= steps <= 2 * need.decompress, e
        else:  # the estimate of the loose phase is an upper bound (phi_J <= 0.82)
            assert steps <= need.compress, e
        assert steps < step_budget(cfg, e.direction)


@pytest.mark.parametrize("changes, phrases", [
    ({"system.box": [3.0, 3.0], "system.n": 50},
     ("system.box = [3.0, 3.0] with system.n = 50", "narrower than 4 large disks",
      "at least 60 wide")),
    ({"seeds": [1, 2, 1]}, ("seeds: seed(s) 1 appear more than once",)),
    ({"protocol.p_max": 500.0},
     ("protocol.p_max = 500", "beyond integration.max_overlap = 0.05")),
])
def test_configs_that_cannot_work_are_refused(changes, phrases):
    _refused(changes, *phrases)


def test_a_refused_config_writes_nothing(tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_text(config.preset("quick").dump().replace(
        "[protocol]", "[protocol]\nmax_steps_per_leg = 20"))
    assert cli.main(["run", str(path), "--out", str(tmp_path / "run")]) == 2
    assert "protocol.max_steps_per_leg = 20 is too small" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


@pytest.fixture(scope="module")
def cut_run(tmp_path_factory):
    """Uniform pressure drops of 1 % of P_turn under a budget of 76 steps (the estimate,
    100, passes the refusal): every decompression is cut at about a quarter of P_turn."""
    out = tmp_path_factory.mktemp("cut") / "run"
    stream = io.StringIO()
    cfg = tiny(protocol={"decompress_step": "pressure_drop", "step_fraction": 0.01,
                         "max_steps_per_leg": 76})
    experiment.run(cfg, out, stream=stream)
    return out, stream.getvalue()


@pytest.mark.slow
def test_a_cut_leg_is_recorded_and_said(cut_run):
    out, console = cut_run
    t = read_table(out / "steps.csv")
    ends = leg_ends(t)
    assert [(e.direction, e.end) for e in ends] == [
        ("compress", "p_max"), ("decompress", "step_budget")] * 2
    for e in ends[1::2]:
        assert e.step + 1 == 76 and 0.2 < e.pressure < 0.35
    dec = t["direction"] == "decompress"
    assert sum(t["leg_end"][dec] != "") == 2  # only each leg's last row says how it ended
    said = "cut by its step budget of 76 steps (protocol.max_steps_per_leg)"
    assert console.count(said) == 2
    assert "WARNING 2 leg(s) did not reach their target" in console
    assert (out / "log.txt").read_text().count(said) == 2


@pytest.mark.slow
def test_a_cut_leg_is_left_out_of_the_fits_unless_asked(cut_run, tmp_path):
    out, _ = cut_run
    with pytest.raises(ValueError, match="no measured decompression leg reached its target"):
        Analysis([out]).compute()
    page = write_report([out], tmp_path / "report")
    results = json.loads(page.with_name("results.json").read_text())
    assert "include_cut" in results["not_drawn"]["report"]
    assert [(leg["cycle"], leg["direction"], leg["end"], leg["reached"])
            for leg in results["legs"]] == [(0, "compress", "p_max", True),
                                            (0, "decompress", "step_budget", False),
                                            (1, "compress", "p_max", True),
                                            (1, "decompress", "step_budget", False)]
    assert "step_budget" in page.read_text()

    a = Analysis([out], include_cut=True).compute()
    assert a.results["legs"] == 1
    assert a.results["legs_not_whole"] == [{
        "run": str(out), "seed": 3, "cycle": 1, "included": True,
        "why": "seed 3 cycle 1 decompress: cut by its step budget after 76 steps, at P = "
               f"{leg_ends(read_table(out / 'steps.csv'))[3].pressure:.4g}"}]
    page = write_report([out], tmp_path / "with-cut", include_cut=True)
    assert "includes</b> them" in page.read_text()
    assert json.loads(page.with_name("results.json").read_text())["not_drawn"] == {}


def test_a_compression_that_never_jams_is_an_error(tmp_path):
    """64 disks in a box 8 times taller than their placement needs start at phi = 0.24; a
    budget of 3/4 of the estimate lets the loose steps reach phi = 0.6, not jamming."""
    loose = {"system": {"n": 64, "box": [57.0, 400.0]},
             "protocol": {"loose_strain_step": 0.01}}
    budget = math.ceil(REFUSED_BELOW * LegSteps.of(tiny(**loose)).compress) + 1
    cfg = tiny(system=loose["system"], protocol={**loose["protocol"],
                                                 "max_steps_per_leg": budget})
    with pytest.raises(experiment.ProtocolError) as err:
        experiment.run(cfg, tmp_path / "run", stream=io.StringIO())
    msg = str(err.value)
    assert f"the compression did not jam within its step budget of {budget} steps" in msg
    assert "too few disks for the box (system.n, system.box)" in msg
    # what it measured stays on disk
    rows = read_table(tmp_path / "run" / "seeds" / "seed_3" / "steps.csv")
    assert len(rows["step"]) == budget and rows["leg_end"][-1] == "step_budget"
    pc = cfg.protocol
    assert rows["phi"][-1] < 0.7 and rows["pressure"][-1] < pc.p_floor * pc.p_max


@pytest.mark.slow
def test_the_report_of_a_run_stopped_in_its_measured_leg(tiny_run, tmp_path, capsys):
    """A run killed two steps into its measured decompression: the report says the leg did
    not finish and draws what it can, here and with the leg included."""
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    lines = (run / "steps.csv").read_text().splitlines(keepends=True)
    head = lines[0].split(",")
    cycle, direction = head.index("cycle"), head.index("direction")
    first = next(k for k, line in enumerate(lines[1:], 1)
                 if line.split(",")[cycle] == "1" and line.split(",")[direction] == "decompress")
    (run / "steps.csv").write_text("".join(lines[:first + 2]))
    assert cli.main(["report", str(run)]) == 0
    err = capsys.readouterr().err
    assert "report: not drawn: report: ValueError: no measured decompression leg" in err
    results = json.loads((run / "report" / "results.json").read_text())
    assert results["legs"][-1]["end"] == "" and not results["legs"][-1]["reached"]
    assert "(not finished)" in (run / "report" / "report.html").read_text()
    assert (run / "report" / "hysteresis.png").exists()

    assert cli.main(["report", str(run), "--include-cut", "--out", str(tmp_path / "r2")]) == 0
    results = json.loads((tmp_path / "r2" / "results.json").read_text())
    assert results["legs"] == 1 and results["C"] == 2
    assert "cycle 1 decompress: not finished after 2 steps" in results["legs_not_whole"][0]["why"]


@pytest.mark.slow
def test_a_worker_reports_the_protocol_error_as_one_line(tmp_path):
    """Seeds in worker processes: the same error, its message alone (no worker traceback)."""
    loose = {"system": {"n": 64, "box": [57.0, 400.0]},
             "protocol": {"loose_strain_step": 0.01}}
    budget = math.ceil(REFUSED_BELOW * LegSteps.of(tiny(**loose)).compress) + 1
    cfg = tiny(seeds=[3, 4], system=loose["system"],
               protocol={**loose["protocol"], "max_steps_per_leg": budget})
    with pytest.raises(RuntimeError) as err:
        experiment.run(cfg, tmp_path / "run", stream=io.StringIO(), workers=2)
    assert str(err.value).startswith("ProtocolError: seed 3 cycle 0: the compression did not "
                                     f"jam within its step budget of {budget} steps")
    assert "\n" not in str(err.value)
