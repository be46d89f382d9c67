"""The checkpoint's cursor: typed, versioned, and older versions' cursors migrated."""

import pytest

from granslip.protocol.cursor import SCHEMA, Cursor

V01 = {"cycle": 1, "direction": "decompress", "step": 7, "rows": 40, "cluster_rows": 300,
       "h0": 30.5, "p_turn": 2.0, "p_last": 1.5, "force_evaluations": 1234}
V02 = {**V01, "jammed": False, "history": {"p_turn": 2.0}, "p_snapshot": 1.7}


def test_round_trip():
    cur = Cursor(**{**V02, "avalanche_rows": 3})
    data = cur.to_json()
    assert data["schema"] == SCHEMA
    assert Cursor.from_json(data, 0.01, 2.0) == cur


def test_a_0_1_cursor_is_migrated():
    cur = Cursor.from_json(V01, p_floor=0.01, p_max=2.0)
    # 0.1 had no jammed flag: a compression whose last pressure passed the floor had jammed
    assert cur.jammed is True and cur.history is None and cur.p_snapshot is None
    assert cur.avalanche_rows == 0 and cur.rows == 40 and cur.step == 7
    assert Cursor.from_json({**V01, "p_last": 0.001}, 0.01, 2.0).jammed is False


def test_a_0_2_cursor_is_migrated():
    cur = Cursor.from_json(V02, 0.01, 2.0)
    assert cur.avalanche_rows == 0 and cur.history == {"p_turn": 2.0} and cur.p_snapshot == 1.7


def test_a_newer_or_foreign_cursor_is_refused():
    with pytest.raises(ValueError, match="newer granslip"):
        Cursor.from_json({**V02, "schema": SCHEMA + 1}, 0.01, 2.0)
    with pytest.raises(ValueError, match="unknown keys.*'velocity'"):
        Cursor.from_json({**V02, "schema": SCHEMA, "avalanche_rows": 0, "velocity": 1}, 0.01,
                         2.0)


def test_a_0_3_cursor_counts_no_cores_yet():
    cur = Cursor.from_json({**V02, "schema": 3, "avalanche_rows": 5}, 0.01, 2.0)
    assert cur.core_rows == 0 and cur.avalanche_rows == 5
