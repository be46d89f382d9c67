"""granslip: DEM of frictional 2D disk packings and of their decompression slip events.

Layout (one obvious place for each thing):

- ``granslip.engine``   state, neighbor search, contact laws, integrators, measurements
- ``granslip.protocol`` packing preparation, step policies, steppers, relaxation, the experiment
- ``granslip.analysis`` fits, exponents, figures, the HTML report
- ``granslip.io``       LAMMPS data/dump files, snapshots, checkpoints, run directories
- ``granslip.config``   the validated TOML configuration and its presets
- ``granslip.cli``      the ``granslip`` command

The Python API (see the README): `Config`, `run`, `read_steps`, `Analysis`.
"""

from granslip import _threads  # noqa: F401  (must run before numba is imported)

__version__ = "0.3.0.dev0"
__all__ = ["Analysis", "Config", "read_steps", "run", "__version__"]


def run(config, out, resume: bool = False, workers: int | None = None, report: bool = True):
    """Run ``config`` (a `Config`) into the new run directory ``out`` (or continue it with
    ``resume=True``, when ``config`` may be None), then write its report unless ``report`` is
    False or the config says not to. Progress goes to stderr. Returns the run directory."""
    from pathlib import Path

    from granslip import config as config_mod
    from granslip.protocol import experiment

    experiment.run(config, out, resume=resume, workers=workers)
    if report and config_mod.load(Path(out) / "config.toml").output.report:
        from granslip.analysis.report import write_report

        write_report([out])
    return Path(out)


def read_steps(run_dir):
    """The per-step table of a run as a pandas DataFrame, one row per quasistatic step (the
    seeds' own tables, joined, while a run is still going)."""
    from pathlib import Path

    import pandas as pd

    run_dir = Path(run_dir)
    joined = run_dir / "steps.csv"
    if joined.exists():
        return pd.read_csv(joined, keep_default_na=False, na_values=[""])
    parts = sorted((run_dir / "seeds").glob("seed_*/steps.csv"))
    if not parts:
        raise FileNotFoundError(f"{run_dir}: no step table (not a granslip run, or not started)")
    return pd.concat([pd.read_csv(p, keep_default_na=False, na_values=[""]) for p in parts],
                     ignore_index=True)


def __getattr__(name):
    # the heavy modules load on first use, so that `import granslip` stays cheap
    if name == "Config":
        from granslip.config import Config

        return Config
    if name == "Analysis":
        from granslip.analysis.report import Analysis

        return Analysis
    raise AttributeError(f"module 'granslip' has no attribute {name!r}")
