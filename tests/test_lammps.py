"""Side by side with LAMMPS pair gran/{hertz,hooke}/history (needs the lammps[mpi] package)."""

import subprocess
import sys

import numpy as np
import pytest

from granslip.engine import ContactLaw, Simulation, measure
from granslip.io import lammps
from granslip.protocol.packing import periodic_packing
from granslip.testing import lammps_ref

pytestmark = pytest.mark.lammps

PAIRS = {
    "hertz": "gran/hertz/history 2e4 NULL 50 NULL {mu} 1",
    "hooke": "gran/hooke/history 2e3 NULL 5 NULL {mu} 1",
}
DT, STEPS, VISCOUS, SKIN = 1e-3, 500, 0.1, 0.1


@pytest.fixture(scope="module")
def datafile(tmp_path_factory):
    """600 bidisperse unit-mass disks at phi = 0.85, random velocities and spins."""
    st = periodic_packing(600, 0.85, seed=3)
    rng = np.random.default_rng(5)
    st.v[:] = rng.normal(0, 0.5, st.v.shape)
    st.omega[:] = rng.normal(0, 1.0, st.n)
    path = tmp_path_factory.mktemp("lmp") / "data.lmp"
    lammps.write_data(path, st)
    return path


def compare(ref_frame, state, fscale):
    o = np.argsort(state.tag)
    assert np.array_equal(ref_frame["id"].astype(int), state.tag[o])
    length = state.box.length
    d = state.x[o] - np.column_stack([ref_frame["x"], ref_frame["y"]])
    d -= length * np.round(d / length)
    ft = state.force_torque[o]
    return {
        "position": float(np.abs(d).max()),
        "force": float(np.abs(ft[:, :2] - np.column_stack([ref_frame["fx"],
                                                           ref_frame["fy"]])).max() / fscale),
        "torque": float(np.abs(ft[:, 2] - ref_frame["tqz"]).max() / fscale),
    }


@pytest.mark.parametrize("model", ["hertz", "hooke"])
@pytest.mark.parametrize("mu", [0.1, 0.5])
def test_trajectory_agrees_with_lammps(datafile, tmp_path, model, mu):
    pair = PAIRS[model].format(mu=mu)
    lammps_ref.run(tmp_path, lammps_ref.script(str(datafile), pair, DT, STEPS, viscous=VISCOUS,
                                                disc=True, skin=SKIN, dump="ref.dump"))
    ref = lammps.read_dump(tmp_path / "ref.dump")[-1]
    assert ref["step"] == STEPS
    st = lammps.read_data(datafile, disc=True)
    sim = Simulation(st, ContactLaw.from_lammps(pair), DT, skin=SKIN, viscous=VISCOUS)
    sim.run(STEPS)
    con = measure.contacts(sim)
    fscale = float(np.mean(np.linalg.norm(con.force, axis=1)))
    dev = compare(ref, st, fscale)
    print(f"{model} mu={mu}: largest deviations {dev}")
    assert dev["position"] < 1e-9
    assert dev["force"] < 1e-7
    assert dev["torque"] < 1e-7
    # the comparison exercised what it should: rebuilds, sliding contacts, rotation
    assert sim.neighbor_builds >= 3
    assert st.slip_counts()["contacts"] > 20
    assert np.abs(st.omega).max() > 0.1


def test_md_command_reproduces_lammps_dump(datafile, tmp_path):
    pair = PAIRS["hertz"].format(mu=0.5)
    lammps_ref.run(tmp_path, lammps_ref.script(str(datafile), pair, DT, 200, dump="ref.dump",
                                                dump_every=100))
    cmd = [sys.executable, "-m", "granslip.cli", "md", str(datafile), "--pair", pair,
           "--timestep", str(DT), "--run", "200", "--dump", str(tmp_path / "gs.dump"),
           "--dump-every", "100", "--dump-contacts", str(tmp_path / "contacts.dump")]
    subprocess.run(cmd, check=True, capture_output=True)
    ref = lammps.read_dump(tmp_path / "ref.dump")
    ours = lammps.read_dump(tmp_path / "gs.dump")
    assert [f["step"] for f in ours] == [f["step"] for f in ref] == [0, 100, 200]
    for a, b in zip(ref, ours):
        for col in ("x", "y", "vx", "vy", "omegaz", "fx", "fy", "tqz", "radius"):
            scale = max(1.0, float(np.abs(a[col]).mean()))
            assert np.abs(a[col] - b[col]).max() < 1e-7 * scale, col
    contacts = lammps.read_dump(tmp_path / "contacts.dump")
    assert len(contacts) == 3 and len(contacts[-1]["fn"]) > 500
    assert np.all(contacts[-1]["overlap"] > 0)


def test_masses_from_density_follow_lammps(tmp_path):
    st = periodic_packing(60, 0.5, seed=2)
    rng = np.random.default_rng(1)
    st.mass[:] = rng.uniform(0.5, 3.0, st.n)
    lammps.write_data(tmp_path / "data.lmp", st)
    lammps_ref.run(tmp_path, lammps_ref.script("data.lmp", PAIRS["hooke"].format(mu=0.5), DT,
                                                0, dump="m.dump", dump_every=1))
    ref = lammps.read_dump(tmp_path / "m.dump")[0]
    ours = lammps.read_data(tmp_path / "data.lmp")
    o = np.argsort(ours.tag)
    assert np.allclose(ours.mass[o], ref["mass"], rtol=1e-15, atol=0)
    assert np.allclose(ours.mass[o], st.mass[np.argsort(st.tag)], rtol=1e-14)


