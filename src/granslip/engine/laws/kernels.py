"""The types of the laws' kernel constants, found by name from any process.

The compiled kernels are cached on disk with the types they were compiled for, and a process
reads every cached entry's type back (pickled by module and name). A law's type lives here,
created on demand from its name, so a process that lacks the law (a script's own law, a
test's toy) still reads the entries other processes added, and simply never calls them. The
name carries a digest of the law's source file (`kernel_constants_type`), so an edited law
compiles anew instead of reusing stale machine code."""

from __future__ import annotations

import collections

FIELDS = ("kn", "kt", "gamman", "gammat", "xmu", "limit_damping")
_TYPES: dict[str, type] = {}


def get(name: str) -> type:
    """The named tuple type ``name`` of the kernel constants (created on first use)."""
    t = _TYPES.get(name)
    if t is None:
        t = _TYPES[name] = collections.namedtuple(name, FIELDS, module=__name__)
    return t


def __getattr__(name: str) -> type:  # unpickling: a law this process has not imported
    if name.startswith("__"):
        raise AttributeError(name)
    return get(name)
