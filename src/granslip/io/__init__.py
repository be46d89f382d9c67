"""Files: LAMMPS data and dump files, snapshots, checkpoints, run directories."""
