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
