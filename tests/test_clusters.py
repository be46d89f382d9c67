"""Slip clusters on the contact network."""

import numpy as np

from granslip.engine import Box, State
from granslip.engine.measure import slip_clusters
from granslip.engine.state import SLIPPED, PairList


def chain_state(slipped_pairs, n=8, wall=None):
    x = np.column_stack([np.arange(n, dtype=float), np.zeros(n)])
    st = State(x, 0.5, Box([-1, -1], [n + 1, 1], (False, False)), wall=wall)
    i = np.arange(n - 1, dtype=np.int32)
    flags = np.zeros(n - 1, np.uint8)
    for a in slipped_pairs:
        flags[a] = SLIPPED | 1
    st.pairs = PairList(i, i + 1, np.zeros((n - 1, 2)), np.zeros((n - 1, 2)), flags,
                                 np.zeros(n - 1, np.int32), np.arange(n + 1))
    return st


def test_contacts_sharing_a_particle_form_one_cluster():
    cl = slip_clusters(chain_state([0, 1, 2, 5]))
    assert sorted(cl.size.tolist()) == [1, 3]
    big = int(np.argmax(cl.size))
    assert cl.particles[big] == 4
    # contact points at x = 0.5, 1.5, 2.5: radius of gyration sqrt(2/3)
    assert np.isclose(cl.rg[big], np.sqrt(2 / 3))
    assert np.isclose(cl.centre[big, 0], 1.5)


def test_walls_do_not_join_clusters():
    wall = np.full(8, -1)
    wall[3] = 0
    cl = slip_clusters(chain_state([2, 3], wall=wall))
    assert sorted(cl.size.tolist()) == [1, 1]


def test_no_slips_no_clusters():
    assert len(slip_clusters(chain_state([]))) == 0


def test_cluster_statistics_by_hand_and_in_any_chunks():
    """Five clusters: their count, mean and largest size, the size-weighted extent of those
    of two or more contacts, and d_s from the two of three or more with an extent; the same
    whether the table comes whole or in chunks."""
    import json

    import pytest

    from granslip.analysis.scaling import ClusterTally

    table = {"size": np.array([1.0, 2, 1, 3, 5]), "rg": np.array([0.0, 1, 0, 2, 4]),
             "pressure": np.array([0.5, 0.4, 0.3, 0.2, 0.1])}
    whole = ClusterTally().add(table).stats(p0=1.0, bins=1)
    assert (whole["clusters"], whole["mean_size"], whole["largest"]) == (5, 2.4, 5)
    assert whole["xi"] == [pytest.approx((2 * 1 + 3 * 2 + 5 * 4) / (2 + 3 + 5))]
    assert whole["d_s"]["slope"] == pytest.approx(np.log(5 / 3) / np.log(2))
    hist = whole["size_hist"]
    assert sum(hist["counts"]) == 5 and hist["counts"][0] == 2 and hist["edges"][:2] == [1, 2]
    tally = ClusterTally()
    for rows in (slice(0, 2), slice(2, 2), slice(2, 5)):
        tally.add({k: v[rows] for k, v in table.items()})
    same = json.dumps(tally.stats(p0=1.0, bins=1), sort_keys=True)
    assert same == json.dumps(whole, sort_keys=True)  # (NaN, the slope of one point, too)
