"""A stream set on disk: a directory of Parquet files and ``meta.json`` (layout:
``docs/sensor-layer.md`` section 8), written by :func:`save_parquet` and read back by
:func:`load_parquet`. pyarrow is imported by the two functions only."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from articulation.errors import DataError
from articulation.layout import default_layout
from articulation.simulator.faults import parse_fault
from articulation.simulator.streams.channel import ChannelStream
from articulation.simulator.streams.geometry import _geometry_from_dict
from articulation.simulator.streams.stream_set import StreamSet
from articulation.simulator.streams.truth import Truth

#: Version of the Parquet layout written by :func:`save_parquet`.
FORMAT_VERSION = 1

_NS_PER_S = 1_000_000_000


def _rate_file(rate_hz: float) -> str:
    return f"streams_{rate_hz:g}hz.parquet"


def save_parquet(streams: StreamSet, path: str | Path) -> Path:
    """Write streams and truth to a directory of Parquet files (layout: ``docs/sensor-layer.md``
    section 8).

    * ``streams_<rate>hz.parquet``: one per sample rate; column ``t_ns`` (int64, the grid time
      in integer nanoseconds on the vehicle clock), one float64 column per channel id, and a
      bool column ``<channel id>:valid`` for each channel that lost samples;
    * ``events.parquet``: columns ``channel`` (string), ``t_s`` (float64), ``valid`` (bool);
    * ``truth.parquet``: ``t_s`` and every :attr:`Truth.series`;
    * ``truth_band.parquet``: ``t_s`` (window centres) and every :attr:`Truth.band`;
    * ``meta.json``: :attr:`StreamSet.meta` plus ``t_end_s`` and the channel rates.

    Parameters
    ----------
    streams : StreamSet
    path : str or Path
        Directory; created if missing (existing files of these names are replaced).

    Returns
    -------
    Path
        The directory.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = Path(path)
    out.mkdir(parents=True, exist_ok=True)
    by_rate: dict[float, list[ChannelStream]] = {}
    event_rows = []
    for s in streams.channels.values():
        if s.rate_hz is None:
            event_rows.append(s)
        else:
            by_rate.setdefault(s.rate_hz, []).append(s)
    rates: dict[str, float | None] = {}
    for rate, group in by_rate.items():
        n = group[0].values.shape[0]
        k0 = group[0].k0
        if any(s.values.shape[0] != n or s.k0 != k0 for s in group):
            raise DataError(f"streams at {rate:g} Hz do not share one grid")
        cols = {"t_ns": pa.array(_grid_ns(k0, n, rate))}
        for s in group:
            cols[s.channel_id] = pa.array(s.values)
            if s.valid is not None:
                cols[s.channel_id + ":valid"] = pa.array(s.valid)
            rates[s.channel_id] = rate
        pq.write_table(pa.table(cols), out / _rate_file(rate))
    names = [s.channel_id for s in event_rows for _ in range(s.values.shape[0])]
    ev_t = np.concatenate([s.values for s in event_rows]) if event_rows else np.empty(0)
    ev_valid = (
        np.concatenate(
            [np.ones(s.values.shape[0], bool) if s.valid is None else s.valid for s in event_rows]
        )
        if event_rows
        else np.empty(0, bool)
    )
    pq.write_table(
        pa.table(
            {
                "channel": pa.array(names, type=pa.string()),
                "t_s": pa.array(ev_t, type=pa.float64()),
                "valid": pa.array(ev_valid, type=pa.bool_()),
            }
        ),
        out / "events.parquet",
    )
    for s in event_rows:
        rates[s.channel_id] = None
    truth = streams.truth
    pq.write_table(pa.table({"t_s": truth.t_s, **truth.series}), out / "truth.parquet")
    pq.write_table(pa.table({"t_s": truth.band_t_s, **truth.band}), out / "truth_band.parquet")
    meta = dict(streams.meta) | {
        "t_end_s": streams.t_end_s,
        "channel_rates_hz": rates,
        "channel_order": list(streams.channels),
    }
    (out / "meta.json").write_text(
        json.dumps(meta, indent=1, default=_json_default, allow_nan=True)
    )
    return out


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def _grid_ns(k0: int, n: int, rate_hz: float) -> np.ndarray:
    """Grid times k / rate in integer nanoseconds (exact when 1e9 / rate is an integer)."""
    k = np.arange(k0, k0 + n, dtype=np.int64)
    period_ns = _NS_PER_S / rate_hz
    if period_ns == int(period_ns):
        return k * int(period_ns)
    return np.rint(k * period_ns).astype(np.int64)


