"""The paired comparison of two points run on the same packings (legs matched by packing and
cycle), against hand-computed means and the exact sign test."""

import pytest

from granslip.analysis.quasistatic import paired_difference


def _legs(values):
    return [{"seed": s, "cycle": c, "v": v}
            for (s, c), v in zip([(s, c) for s in (1, 2) for c in (1, 2, 3, 4)], values)]


def test_pairs_are_matched_by_packing_and_cycle():
    a = _legs([10.0 + k for k in range(8)])
    b = [{**leg, "v": leg["v"] - 1.0} for leg in a] + [{"seed": 9, "cycle": 1, "v": 0.0}]
    p = paired_difference(a, b[::-1], lambda leg: leg["v"], relative=False)
    assert p["pairs"] == 8 and p["lower"] == 8 and p["higher"] == 0
    assert p["change"] == -1.0 and p["change_ci95"] == [-1.0, -1.0] and p["differ"]
    assert p["sign_test_p"] == pytest.approx(2 / 2**8)  # 8 of 8 lower


def test_relative_changes_and_the_sign_test_with_ties():
    a = _legs([10.0] * 8)
    b = _legs([11.0, 10.0, 11.0, 10.0, 11.0, 10.0, 11.0, 9.0])
    p = paired_difference(a, b, lambda leg: leg["v"])
    assert p["change"] == pytest.approx((4 * 0.1 - 0.1) / 8)
    assert (p["higher"], p["lower"]) == (4, 1)
    # the three ties are left out: 1 of 5 the other way, p = 2 (1 + 5) / 2^5
    assert p["sign_test_p"] == pytest.approx(2 * 6 / 32)
    assert paired_difference(a[:1], b[:1], lambda leg: leg["v"]) is None  # one pair
