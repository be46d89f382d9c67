"""LAMMPS files: data files (``atom_style sphere``, 2D) in, ``dump custom``/``dump local`` out.

Masses follow LAMMPS' ``read_data`` for ``atom_style sphere`` exactly: the Atoms section gives
a diameter and a density, and LAMMPS sets ``mass = density * 4/3 pi r^3`` in 2D as in 3D (the
area-density rule of LAMMPS is only that of ``set density/disc``). A zero diameter (a point
particle) takes the density as the mass.
"""

from __future__ import annotations

import contextlib
import math
import os
from pathlib import Path

import numpy as np

from granslip.engine.state import DISK_INERTIA, SPHERE_INERTIA, Box, State


class DataFileError(ValueError):
    pass


def read_data(path, periodic=(True, True), disc: bool = False,
              freeze_types=()) -> State:
    """Read a 2D LAMMPS data file of ``atom_style sphere``.

    Particles of ``freeze_types`` become wall particles (group 0): they never move and never
    interact with each other, as a deck's wall group that is left out of the integrator (they
    must be at rest in the file: LAMMPS would keep a velocity in the contact damping without
    moving them, which granslip does not emulate)."""
    path = Path(path)
    lines = path.read_text().splitlines()
    natoms = None
    bounds = {}
    sections: dict[str, list[str]] = {}
    k = 1  # the first line is a title
    current = None
    while k < len(lines):
        raw = lines[k].split("#", 1)
        line = raw[0].strip()
        k += 1
        if not line:
            continue
        words = line.split()
        if current is None and len(words) >= 2 and words[-1] == "atoms":
            natoms = int(words[0])
        elif current is None and len(words) == 4 and words[2].endswith("lo"):
            bounds[words[2][0]] = (float(words[0]), float(words[1]))
        elif words[0] in ("Atoms", "Velocities", "Masses", "Bonds"):
            current = words[0]
            sections[current] = []
            style = raw[1].strip() if len(raw) > 1 else "sphere"
            if current == "Atoms" and style and style != "sphere":
                raise DataFileError(f"{path}: Atoms section is '{style}'; only atom_style "
                                    "sphere is supported")
        elif current is not None and words[0][0].isalpha():
            current = words[0]
            sections[current] = []
        elif current is not None:
            sections[current].append(line)
        # other header lines (atom types, tilt factors, ...) are not needed
    if natoms is None or "Atoms" not in sections:
        raise DataFileError(f"{path}: no atom count or no Atoms section")
    if "x" not in bounds or "y" not in bounds:
        raise DataFileError(f"{path}: missing 'xlo xhi' or 'ylo yhi' line")
    atoms = [s.split() for s in sections["Atoms"]]
    if len(atoms) != natoms:
        raise DataFileError(f"{path}: header says {natoms} atoms, Atoms section has "
                            f"{len(atoms)}")
    a = np.array([[float(w) for w in row[:7]] for row in atoms])
    if a.shape[1] < 7:
        raise DataFileError(f"{path}: Atoms lines must be 'id type diameter density x y z'")
    order = np.argsort(a[:, 0])
    a = a[order]
    images = np.zeros((natoms, 2), np.int32)
    if all(len(row) >= 10 for row in atoms):
        im = np.array([[int(w) for w in row[7:9]] for row in atoms])[order]
        images[:] = im
    diameter, density = a[:, 2], a[:, 3]
    radius = 0.5 * diameter
    if np.any(radius <= 0):
        raise DataFileError(f"{path}: every disk needs a positive diameter")
    mass = density * (4.0 * math.pi / 3.0 * radius * radius * radius)
    if np.any(mass <= 0):
        raise DataFileError(f"{path}: invalid (non-positive) density")
    box = Box([bounds["x"][0], bounds["y"][0]], [bounds["x"][1], bounds["y"][1]], periodic)
    state = State(a[:, 4:6], radius, box, mass=mass,
                  inertia=DISK_INERTIA if disc else SPHERE_INERTIA,
                  tag=a[:, 0].astype(np.int64), ptype=a[:, 1].astype(np.int32))
    state.image[:] = images
    if "Velocities" in sections:
        vel = np.array([[float(w) for w in s.split()[:7]] for s in sections["Velocities"]])
        pos = {t: n for n, t in enumerate(state.tag)}
        for row in vel:
            n = pos[int(row[0])]
            state.v[n] = row[1:3]
            state.omega[n] = row[6]
    if len(freeze_types):
        types = sorted({int(t) for t in freeze_types})
        missing = [t for t in types if not np.any(state.ptype == t)]
        if missing:
            raise DataFileError(f"{path}: --freeze-types {' '.join(map(str, missing))}: no "
                                f"atom of that type (types present: "
                                f"{' '.join(map(str, np.unique(state.ptype)))})")
        frozen = np.isin(state.ptype, types)
        if np.any(state.v[frozen]) or np.any(state.omega[frozen]):
            raise DataFileError(f"{path}: atoms of the frozen type(s) {types} have non-zero "
                                "velocities; a frozen particle never moves: set their "
                                "velocities to 0 in the Velocities section")
        state.wall[frozen] = 0
        if not np.any(~frozen):
            raise DataFileError(f"{path}: --freeze-types freezes every atom; nothing moves")
    return state


