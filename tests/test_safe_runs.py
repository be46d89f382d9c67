"""A run folder has one writer, keeps the physics it started with, and says so."""

import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import tiny

from granslip import config
from granslip.io.rundir import RunDir, RunLockedError, join_tables
from granslip.protocol.relaxation import Diagnosis


def granslip(*args):
    return subprocess.run([sys.executable, "-m", "granslip.cli", *args], capture_output=True,
                          text=True)


@pytest.fixture
def finished_run(tiny_run, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(tiny_run, out)
    (out / "lock").unlink(missing_ok=True)
    return out


def test_a_second_writer_is_refused_naming_the_first(finished_run):
    with RunDir(finished_run).lock():
        res = granslip("run", "--resume", str(finished_run))
        assert res.returncode == 2
        assert f"process {os.getpid()}" in res.stderr and "being written" in res.stderr
        with pytest.raises(RunLockedError):  # in this process too
            with RunDir(finished_run).lock():
                pass
    assert granslip("run", "--resume", str(finished_run)).returncode == 0


def test_a_lock_left_by_a_killed_process_does_not_block(finished_run):
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from granslip.io.rundir import RunDir\n"
         "with RunDir(sys.argv[1]).lock():\n    print('held', flush=True); time.sleep(60)",
         str(finished_run)], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    assert "being written" in granslip("run", "--resume", str(finished_run)).stderr
    holder.send_signal(signal.SIGKILL)
    holder.wait(timeout=30)
    assert (finished_run / "lock").exists()  # the file stays; the lock went with the process
    res = granslip("run", "--resume", str(finished_run))
    assert res.returncode == 0, res.stderr


def _exited(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] in ("Z", "X")  # a zombie has ended
    except FileNotFoundError:
        return True


@pytest.mark.skipif(not os.path.exists("/proc/self/task"), reason="reads /proc (Linux)")
def test_workers_end_when_their_parent_is_killed():
    """A parent killed outright (no cleanup runs) leaves no worker writing: its lock died
    with it, and a resume would write the same seed folders."""
    parent = subprocess.Popen(
        [sys.executable, "-c", "from granslip._workers import run_tasks\n"
         "run_tasks('time:sleep', [(120,), (120,)], 2)"])
    children = f"/proc/{parent.pid}/task/{parent.pid}/children"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        workers = [int(p) for p in open(children).read().split()]
        if len(workers) == 2:
            break
        time.sleep(0.1)
    assert len(workers) == 2
    time.sleep(1.0)  # the workers are past their start-up
    parent.send_signal(signal.SIGKILL)
    parent.wait(timeout=30)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and not all(_exited(w) for w in workers):
        time.sleep(0.2)
    alive = [w for w in workers if not _exited(w)]
    for w in alive:
        os.kill(w, signal.SIGKILL)
    assert not alive, "workers outlived their parent"


def test_an_edited_config_is_not_resumed(finished_run):
    path = finished_run / "config.toml"
    cfg = config.load(path)
    edited = cfg.with_changes({"contact.xmu": 0.3, "relax.viscous": 0.7})
    path.write_text(edited.dump())
    res = granslip("run", "--resume", str(finished_run))
    assert res.returncode == 2
    assert "contact.xmu" in res.stderr and "relax.viscous" in res.stderr
    assert str(path) in res.stderr
    path.write_text(cfg.dump())
    assert granslip("run", "--resume", str(finished_run)).returncode == 0


def test_a_run_started_by_0_2_still_resumes(finished_run):
    """granslip 0.2 recorded no config in meta.json: nothing to compare, resumed as it is."""
    import json

    meta = json.loads((finished_run / "meta.json").read_text())
    for key in ("config", "config_sha256"):
        meta.pop(key)
    (finished_run / "meta.json").write_text(json.dumps(meta))
    assert granslip("run", "--resume", str(finished_run)).returncode == 0


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_workers_must_be_at_least_one(tmp_path, command):
    cfgfile = tmp_path / "c.toml"
    cfgfile.write_text(config.dump(tiny()))
    target = str(cfgfile)
    if command == "sweep":
        target = str(tmp_path / "s.toml")
        (tmp_path / "s.toml").write_text(f'base = "{cfgfile}"\n[grid]\n"seeds" = [[1], [2]]\n')
    res = granslip(command, target, "--out", str(tmp_path / "out"), "--workers", "0")
    assert res.returncode == 2 and "at least 1" in res.stderr
    assert not (tmp_path / "out" / "config.toml").exists()


