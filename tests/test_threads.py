"""The thread chooser: on a busy machine it runs at one-thread speed, and it notices when
the other core comes back (simulated timings: the choice, not the clock, is under test)."""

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
