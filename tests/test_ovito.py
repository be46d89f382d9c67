"""Our snapshots open in OVITO (the `ovito` module from PyPI) as a user's OVITO would."""

import numpy as np
import pytest

from granslip.io import lammps

ovito = pytest.importorskip("ovito")

# How a user maps granslip's per-contact dump local columns onto OVITO bonds.
CONTACT_COLUMNS = ["Particle Identifiers.1", "Particle Identifiers.2", "Overlap", "Normal Force",
                   "Ftx", "Fty", "Coulomb Limit", "Truncated", "Slipped", "Bx", "By"]


def test_snapshot_opens_in_ovito_with_contacts_as_bonds(tiny_run):
    from ovito.io import import_file
    from ovito.modifiers import LoadTrajectoryModifier

    snaps = sorted((tiny_run / "seeds" / "seed_3" / "snapshots").glob("*.particles.dump"))
    part_file = snaps[len(snaps) // 2]
    con_file = str(part_file).replace(".particles.", ".contacts.")
    pipeline = import_file(str(part_file))
    mod = LoadTrajectoryModifier()
    mod.source.load(con_file, columns=CONTACT_COLUMNS)
    pipeline.modifiers.append(mod)
    data = pipeline.compute()
    ours = lammps.read_dump(part_file)[0]
    contacts = lammps.read_dump(con_file)[0]
    assert data.particles.count == len(ours["id"])
    assert np.allclose(np.sort(data.particles["Radius"]), np.sort(ours["radius"]))
    o = np.argsort(np.asarray(data.particles["Particle Identifier"]))
    assert np.allclose(np.asarray(data.particles.positions)[o, :2],
                       np.column_stack([ours["x"], ours["y"]])[np.argsort(ours["id"])])
    assert data.particles.bonds.count == len(contacts["id1"])
    assert np.allclose(np.sort(np.asarray(data.particles.bonds["Normal Force"])),
                       np.sort(contacts["fn"]))
