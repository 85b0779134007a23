"""The registered vehicles: counters, the latest monitor checkpoint, health and fused angle,
and the fleet-wide totals."""

from __future__ import annotations

import json
import time
from collections.abc import Mapping
from dataclasses import dataclass

from articulation.errors import DataError
from articulation.service.store.connection import Connections
from articulation.service.store.schema import stored_json

__all__ = ["VehicleRecord", "VehicleTable"]


@dataclass(frozen=True, slots=True)
class VehicleRecord:
    """One registered vehicle as stored (times in s on the vehicle clock)."""

    vehicle_id: str
    created_unix_s: float
    last_seq: int | None
    first_t_start_s: float | None
    last_t_end_s: float | None
    n_batches: int
    n_samples: int
    n_samples_processed: int
    n_gaps: int
    n_missing_batches: int
    journal_len: int
    last_snapshot_t_s: float | None


_VEHICLE_COLS = (
    "vehicle_id, created_unix_s, last_seq, first_t_start_s, last_t_end_s, n_batches, "
    "n_samples, n_samples_processed, n_gaps, n_missing_batches, journal_len, "
    "last_snapshot_t_s"
)


class VehicleTable(Connections):
    """The ``vehicles`` table (methods of :class:`~articulation.service.store.Store`)."""

    def add_vehicle(
        self, vehicle_id: str, checkpoint: bytes, health: Mapping, angle: Mapping
    ) -> bool:
        """Register a vehicle with its initial monitor checkpoint; False if it already exists."""
        with self._transaction() as con:
            cur = con.execute(
                "INSERT INTO vehicles (vehicle_id, created_unix_s, checkpoint, "
                "health_json, angle_json, alarms_json) VALUES (?, ?, ?, ?, ?, '[]') "
                "ON CONFLICT DO NOTHING",
                (vehicle_id, time.time(), checkpoint, stored_json(health), stored_json(angle)),
            )
            return cur.rowcount == 1

    def vehicle(self, vehicle_id: str) -> VehicleRecord | None:
        """The stored record of a vehicle, or None."""
        row = (
            self._r()
            .execute(f"SELECT {_VEHICLE_COLS} FROM vehicles WHERE vehicle_id=?", (vehicle_id,))
            .fetchone()
        )
        return VehicleRecord(*row) if row else None

    def vehicles(self) -> list[VehicleRecord]:
        """Every registered vehicle, sorted by id."""
        rows = self._r().execute(f"SELECT {_VEHICLE_COLS} FROM vehicles ORDER BY vehicle_id")
        return [VehicleRecord(*r) for r in rows]

    def checkpoint(self, vehicle_id: str) -> bytes:
        """The latest committed monitor checkpoint of a vehicle."""
        row = (
            self._r()
            .execute("SELECT checkpoint FROM vehicles WHERE vehicle_id=?", (vehicle_id,))
            .fetchone()
        )
        if row is None:
            raise DataError(f"no vehicle {vehicle_id!r} in the store")
        return bytes(row[0])

    def latest_health(self, vehicle_id: str) -> dict | None:
        """The health committed with the latest batch or command."""
        row = (
            self._r()
            .execute("SELECT health_json FROM vehicles WHERE vehicle_id=?", (vehicle_id,))
            .fetchone()
        )
        return json.loads(row[0]) if row else None

    def latest_angle(self, vehicle_id: str) -> dict | None:
        """The fused articulation angle committed with the latest batch."""
        row = (
            self._r()
            .execute("SELECT angle_json FROM vehicles WHERE vehicle_id=?", (vehicle_id,))
            .fetchone()
        )
        return json.loads(row[0]) if row else None

    def latest_health_all(self) -> dict[str, dict]:
        """Latest health of every vehicle, by id."""
        rows = self._r().execute("SELECT vehicle_id, health_json FROM vehicles")
        return {vid: json.loads(h) for vid, h in rows}

    def totals(self) -> dict[str, int]:
        """Fleet-wide counters: vehicles, batches, samples accepted and processed, journal."""
        row = (
            self._r()
            .execute(
                "SELECT COUNT(*), COALESCE(SUM(n_batches), 0), COALESCE(SUM(n_samples), 0), "
                "COALESCE(SUM(n_samples_processed), 0), COALESCE(SUM(n_gaps), 0), "
                "COALESCE(SUM(journal_len), 0) FROM vehicles"
            )
            .fetchone()
        )
        keys = (
            "vehicles",
            "batches",
            "samples_accepted",
            "samples_processed",
            "gaps",
            "journal_entries",
        )
        return dict(zip(keys, (int(x) for x in row), strict=True))
