"""What numba lacks for one parallel region around a whole timestep loop: atomic integers,
and a barrier that waits politely.

Each thread of the region grabs tasks (strips of the packing) from an atomic counter, so a
thread that another process delays just takes fewer of them, and meets the others at a
barrier between the phases of a timestep. The barrier spins only briefly, then yields its
core (``sched_yield``), so that a waiting thread never holds a core that its partner needs.
That is not enough on a machine where another process holds a core: the scheduler then
time-slices three threads on two cores, and whichever thread holds the last task of a
phase keeps the others waiting a slice (measured: two threads then take twice one thread's
time). `granslip.engine.simulation.Simulation` therefore chooses its thread count by the
speed it measures (results do not depend on it). The intrinsics are LLVM's atomic
instructions (sequentially consistent read-modify-write, acquire loads).
"""

from __future__ import annotations

import numba as nb
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

SPINS = 2000  # barrier polls (about a microsecond) before a waiting thread yields its core


@intrinsic
def atomic_add(typingctx, arr, idx, val):
    """``arr[idx] += val`` atomically on an int64 array; returns the old value."""
    if not (isinstance(arr, types.Array) and arr.dtype == types.int64):
        return None
    sig = types.int64(arr, idx, val)

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, signature.args[0], ary, [args[1]])
        value = context.cast(builder, args[2], signature.args[2], types.int64)
        return builder.atomic_rmw("add", ptr, value, "seq_cst")

    return sig, codegen


@intrinsic
def atomic_load(typingctx, arr, idx):
    """``arr[idx]`` with acquire ordering (int64 array)."""
    if not (isinstance(arr, types.Array) and arr.dtype == types.int64):
        return None
    sig = types.int64(arr, idx)

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, signature.args[0], ary, [args[1]])
        return builder.load_atomic(ptr, "acquire", 8)

    return sig, codegen


@intrinsic
def yield_cpu(typingctx):
    """``sched_yield()``: give the core to another runnable thread."""
    sig = types.int32()

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(32), [])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "sched_yield")
        return builder.call(fn, [])

    return sig, codegen


@nb.njit(cache=True, inline="always")
def grab(counters, slot):
    """The next task of a phase (its counter ``counters[slot]``)."""
    return atomic_add(counters, slot, 1)


@nb.njit(cache=True, inline="always")
def barrier(sync, nthreads, counters, reset):
    """Wait for all ``nthreads``; the last to arrive zeroes ``counters[reset]`` (the task
    counter of the next phase) before it lets the others go. ``sync`` is (count,
    generation), int64."""
    generation = atomic_load(sync, 1)
    if atomic_add(sync, 0, 1) == nthreads - 1:
        atomic_add(sync, 0, -nthreads)
        atomic_add(counters, reset, -atomic_load(counters, reset))
        atomic_add(sync, 1, 1)
    else:
        spins = 0
        while atomic_load(sync, 1) == generation:
            spins += 1
            if spins > SPINS:
                yield_cpu()
