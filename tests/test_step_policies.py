"""The step policies read the smooth response: with ``protocol.rate_window = "smooth"`` a
jump kept in the window (its change a rearrangement's, its strain a refinement's) neither
sets the next step's rate nor its factor-2 bound, and the window's jump marks travel in the
checkpoint."""

import pytest
from conftest import tiny

from granslip.protocol.step_policies import WINDOW, LegHistory, step_policy

ETA = 0.001
RATE = 2.0  # the smooth relative overlap change per unit strain


def _leg_with_a_jump_pair(policy):
    """Steps of the smooth response, then two jumps: each redone twice (a quarter of the
    planned strain) and still beyond the band."""
    h = LegHistory(2.0, RATE)
    p = 2.0
    for _ in range(6):
        strain = policy.next_strain(h)
        p *= 1 - ETA
        h.record(strain, RATE * strain, p)
    smooth_next = policy.next_strain(h)
    for _ in range(2):
        strain = 0.25 * policy.next_strain(h)
        p *= 1 - 3 * ETA
        h.record(strain, 1.6 * ETA, p, jump=True)
    return h, smooth_next


@pytest.mark.parametrize("mode", ["overlap", "pressure"])
def test_jumps_in_the_window_do_not_shrink_the_next_step(mode):
    def policy(window):
        return step_policy(tiny(protocol={"decompress_step": mode, "step_fraction": ETA,
                                          "rate_window": window}).protocol, 1.5)

    smooth = policy("smooth")
    h, before = _leg_with_a_jump_pair(smooth)
    assert sum(h.jumps) == 2 and len(h.jumps) == WINDOW
    if mode == "overlap":  # the same step as before the jumps: the smooth rate, its bound
        assert smooth.next_strain(h) == pytest.approx(before, rel=1e-12)
    else:
        assert smooth.next_strain(h) > 0.9 * before
    every = policy("all")
    h, before = _leg_with_a_jump_pair(every)
    assert every.next_strain(h) < 0.5 * before  # the jumps' rates set the median


def test_jump_marks_travel_in_the_checkpoint_and_a_0_2_history_has_none():
    h = LegHistory(2.0, RATE)
    for k in range(5):
        h.record(1e-4, 1e-3, 2.0 - 0.01 * k, jump=k == 3)
    back = LegHistory.from_json(h.to_json())
    assert back.jumps == h.jumps == [0, 1, 0]
    assert back.last_strain(smooth=True) == h.strain_steps[-1]
    old = {"p_turn": 2.0, "affine_overlap_rate": RATE, "strain_steps": [1e-4] * 5,
           "overlap_change": [1e-3] * 5, "pressure": [2.0 - 0.01 * k for k in range(5)]}
    assert LegHistory.from_json(old).jumps == [0] * WINDOW
