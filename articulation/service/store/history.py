"""What the monitor reported over time: indicator samples and periodic health snapshots."""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from articulation.errors import DataError
from articulation.service.store.connection import Connections

__all__ = ["HistoryTable", "IndicatorSeries", "append_indicators"]


@dataclass(frozen=True, slots=True)
class IndicatorSeries:
    """Samples of one indicator: ``t_s`` (n,) s, ``values`` (n,) in ``unit`` (NaN where none),
    ``valid`` (n,) bool; ``truncated`` when the query limit cut the series."""

    name: str
    unit: str
    t_s: np.ndarray
    values: np.ndarray
    valid: np.ndarray
    truncated: bool = False


def append_indicators(con, vehicle_id: str, indicators: Iterable[Mapping]) -> None:
    """Insert indicator samples (``{"name", "unit", "t_s", "values", "valid"}``, SI units)
    inside the caller's transaction; a series is created on its first samples.

    One query finds the vehicle's series and one statement inserts every sample (indicator
    by indicator, so the samples of one instant keep the indicators' order): a batch carries
    some 60 indicators, and a statement each costs a round trip to a PostgreSQL server.

    Raises
    ------
    DataError
        ``t_s``, ``values`` and ``valid`` of one indicator differ in length.
    """
    prepared = []
    for ind in indicators:
        t = np.asarray(ind["t_s"], dtype=float).ravel()
        if t.size == 0:
            continue
        v = np.asarray(ind["values"], dtype=float).ravel()
        ok = np.asarray(ind.get("valid", np.ones(t.size, bool)), dtype=bool).ravel()
        if not (v.size == t.size == ok.size):
            raise DataError(
                f"indicator {ind['name']!r}: t_s, values and valid differ in "
                f"length ({t.size}, {v.size}, {ok.size})"
            )
        prepared.append((str(ind["name"]), str(ind["unit"]), t, v, ok))
    if not prepared:
        return
    series_sql = "SELECT name, series_id FROM indicator_series WHERE vehicle_id=?"
    ids = dict(con.execute(series_sql, (vehicle_id,)).fetchall())
    new = {name: unit for name, unit, *_ in prepared if name not in ids}
    if new:
        con.executemany(
            "INSERT INTO indicator_series (vehicle_id, name, unit) VALUES (?, ?, ?) "
            "ON CONFLICT DO NOTHING",
            [(vehicle_id, name, unit) for name, unit in new.items()],
        )
        ids = dict(con.execute(series_sql, (vehicle_id,)).fetchall())
    rows: list[tuple] = []
    for name, _, t, v, ok in prepared:
        # SQLite has no NaN: a missing value is stored as NULL (on PostgreSQL too).
        vals = (
            np.where(np.isfinite(v), v, None).tolist()  # type: ignore[call-overload]
            if not np.all(np.isfinite(v))
            else v.tolist()
        )
        rows.extend(
            zip([ids[name]] * t.size, t.tolist(), vals, ok.astype(int).tolist(), strict=True)
        )
    con.executemany(
        "INSERT INTO indicator_samples (series_id, t_s, value, valid) VALUES (?, ?, ?, ?)", rows
    )


class HistoryTable(Connections):
    """Reading ``indicator_series``, ``indicator_samples`` and ``health_snapshots`` (methods of
    :class:`~articulation.service.store.Store`; :meth:`~.commits.CommitTable.commit_batch`
    writes them)."""

    def indicator_names(self, vehicle_id: str) -> list[tuple[str, str, int]]:
        """(name, unit, number of stored samples) of every indicator of a vehicle."""
        rows = self._r().execute(
            "SELECT s.name, s.unit, (SELECT COUNT(*) FROM indicator_samples i WHERE "
            "i.series_id=s.series_id) FROM indicator_series s WHERE vehicle_id=? ORDER BY name",
            (vehicle_id,),
        )
        return [tuple(r) for r in rows]

    def indicator_history(
        self, vehicle_id: str, name: str, t0_s: float, t1_s: float, limit: int
    ) -> IndicatorSeries | None:
        """Stored samples of one indicator with ``t0_s <= t < t1_s`` (s), oldest first."""
        con = self._r()
        row = con.execute(
            "SELECT series_id, unit FROM indicator_series WHERE vehicle_id=? AND name=?",
            (vehicle_id, name),
        ).fetchone()
        if row is None:
            return None
        sid, unit = row
        rows = con.execute(
            "SELECT t_s, value, valid FROM indicator_samples WHERE series_id=? "
            "AND t_s>=? AND t_s<? ORDER BY t_s, rowid LIMIT ?",
            (sid, float(t0_s), float(t1_s), int(limit) + 1),
        ).fetchall()
        truncated = len(rows) > limit
        rows = rows[:limit]
        t = np.array([r[0] for r in rows], dtype=float)
        v = np.array([np.nan if r[1] is None else r[1] for r in rows], dtype=float)
        ok = np.array([bool(r[2]) for r in rows], dtype=bool)
        return IndicatorSeries(name, unit, t, v, ok, truncated)

    def health_snapshots(
        self, vehicle_id: str, t0_s: float, t1_s: float, limit: int
    ) -> list[tuple[float, int, dict]]:
        """(t_s, batch_seq, health) snapshots with ``t0_s <= t_s < t1_s``, oldest first."""
        rows = self._r().execute(
            "SELECT t_s, batch_seq, health_json FROM health_snapshots WHERE vehicle_id=? AND "
            "t_s>=? AND t_s<? ORDER BY id LIMIT ?",
            (vehicle_id, float(t0_s), float(t1_s), int(limit)),
        )
        return [(t, s, json.loads(h)) for t, s, h in rows]
