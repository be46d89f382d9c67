"""The run directory: config, provenance, per-step tables, snapshots, checkpoints, log.

Layout::

    RUN_DIR/
      config.toml          the resolved configuration (every default filled in)
      meta.json            granslip version, seeds (and any added later), timestep, P0, host,
                           start time
      log.txt              progress and events (non-converged relaxations, unjamming, resumes)
      steps.csv            all seeds' per-step tables, joined when every seed is done
      seeds/seed_<s>/
        steps.csv          this seed's per-step table, one row per quasistatic step
        checkpoint.npz     exact state + protocol cursor (atomically replaced)
        snapshots/         contact-resolved snapshots (LAMMPS dump custom + dump local)
        done               written when the seed has finished
      report/              figures, results.json, report.html

Every file is written through a temporary file and an atomic rename, or appended in whole,
fsync'ed blocks of rows, one with every checkpoint; a checkpoint records how many rows it
covers, and a resume cuts the table back to that count, so a crash at any moment loses at
most the work since the last checkpoint and never corrupts what is on disk.
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import hashlib
import io
import itertools
import json
import os
import platform
import shutil
import time
import zipfile
from pathlib import Path

import numpy as np

from granslip import __version__
from granslip.io.lammps import atomic_open, atomic_write_text


class CheckpointError(RuntimeError):
    pass


class RunLockedError(RuntimeError):
    """Another live process writes this run folder."""


class ConfigChangedError(ValueError):
    """The run folder's config was edited after the run started."""


class TableColumnsError(ValueError):
    """A table on disk has other columns than this version writes."""


