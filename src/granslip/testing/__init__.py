"""Reference runs for validation (LAMMPS side-by-side), used by tests and benchmarks."""
