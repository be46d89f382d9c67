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
    assert st.slip_counts()[0] > 20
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
