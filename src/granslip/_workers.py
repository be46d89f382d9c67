"""Tasks in fresh interpreter processes, at most a few at a time.

The seeds of a run and the points of a local sweep run side by side in processes of their
own. They are started as ``python -m granslip._workers TASK``, not by ``multiprocessing``:
its ``spawn`` start method re-imports the caller's main script in every worker, so a plain
script calling `granslip.run` without an ``if __name__ == "__main__":`` guard would run
itself again in each (and ``fork`` would copy numba's thread pool). A task is a function
named by module and name, with picklable arguments; its result (or its error, with the
traceback) comes back through a file.
"""

from __future__ import annotations

import importlib
import os
import pickle
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path

PARENT_CHECK_S = 1.0  # how often a worker looks for its parent


class TaskError(RuntimeError):
    pass


# errors a worker reports as their one-line message (the CLI's in-process ones), not with
# the worker's traceback: the input's or the protocol's, whose messages name the fix
USER_ERRORS = (ValueError, FileNotFoundError, FileExistsError, RuntimeError, MemoryError)


def run_tasks(function: str, tasks: list[tuple], workers: int) -> list:
    """``module:name(*task)`` for every task, in at most ``workers`` processes at once;
    the results in task order. The first failed task's error is raised once all have ended
    (each task is independent, so the others finish and keep their output)."""
    results: list = [None] * len(tasks)
    errors: dict[int, str] = {}
    with tempfile.TemporaryDirectory(prefix="granslip-tasks-") as tmp:
        pending = list(range(len(tasks)))
        running: dict[int, subprocess.Popen] = {}
        try:
            while pending or running:
                while pending and len(running) < max(workers, 1):
                    k = pending.pop(0)
                    job = Path(tmp) / f"task{k}"
                    job.with_suffix(".in").write_bytes(pickle.dumps((function, tasks[k])))
                    running[k] = subprocess.Popen(
                        [sys.executable, "-m", "granslip._workers", str(job)])
                for k, proc in list(running.items()):
                    if proc.poll() is None:
                        continue
                    del running[k]
                    out = Path(tmp) / f"task{k}.out"
                    if out.exists():
                        ok, value = pickle.loads(out.read_bytes())
                        if ok:
                            results[k] = value
                        else:
                            errors[k] = value
                    else:
                        errors[k] = f"the worker process ended with code {proc.returncode}"
                time.sleep(0.05)
        finally:  # an interrupt (Ctrl-C) stops the workers; their checkpoints stay
            for proc in running.values():
                proc.terminate()
            for proc in running.values():
                proc.wait()
    if errors:
        k = min(errors)
        first = errors[k]
        raise TaskError(first if "\n" not in first  # a user error: its own line
                        else f"task {k} ({function}{tasks[k]!r:.200}) failed:\n{first}")
    return results


def _end_with(parent: int) -> None:
    """End this worker once its parent is gone. A parent killed outright (SIGTERM, SIGKILL,
    a batch system's time limit) stops no worker, and its run's lock dies with it: a worker
    left running would write into a run that a resume then writes too. Its checkpoint and
    tables are as safe as at a crash (atomic replaces, whole blocks of rows)."""
    while os.getppid() == parent:
        time.sleep(PARENT_CHECK_S)
    os._exit(1)


def _main(job: str) -> None:
    threading.Thread(target=_end_with, args=(os.getppid(),), daemon=True).start()
    job = Path(job)
    function, args = pickle.loads(job.with_suffix(".in").read_bytes())
    module, name = function.split(":")
    try:
        value = (True, getattr(importlib.import_module(module), name)(*args))
    except USER_ERRORS as exc:  # the config's or the protocol's: its message says it all
        value = (False, f"{type(exc).__name__}: {exc}")
    except BaseException as exc:  # noqa: BLE001 - reported to the parent with its traceback
        value = (False, f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=8)}")
    tmp = job.with_suffix(".tmp")
    tmp.write_bytes(pickle.dumps(value))
    os.replace(tmp, job.with_suffix(".out"))


if __name__ == "__main__":
    _main(sys.argv[1])
