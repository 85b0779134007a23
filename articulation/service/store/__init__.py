"""The service's store: the embedded SQLite file (stdlib ``sqlite3``, WAL mode) by default, or
a shared PostgreSQL database (psycopg 3) for ``articulation serve --store postgresql://...``.

What it holds (architecture sketch, "Persistence and scale"): the registered vehicles with
their latest monitor checkpoint, health and fused angle; every accepted batch (sequence number,
interval, sample counts); the gaps in sequence numbers; the alarm journal (append-only, enforced
by triggers); periodic health snapshots; the indicator history; the API tokens (hashed); the
maintainers' resyncs of a numbering; the recorded depot checks.

Crash safety rests on one rule: **everything a batch produced is committed in one transaction
together with the checkpoint of the monitor that produced it** (:meth:`Store.commit_batch`).
After a crash the store therefore holds either all of a batch or none of it, and the checkpoint
always matches the accepted sequence numbers, so a client that resends from its last
acknowledged batch reproduces an uninterrupted run exactly.

Both backends keep that rule and give the table modules one interface (:mod:`.connection`):
the service uses :class:`Store` whatever the backend. Concurrency: SQLite has one writer
connection behind a lock (it has one writer anyway) and one reader connection per thread; WAL
lets readers run while a batch commits. PostgreSQL has one connection per thread for reads and
transactions alike, READ COMMITTED with a row lock on the vehicle (``SELECT ... FOR UPDATE``)
in each transaction that reads a vehicle's state before it writes, so that writers of one
vehicle take turns, across processes too. One service process per store
(:func:`lock_store`): the data directory's file lock for SQLite, an advisory lock on the
server for PostgreSQL. No FastAPI import here; psycopg is imported only for a PostgreSQL URL.

Where each concept lives (:class:`Store` combines the table modules' classes):

================ ==========================================================================
module           holds
================ ==========================================================================
``schema``       the tables (written once, in SQLite's dialect; their PostgreSQL form
                 derived), :data:`SCHEMA_VERSION`, the migrations from earlier versions,
                 stored JSON
``files``        the data directory and files created private, :class:`DataDirLock`
``url``          store URLs: which backend a target names, a URL without its password
``sqlite``       the SQLite backend: opening, migrating and checking the file; the writer,
                 the readers, transactions
``postgres``     the PostgreSQL backend: connections, transactions, schema creation and
                 migrations under an advisory lock, the one-process lock
``connection``   :class:`~.connection.Connections`: the backend a target names, what the
                 table modules use of it
``vehicles``     :class:`VehicleRecord`: registration, counters, latest checkpoint,
                 health and angle, fleet totals
``batches``      :class:`BatchRecord`, :class:`GapRecord`: accepted batches and gaps
``commits``      :class:`BatchCommit`: the crash-safe writes of a batch and of a command
``journal``      the append-only alarm journal
``history``      :class:`IndicatorSeries`: indicator samples, health snapshots
``tokens``       :class:`TokenRecord`: the API tokens' hashes, roles and vehicles
``resyncs``      :class:`ResyncRecord`: the move of a numbering, its rule and its record
``depot_checks`` :class:`DepotCheckRecord`: a depot check's analysis and verdict, committed
                 with its journal entries and the monitor's checkpoint; the blocks' references
``fleet_view``   :class:`FleetRow`, :class:`BatchUsage`: the alarm summary and the usage per
                 day, written with each commit, and the fleet page's one read of them
``notifications`` the alarm-notification outbox, written with the journal entries it
                 announces, and its delivery journal
``database``     :class:`Store`, :func:`lock_store`
================ ==========================================================================

Imports run one way (``a <- b``: b imports a): files, schema, url <- sqlite, postgres <-
connection <- every table module; journal, history, fleet_view, notifications <- commits;
journal, fleet_view, notifications <- depot_checks; batches <- resyncs; the table modules,
files, url, postgres <- database <- this package.
"""

from articulation.service.store.batches import BatchRecord, GapRecord
from articulation.service.store.commits import BatchCommit
from articulation.service.store.database import Store, StoreLock, lock_store
from articulation.service.store.depot_checks import DepotCheckRecord
from articulation.service.store.files import DataDirLock
from articulation.service.store.fleet_view import BatchUsage, FleetRow
from articulation.service.store.history import IndicatorSeries
from articulation.service.store.resyncs import ResyncRecord
from articulation.service.store.schema import SCHEMA_VERSION
from articulation.service.store.tokens import TokenRecord
from articulation.service.store.vehicles import VehicleRecord

__all__ = [
    "SCHEMA_VERSION",
    "BatchCommit",
    "BatchUsage",
    "BatchRecord",
    "DataDirLock",
    "FleetRow",
    "DepotCheckRecord",
    "GapRecord",
    "IndicatorSeries",
    "ResyncRecord",
    "Store",
    "StoreLock",
    "TokenRecord",
    "VehicleRecord",
    "lock_store",
]