def load_parquet(path: str | Path) -> StreamSet:
    """Read a directory written by :func:`save_parquet` back into a :class:`StreamSet`.

    Raises
    ------
    DataError
        If a file is missing, the format version is unknown, or a stream is not on its grid.
    """
    import pyarrow.parquet as pq

    src = Path(path)
    try:
        meta = json.loads((src / "meta.json").read_text())
    except (OSError, ValueError) as exc:
        raise DataError(f"{src}: cannot read meta.json ({exc})") from None
    if meta.get("format_version") != FORMAT_VERSION:
        raise DataError(
            f"{src}: format version {meta.get('format_version')} is not {FORMAT_VERSION}"
        )
    layout = default_layout(_geometry_from_dict(meta["geometry"]))
    rates = meta["channel_rates_hz"]
    streams: dict[str, ChannelStream] = {}
    try:
        for rate in sorted({r for r in rates.values() if r is not None}):
            table = pq.read_table(src / _rate_file(rate))
            t_ns = table.column("t_ns").to_numpy()
            k = np.rint(t_ns * (rate / _NS_PER_S)).astype(np.int64)
            if k.size and np.any(k != np.arange(k[0], k[0] + k.size)):
                raise DataError(f"{src}: streams at {rate:g} Hz are not on their grid")
            k0 = int(k[0]) if k.size else 0
            for cid, r in rates.items():
                if r != rate:
                    continue
                values = table.column(cid).to_numpy()
                vname = cid + ":valid"
                valid = (
                    table.column(vname).to_numpy(zero_copy_only=False)
                    if vname in table.column_names
                    else None
                )
                streams[cid] = ChannelStream(cid, float(rate), k0, values, valid)
        ev = pq.read_table(src / "events.parquet")
        names = np.asarray(ev.column("channel").to_pylist(), dtype=object)
        ev_t = ev.column("t_s").to_numpy()
        ev_valid = ev.column("valid").to_numpy(zero_copy_only=False)
        for cid, r in rates.items():
            if r is None:
                mine = names == cid
                valid = ev_valid[mine]
                streams[cid] = ChannelStream(
                    cid, None, -1, ev_t[mine].copy(), None if valid.all() else valid.copy()
                )
        truth_t = pq.read_table(src / "truth.parquet")
        band_t = pq.read_table(src / "truth_band.parquet")
    except (OSError, KeyError) as exc:
        raise DataError(f"{src}: incomplete stream set ({exc})") from None
    series = {c: truth_t.column(c).to_numpy() for c in truth_t.column_names if c != "t_s"}
    band = {c: band_t.column(c).to_numpy() for c in band_t.column_names if c != "t_s"}
    truth = Truth(truth_t.column("t_s").to_numpy(), series, band_t.column("t_s").to_numpy(), band)
    faults = tuple(parse_fault(text) for text in meta.get("faults", []))
    order = meta.get("channel_order", list(streams))
    channels = {cid: streams[cid] for cid in order}
    t_end = float(meta.pop("t_end_s"))
    for key in ("channel_rates_hz", "channel_order"):
        meta.pop(key, None)
    return StreamSet(channels, truth, faults, t_end, layout, meta)
