"""Where one packing's run stands: the `Cursor` saved with the state in its checkpoint, so that
a resumed run makes the same steps, and the migrations of cursors written by older versions."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

# 1: granslip 0.1 (no jammed flag, leg history or snapshot pressure); 2: 0.2 (no avalanche
# table); 3: 0.3 (no core table); 4. Cursors before 3 carry no version; they are told apart
# by their keys.
SCHEMA = 4


@dataclass
class Cursor:
    """The run's position (cycle, leg direction, step), the tables' row counts at the last
    checkpoint, the leg's reference points (the gap at the start, the turnaround pressure,
    the last pressure, whether the compression has jammed), the force evaluations so far,
    the step policy's `LegHistory` (as JSON) and the pressure of the last snapshot."""

    cycle: int = 0
    direction: str = "compress"
    step: int = 0
    rows: int = 0
    cluster_rows: int = 0
    avalanche_rows: int = 0
    core_rows: int = 0
    h0: float = 0.0
    p_turn: float | None = None
    p_last: float = 0.0
    jammed: bool = False
    force_evaluations: int = 0
    history: dict | None = None
    p_snapshot: float | None = None

    def to_json(self) -> dict:
        return {"schema": SCHEMA, **asdict(self)}

    @classmethod
    def from_json(cls, data: dict, p_floor: float, p_max: float | None) -> Cursor:
        """A cursor from its JSON, migrated from older versions (``p_floor`` and ``p_max``,
        the config's, tell a 0.1 cursor whether its compression had jammed)."""
        data = dict(data)
        version = data.pop("schema", 2 if "history" in data else 1)
        if version > SCHEMA:
            raise ValueError(f"checkpoint cursor schema {version}: written by a newer "
                             f"granslip (this one reads up to {SCHEMA})")
        if version < 2:  # 0.1
            data["jammed"] = data["p_last"] >= p_floor * (p_max or 0)
            data["history"] = None
            data["p_snapshot"] = None
        if version < 3:  # 0.2
            data["avalanche_rows"] = 0
        if version < 4:  # the avalanches before it have no cores
            data["core_rows"] = 0
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"checkpoint cursor: unknown keys {sorted(unknown)}")
        return cls(**data)