def _flat(data: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in data.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


class RunDir:
    def __init__(self, path):
        self.path = Path(path)

    def seed_dir(self, seed: int) -> Path:
        return self.path / "seeds" / f"seed_{seed}"

    @property
    def config_path(self) -> Path:
        return self.path / "config.toml"

    def is_run(self) -> bool:
        """Whether the folder holds a granslip run (its config and provenance)."""
        try:
            return self.config_path.exists() and "granslip_version" in self.meta()
        except (OSError, ValueError):
            return False

    def check_new(self) -> None:
        """Refuse, before anything is written, a folder that already holds something: a
        granslip run (resume it instead) or anything else (never written into). A missing or
        empty folder is fine."""
        if self.is_run():
            raise FileExistsError(f"{self.path} already holds a run; resume it with "
                                  f"'granslip run --resume {self.path}' or choose another "
                                  "--out")
        if self.path.exists():
            if not self.path.is_dir():
                raise FileExistsError(f"{self.path} is a file, not a run directory; choose "
                                      "another --out")
            # a lock file alone is what a run killed before it wrote anything leaves
            entries = sorted(p.name for p in self.path.iterdir() if p.name != "lock")
            if entries:
                shown = ", ".join(entries[:3]) + (" ..." if len(entries) > 3 else "")
                raise FileExistsError(
                    f"{self.path} exists and is not a granslip run (it holds {len(entries)} "
                    f"{'entry' if len(entries) == 1 else 'entries'}: {shown}); nothing was "
                    "written. Choose a new or empty folder for --out")

    def create(self, config_text: str, meta: dict) -> None:
        self.path.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.config_path, config_text)
        import tomllib

        meta = dict(meta)
        meta.update(config=tomllib.loads(config_text),
                    config_sha256=hashlib.sha256(config_text.encode()).hexdigest(),
                    granslip_version=__version__, python=platform.python_version(),
                    host=platform.node(), started=time.strftime("%Y-%m-%dT%H:%M:%S%z"))
        atomic_write_text(self.path / "meta.json", json.dumps(meta, indent=2) + "\n")

    def add_seeds(self, config_text: str, added: list[int]) -> None:
        """Record seeds added to a run: its config with them, and in ``meta.json`` which
        came later with which version (the config the run started with is replaced: a
        resume checks against the one that now holds)."""
        import tomllib

        meta = self.meta()
        meta.setdefault("seeds_added", []).append(
            {"seeds": list(added), "granslip_version": __version__,
             "date": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        config = tomllib.loads(config_text)
        meta.update(config=config, seeds=config["seeds"],
                    config_sha256=hashlib.sha256(config_text.encode()).hexdigest())
        atomic_write_text(self.path / "meta.json", json.dumps(meta, indent=2) + "\n")
        atomic_write_text(self.config_path, config_text)

    def meta(self) -> dict:
        return json.loads((self.path / "meta.json").read_text())

    @contextlib.contextmanager
    def lock(self):
        """Hold the run folder for this process (``lock``, an advisory ``flock``, with the
        holder's pid and host). A second process is refused with the holder's name; a lock
        whose process died is free again (the kernel drops it with the process)."""
        self.path.mkdir(parents=True, exist_ok=True)
        fh = open(self.path / "lock", "a+")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            holder = fh.read().strip() or "another process"
            fh.close()
            raise RunLockedError(f"{self.path} is being written by {holder}; wait for it to "
                                 "finish or stop it, then resume") from None
        try:
            fh.seek(0)
            fh.truncate()
            fh.write(f"process {os.getpid()} on {platform.node()} since "
                     f"{time.strftime('%Y-%m-%d %H:%M:%S')}\n")
            fh.flush()
            yield
        finally:
            fh.close()  # releases the lock

    def check_config(self) -> None:
        """Refuse to resume a run whose ``config.toml`` was edited since it started: the
        physics would change in the middle of it. Runs of granslip 0.2 and older recorded
        no config, and are resumed as they are."""
        meta = self.meta()
        started = meta.get("config")
        if started is None:
            return
        import tomllib

        now = tomllib.loads(self.config_path.read_text())
        changed = sorted(k for k in set(_flat(started)) | set(_flat(now))
                         if _flat(started).get(k) != _flat(now).get(k))
        if changed:
            raise ConfigChangedError(
                f"{self.config_path} differs from the config the run started with "
                f"({', '.join(changed)}): resuming would change the physics in the middle "
                "of the run. Restore those keys, or start a new run with the edited config")

    def log(self, message: str) -> None:
        with open(self.path / "log.txt", "a") as fh:
            fh.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} {message}\n")


class Table:
    """A CSV table whose rows are kept in memory until `flush`, which appends them in one
    write and fsyncs: the run flushes with every checkpoint (and when it stops), so a
    crash loses at most the rows since the last checkpoint, which a resume redoes anyway."""

    def __init__(self, path, columns):
        self.path = Path(path)
        self.columns = list(columns)
        self._pending = io.StringIO()
        self._writer = csv.writer(self._pending, lineterminator="\n")
        self._on_disk = self._count_on_disk()
        self._buffered = 0
        self._header_checked = False

    def _check_header(self) -> None:
        """Rows appended under another header would be misread: refuse to touch the file
        (checked before the first change to it, so that a finished seed is never refused)."""
        if self._header_checked or not self.path.exists():
            return
        with open(self.path, newline="") as fh:
            head = next(csv.reader(fh), None)
        if head is not None and head != self.columns:
            new = [c for c in self.columns if c not in head]
            gone = [c for c in head if c not in self.columns]
            raise TableColumnsError(
                f"{self.path}: written with other columns (this version adds {new or 'none'}, "
                f"drops {gone or 'none'}; or orders them differently), by another granslip "
                "version (meta.json names it): resume the run with that version, or start "
                "a new one; the file is left as it is")
        self._header_checked = True

    def _count_on_disk(self) -> int:
        if not self.path.exists():
            return 0
        with open(self.path) as fh:
            return max(sum(1 for _ in fh) - 1, 0)

    def rows(self) -> int:
        """Rows written so far, flushed or not."""
        return self._on_disk + self._buffered

    def truncate(self, nrows: int) -> None:
        """Keep the header and the first ``nrows`` rows (rows after a checkpoint are redone);
        rows not yet flushed are dropped."""
        self._check_header()
        self._pending.seek(0)
        self._pending.truncate()
        self._buffered = 0
        if not self.path.exists():
            self._on_disk = 0
            return
        with open(self.path) as fh:
            lines = fh.readlines()
        atomic_write_text(self.path, "".join(lines[: nrows + 1]))
        self._on_disk = max(min(nrows, len(lines) - 1), 0)

    def append(self, row: dict) -> None:
        self._writer.writerow([_fmt(row[k]) for k in self.columns])
        self._buffered += 1

    def append_columns(self, columns: dict, shared: dict | None = None) -> None:
        """Many rows at once: ``columns`` as equal-length sequences (numpy arrays or lists) of
        numbers, ``shared`` the values every row has (the leading columns), formatted once."""
        shared = shared or {}
        head = io.StringIO()
        csv.writer(head, lineterminator="").writerow([_fmt(shared[k]) for k in self.columns
                                                      if k in shared])
        prefix = head.getvalue().replace("%", "%%") + "," if shared else ""
        # Python ints and floats, written with repr as `_fmt` and the csv module write them;
        # all rows in one %-formatting of a row template repeated (a join per row costs 3x)
        values = [np.asarray(columns[k]).tolist() for k in self.columns if k not in shared]
        nrows = len(values[0]) if values else 0
        if nrows:
            row = prefix + ",".join(["%r"] * len(values)) + "\n"
            self._pending.write((row * nrows) % tuple(itertools.chain.from_iterable(
                zip(*values))))
        self._buffered += nrows

    def flush(self) -> None:
        """Append the buffered rows to the file (the header first if it is new), fsync'ed."""
        text = self._pending.getvalue()
        self._check_header()
        new = not self.path.exists()
        if not text and not new:
            return
        if new:
            head = io.StringIO()
            csv.writer(head, lineterminator="\n").writerow(self.columns)
            text = head.getvalue() + text
        with open(self.path, "a") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        self._on_disk += self._buffered
        self._buffered = 0
        self._pending.seek(0)
        self._pending.truncate()


def _fmt(v):
    t = type(v)
    if t is float:
        return repr(v)
    if t is int or t is str:
        return v
    if isinstance(v, float | np.floating):
        return repr(float(v))
    if isinstance(v, np.integer):
        return int(v)
    return v


NOT_A_NUMBER = ["nan"]  # how Python writes a NaN into a table


def table_chunks(path, columns, chunk_rows: int = 1_000_000, kinds=float):
    """The ``columns`` of a CSV, ``chunk_rows`` rows at a time (nothing for an empty table),
    parsed by pandas' C reader as ``kinds`` (float, or a column -> float or str mapping): a
    table larger than memory, reduced as it is read. A cell of a float column that is not a
    number raises ValueError."""
    import pandas as pd

    try:
        for df in pd.read_csv(path, usecols=columns, dtype=kinds, keep_default_na=False,
                              na_values=NOT_A_NUMBER, chunksize=chunk_rows):
            yield {k: df[k].to_numpy() if (kinds.get(k) if isinstance(kinds, dict) else kinds)
                   is float else df[k].to_numpy().astype(str) for k in df.columns}
    except pd.errors.EmptyDataError:
        return


def read_table(path, columns=None, chunk_rows: int = 1_000_000) -> dict[str, np.ndarray]:
    """Read a per-step CSV into numpy columns: float where every value parses as a number
    ('nan' is one), strings otherwise (empty cells stay empty strings); only ``columns`` if
    given. Parsed ``chunk_rows`` rows at a time, so that a cluster table of 10^7 rows is
    never held whole as text (a Python string per cell)."""
    import pandas as pd

    def read(usecols, chunksize=None):
        return pd.read_csv(path, dtype=str, keep_default_na=False, na_values=NOT_A_NUMBER,
                           usecols=usecols, chunksize=chunksize)

    def floats_of(cells):
        """The cells as floats, or None where one is not a number (a 'nan' is NaN already)."""
        v = pd.to_numeric(cells, errors="coerce")
        return v.to_numpy(dtype=float) if (v.notna() | cells.isna()).all() else None

    try:
        with read(columns, chunksize=100) as first:
            head = first.get_chunk()
    except (pd.errors.EmptyDataError, StopIteration):
        return {}
    if len(head):
        # the columns of numbers in the first rows parsed as floats by pandas' C reader (8x
        # faster than text converted after); a later cell that is not a number in one of
        # them leaves the table to the general reader below
        kinds = {k: str if floats_of(head[k]) is None else float for k in head.columns}
        parts: dict[str, list] = {k: [] for k in head.columns}
        try:
            for chunk in table_chunks(path, columns, chunk_rows, kinds):
                for k, v in chunk.items():
                    parts[k].append(v)
            return {k: np.concatenate(v) for k, v in parts.items()}
        except ValueError:
            pass
    order: list[str] = []
    floats: dict[str, list] = {}
    strings: dict[str, list] = {}  # text from its first chunk on: kept as read
    late: list[str] = []  # numbers first, text in a later chunk: read again whole
    try:
        for df in read(columns, chunk_rows):
            if df.empty:
                continue
            order = order or list(df.columns)
            for k in df.columns:
                if k in late:
                    continue
                if k in strings:
                    strings[k].append(df[k].to_numpy().astype(str))
                    continue
                v = floats_of(df[k])
                if v is not None:
                    floats.setdefault(k, []).append(v)
                elif k in floats:
                    late.append(k)
                    del floats[k]
                else:
                    strings[k] = [df[k].to_numpy().astype(str)]
    except pd.errors.EmptyDataError:
        return {}
    if not order:
        return {}
    again = read(late) if late else {}
    return {k: again[k].to_numpy().astype(str) if k in late
            else np.concatenate(strings[k] if k in strings else floats[k]) for k in order}


def save_checkpoint(path, arrays: dict, cursor: dict) -> None:
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    payload = dict(arrays)
    payload["cursor_json"] = np.frombuffer(json.dumps(cursor).encode(), dtype=np.uint8)
    with open(tmp, "wb") as fh:
        np.savez(fh, **payload)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def load_checkpoint(path) -> tuple[dict, dict]:
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: np.array(z[k]) for k in z.files}
        cursor = json.loads(arrays.pop("cursor_json").tobytes().decode())
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError,
            EOFError) as exc:
        raise CheckpointError(
            f"checkpoint {path} is unreadable ({type(exc).__name__}: {exc}). Delete it to "
            "redo this seed from the start (its table is then rebuilt); nothing else in the "
            "run directory is affected.") from None
    return arrays, cursor


def join_tables(paths, out: Path) -> Path:
    """The tables ``paths`` (one header) as one file ``out``, written atomically. Streamed:
    a large packing's clusters.csv is larger than memory."""
    with atomic_open(out) as dst:
        for k, p in enumerate(paths):
            with open(p) as src:
                header = src.readline()
                if k == 0:
                    dst.write(header)
                shutil.copyfileobj(src, dst, 1 << 24)
    return Path(out)