def write_data(path, state: State, title: str = "granslip") -> None:
    """Write a 2D data file (``atom_style sphere``) that LAMMPS reads back exactly."""
    o = np.argsort(state.tag)
    lo, hi = state.box.lo.tolist(), state.box.hi.tolist()
    out = [f"LAMMPS data file written by {title}", "", f"{state.n} atoms",
           f"{int(state.ptype.max())} atom types", "",
           f"{lo[0]!r} {hi[0]!r} xlo xhi", f"{lo[1]!r} {hi[1]!r} ylo yhi",
           "-0.5 0.5 zlo zhi", "", "Atoms # sphere", ""]
    r = state.radius[o]
    dens = state.mass[o] / (4.0 * math.pi / 3.0 * r * r * r)
    rows = zip(state.tag[o].tolist(), state.ptype[o].tolist(), (2 * r).tolist(),
               dens.tolist(), state.x[o].tolist(), state.image[o].tolist())
    for tag, typ, diam, den, (x, y), (ix, iy) in rows:
        out.append(f"{tag} {typ} {diam!r} {den!r} {x!r} {y!r} 0.0 {ix} {iy} 0")
    out += ["", "Velocities", ""]
    for tag, (vx, vy), w in zip(state.tag[o].tolist(), state.v[o].tolist(),
                                state.omega[o].tolist()):
        out.append(f"{tag} {vx!r} {vy!r} 0.0 0.0 0.0 {w!r}")
    atomic_write_text(path, "\n".join(out) + "\n")


def _box_header(state: State) -> list[str]:
    lo, hi = state.box.lo.tolist(), state.box.hi.tolist()
    pb = " ".join("pp" if p else "ff" for p in state.box.periodic)
    return [f"ITEM: BOX BOUNDS {pb} pp", f"{lo[0]!r} {hi[0]!r}", f"{lo[1]!r} {hi[1]!r}",
            "-0.5 0.5"]


DUMP_COLUMNS = "id type x y vx vy omegaz fx fy tqz radius"


def dump_custom_frame(state: State, extra: dict | None = None) -> str:
    """One ``dump custom`` frame, sorted by id, every number at full precision; ``extra``
    adds per-particle columns (name -> array in the state's order)."""
    extra = extra or {}
    order = np.argsort(state.tag)
    lines = ["ITEM: TIMESTEP", str(state.step), "ITEM: NUMBER OF ATOMS", str(state.n)]
    lines += _box_header(state)
    lines.append(f"ITEM: ATOMS {' '.join([DUMP_COLUMNS, *extra])}")
    cols = np.column_stack([state.x, state.v, state.omega, state.force_torque,
                            state.radius, *extra.values()])[order].tolist()
    for tag, typ, row in zip(state.tag[order].tolist(), state.ptype[order].tolist(), cols):
        lines.append(f"{tag} {typ} " + " ".join(map(repr, row)))
    return "\n".join(lines) + "\n"


CONTACT_COLUMNS = "id1 id2 overlap fn ftx fty mufn truncated slipped bx by"


def dump_local_frame(state: State, con) -> str:
    """Per-contact ``dump local`` frame (OVITO reads it as bonds between id1 and id2)."""
    lines = ["ITEM: TIMESTEP", str(state.step), "ITEM: NUMBER OF ENTRIES", str(len(con))]
    lines += _box_header(state)
    lines.append(f"ITEM: ENTRIES {CONTACT_COLUMNS}")
    cols = np.column_stack([con.overlap, con.fn, con.ft, con.mu_fn]).tolist()
    flags = np.column_stack([con.truncated, con.slipped]).astype(int).tolist()
    rows = zip(con.tag_i.tolist(), con.tag_j.tolist(), cols, flags, con.branch.tolist())
    for a, b, vals, (tr, sl), (bx, by) in rows:
        lines.append(f"{a} {b} " + " ".join(map(repr, vals)) + f" {tr} {sl} {bx!r} {by!r}")
    return "\n".join(lines) + "\n"


def read_dump(path) -> list[dict]:
    """Read a ``dump custom`` or ``dump local`` file into frames of numpy columns."""
    frames = []
    with open(path) as fh:
        lines = fh.read().splitlines()
    k = 0
    while k < len(lines):
        if lines[k].startswith("ITEM: TIMESTEP"):
            step = int(lines[k + 1])
            count = int(lines[k + 3])
            bounds = [tuple(map(float, lines[k + 5 + d].split()[:2])) for d in range(3)]
            head = lines[k + 8].split()[2:]
            rows = lines[k + 9:k + 9 + count]
            data = np.array([[float(w) for w in row.split()] for row in rows]).reshape(
                count, len(head))
            frame = {"step": step, "bounds": bounds}
            frame.update({name: data[:, c] for c, name in enumerate(head)})
            frames.append(frame)
            k += 9 + count
        else:
            k += 1
    return frames


@contextlib.contextmanager
def atomic_open(path):
    """A file to write that appears at ``path`` whole (fsync'ed, renamed) or not at all, so
    a reader never sees a partial file."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "w") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_text(path, text: str) -> None:
    with atomic_open(path) as fh:
        fh.write(text)