def test_advice_for_a_missed_relaxation_fits_its_timestep():
    d = Diagnosis(1e-3, 1e-4, 12, 7, False, 3, "sliding", fixed_dt=False)
    assert "relax.dt_fraction" in d.sentence() and "integration.dt" not in d.sentence()
    fixed = Diagnosis(1e-3, 1e-4, 12, 7, False, 3, "sliding", fixed_dt=True)
    assert "integration.dt" in fixed.sentence()
    assert "lower relax.dt_fraction" not in fixed.sentence()


def test_a_lock_is_held_while_the_run_writes(tmp_path):
    """The folder of a live run is locked from its first write to its last."""
    cfgfile = tmp_path / "c.toml"
    cfgfile.write_text(config.dump(tiny(output={"checkpoint_seconds": 0.05})))
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "granslip.cli", "run", str(cfgfile),
                             "--out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not (out / "meta.json").exists():
            time.sleep(0.05)
        with pytest.raises(RunLockedError, match=f"process {proc.pid}"):
            with RunDir(out).lock():
                pass
    finally:
        proc.kill()
        proc.wait(timeout=30)


def test_a_table_written_with_other_columns_is_not_appended_to(finished_run):
    """A resume by a version whose step table has other columns would append rows under the
    old header: refused, naming the columns, and the file left as it was. A finished seed
    is not written again, so its table does not stop a resume."""
    steps = next(finished_run.glob("seeds/*/steps.csv"))
    lines = steps.read_text().splitlines(keepends=True)
    head = lines[0].rstrip("\n").split(",")
    old = ",".join(c for c in head if c != "fallback") + "\n"
    steps.write_text(old + "".join(lines[1:]))
    before = steps.read_bytes()
    assert granslip("run", "--resume", str(finished_run)).returncode == 0
    assert steps.read_bytes() == before
    (steps.parent / "done").unlink()  # the seed is resumed from its last checkpoint
    res = granslip("run", "--resume", str(finished_run))
    assert res.returncode == 2, res.stderr
    assert str(steps) in res.stderr and "'fallback'" in res.stderr
    assert steps.read_bytes() == before


def test_a_table_read_in_chunks_keeps_its_types_and_bits(tmp_path):
    """A column with a text cell only in a late chunk (past the rows the reader looks at
    first) is text throughout (its numbers as written); a text column's strings join across
    chunks of any width; a numeric column's floats, of any magnitude, are the shortest
    round-trip reprs they were written with; a header alone is an empty table; ``columns``
    reads only those."""
    from granslip.io.rundir import read_table

    n, late = 230, 200
    rng = np.random.default_rng(3)
    a = (rng.normal(size=n) * 10.0 ** rng.uniform(-300, 300, n)).tolist()
    rows = [f"{x!r},{i},{'' if i == late else repr(x / 7)},{'stick' if i < 9 else 'slip' * i}"
            for i, x in enumerate(a)]
    path = tmp_path / "t.csv"
    path.write_text("a,step,b,status\n" + "\n".join(rows) + "\n")
    status = np.array(["stick"] * 9 + ["slip" * i for i in range(9, n)])
    for chunk in (7, 100, 1000):
        t = read_table(path, chunk_rows=chunk)
        assert list(t) == ["a", "step", "b", "status"]
        assert t["status"].dtype == status.dtype and np.array_equal(t["status"], status)
        assert t["a"].dtype == float and np.array_equal(t["a"], a)
        assert np.array_equal(t["step"], np.arange(float(n)))
        assert t["b"].dtype.kind == "U" and t["b"][late] == "" and t["b"][0] == repr(a[0] / 7)
    only = read_table(path, ["b", "a"], chunk_rows=4)
    assert list(only) == ["a", "b"] and np.array_equal(only["a"], a)
    numbers = read_table(path, ["a", "step"], chunk_rows=40)
    assert np.array_equal(numbers["a"], a) and np.array_equal(numbers["step"], np.arange(n))
    (tmp_path / "h.csv").write_text("a,b\n")
    assert read_table(tmp_path / "h.csv", chunk_rows=2) == {}


def test_joined_tables_keep_one_header_and_a_failed_join_keeps_the_old_file(tmp_path):
    parts = []
    for k, rows in enumerate((["1,a", "2,b"], [], ["3,c"])):
        p = tmp_path / f"part{k}.csv"
        p.write_text("".join(f"{r}\n" for r in ["seed,name", *rows]))
        parts.append(p)
    out = tmp_path / "joined.csv"
    join_tables(parts, out)
    assert out.read_text() == "seed,name\n1,a\n2,b\n3,c\n"
    with pytest.raises(FileNotFoundError):
        join_tables([*parts, tmp_path / "missing.csv"], out)
    assert out.read_text() == "seed,name\n1,a\n2,b\n3,c\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "joined.csv", "part0.csv", "part1.csv", "part2.csv"]