def _md(datafile, tmp_path, pair, steps, *flags):
    """`granslip md` as a user runs it; returns its last dump frame."""
    cmd = [sys.executable, "-m", "granslip.cli", "md", str(datafile), "--pair", pair,
           "--timestep", str(DT), "--run", str(steps), "--disc", "--skin", str(SKIN),
           "--dump", str(tmp_path / "gs.dump"), *flags]
    subprocess.run(cmd, check=True, capture_output=True)
    return lammps.read_dump(tmp_path / "gs.dump")[-1]


def _deviation(ref, ours, rows):
    """Largest deviations of positions, forces and torques over ``rows`` (forces and torques
    over the mean force magnitude)."""
    fscale = float(np.mean(np.hypot(ref["fx"][rows], ref["fy"][rows])))
    return {
        "position": max(float(np.abs(ref[c][rows] - ours[c][rows]).max()) for c in "xy"),
        "force": max(float(np.abs(ref[c][rows] - ours[c][rows]).max()) for c in ("fx", "fy"))
        / fscale,
        "torque": float(np.abs(ref["tqz"][rows] - ours["tqz"][rows]).max()) / fscale,
        "omega": float(np.abs(ref["omegaz"][rows]).max()),
    }


@pytest.mark.parametrize("fixes, flags", [
    ({"viscous_sphere": 0.05}, ["--viscous-sphere", "0.05"]),
    ({"cundall": (0.3, 0.2)}, ["--cundall", "0.3", "0.2"]),
    ({"viscous": VISCOUS, "viscous_sphere": 0.05, "cundall": (0.1, 0.4)},
     ["--viscous", str(VISCOUS), "--viscous-sphere", "0.05", "--cundall", "0.1", "0.4"]),
])
def test_damping_fixes_agree_with_lammps(datafile, tmp_path, fixes, flags):
    """fix viscous/sphere and fix damping/cundall (LAMMPS' GRANULAR package) and granslip's
    rotational and local damping, on the same 600-disk packing with spins."""
    pair = PAIRS["hertz"].format(mu=0.5)
    lammps_ref.run(tmp_path, lammps_ref.script(str(datafile), pair, DT, STEPS, disc=True,
                                                skin=SKIN, dump="ref.dump", **fixes))
    ref = lammps.read_dump(tmp_path / "ref.dump")[-1]
    ours = _md(datafile, tmp_path, pair, STEPS, *flags)
    dev = _deviation(ref, ours, slice(None))
    print(f"{fixes}: largest deviations {dev}")
    assert dev["position"] < 1e-9 and dev["force"] < 1e-7 and dev["torque"] < 1e-7
    assert dev["omega"] > 0.1  # rotation was exercised
    # the damping did something: the run without it ends elsewhere
    plain = _md(datafile, tmp_path, pair, STEPS)
    assert _deviation(ref, plain, slice(None))["position"] > 1e-6


@pytest.fixture(scope="module")
def walled_datafile(tmp_path_factory):
    """A walled packing (the protocol's: free types 1, 2; wall types 3-6 at rest), free disks
    with random velocities, in a box with room around the walls."""
    from granslip.engine import Box
    from granslip.protocol.packing import walled_packing

    st, _ = walled_packing(300, seed=4, phi_init=0.8)
    rng = np.random.default_rng(7)
    free = st.wall < 0
    st.v[free] = rng.normal(0, 0.5, (int(free.sum()), 2))
    st.omega[free] = rng.normal(0, 1.0, int(free.sum()))
    st.box = Box(st.box.lo - 2.0, st.box.hi + 2.0, (False, False))
    path = tmp_path_factory.mktemp("walled") / "walled.lmp"
    lammps.write_data(path, st)
    return path


@pytest.mark.slow
@pytest.mark.parametrize("fix_freeze", [False, True])
def test_frozen_wall_deck_agrees_with_lammps(walled_datafile, tmp_path, fix_freeze):
    """A deck whose wall types are left out of the integrator (and, with fix freeze, take the
    moving particle's mass as effective mass) runs as it is with --freeze-types."""
    pair = PAIRS["hertz"].format(mu=0.5)
    walls = (3, 4, 5, 6)
    lammps_ref.run(tmp_path, lammps_ref.script(
        str(walled_datafile), pair, DT, STEPS, viscous=VISCOUS, freeze_types=walls,
        fix_freeze=fix_freeze, disc=True, skin=SKIN, boundary="f f", dump="ref.dump"))
    ref = lammps.read_dump(tmp_path / "ref.dump")[-1]
    flags = ["--viscous", str(VISCOUS), "--boundary", "f f", "--freeze-types", "3", "4",
             "5", "6"] + (["--fix-freeze"] if fix_freeze else [])
    ours = _md(walled_datafile, tmp_path, pair, STEPS, *flags)
    assert np.array_equal(ref["id"], ours["id"])
    mobile = ref["type"] <= 2
    dev = _deviation(ref, ours, mobile)
    print(f"fix freeze {fix_freeze}: largest deviations of the mobile disks {dev}")
    assert dev["position"] < 1e-9 and dev["force"] < 1e-7 and dev["torque"] < 1e-7
    start = lammps.read_data(walled_datafile, periodic=(False, False))
    o = np.argsort(start.tag)
    frozen = ~mobile
    assert np.array_equal(ours["x"][frozen], start.x[o][frozen, 0])  # walls never moved
    # the walls were hit: the effective-mass rule matters (the other rule ends elsewhere)
    other = _md(walled_datafile, tmp_path, pair, STEPS, *[f for f in flags
                                                          if f != "--fix-freeze"]
                + ([] if fix_freeze else ["--fix-freeze"]))
    assert _deviation(ref, other, mobile)["position"] > 1e-8
