"""Threads: the thread chooser runs at one-thread speed on a busy machine and notices when the
other core comes back (simulated timings: the choice, not the clock, is under test); the
simulation's thread count follows numba's."""

import threading

import numba
import pytest
from conftest import two_disks

from granslip.engine import ContactLaw, simulation
from granslip.engine.simulation import ThreadChooser


def drive(chooser, seconds_of, runs):
    used = []
    for k in range(runs):
        n = chooser.choose()
        chooser.record(n, seconds_of(n, k))
        used.append(n)
    return used


def test_a_busy_machine_costs_few_probes():
    # another process holds a core: two threads take 30x one thread's time per run
    used = drive(ThreadChooser(2), lambda n, k: 30.0 if n == 2 else 1.0, 5000)
    slow = used.count(2)
    assert slow <= 12  # the first try, then probes that back off (20, 40, ... 1280 runs)
    cost = sum(30.0 if n == 2 else 1.0 for n in used) / len(used)
    assert cost < 1.1  # within 10 % of one-thread speed


def test_a_freed_core_is_taken_again():
    # busy for 3000 runs, then two threads are twice as fast
    def seconds(n, k):
        return (30.0 if n == 2 else 1.0) if k < 3000 else (0.5 if n == 2 else 1.0)

    used = drive(ThreadChooser(2), seconds, 6000)
    switched = next(k for k in range(3000, 6000) if used[k] == 2 and all(
        u == 2 for u in used[k:k + 100]))
    assert switched - 3000 <= 1280 + 1
    assert used[-500:].count(2) >= 490


def test_the_thread_count_follows_a_change_made_outside():
    """`Simulation.use_threads` reads numba's count of the calling thread without numba's
    lock; a count set behind its back (here, numba's own call) is still seen and set back,
    so the timestep loop never gets more threads than numba runs."""
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs two numba threads")
    law = ContactLaw("hooke", kn=1.0e3, kt=300.0)
    sim = simulation.Simulation(two_disks(), law, 1e-3, skin=0.2, threads=2,
                                adaptive_threads=False)
    assert sim.use_threads() == 2 and numba.get_num_threads() == 2
    numba.set_num_threads(1)
    assert simulation._numba_threads() == 1
    assert sim.use_threads() == 2 and numba.get_num_threads() == 2
    seen = []  # another thread has its own count, read the same way
    worker = threading.Thread(target=lambda: (numba.set_num_threads(1), seen.append(
        (simulation._numba_threads(), numba.get_num_threads()))))
    worker.start()
    worker.join()
    assert seen == [(1, 1)] and simulation._numba_threads() == 2
