"""The ingest path under attack and client mistakes (issue 12, the INGEST items), each against a
real uvicorn server on a free loopback port: an ``articulation serve`` subprocess where the
server's own memory is measured, the in-process server of ``running_server`` elsewhere.

- a 30 KB zstd Arrow body that unpacks to 120 M doubles is refused (413) before it is
  decompressed, and the server's peak memory barely moves;
- four concurrent 16 MiB JSON bodies of 8.4 M numbers raise the server's peak memory by less
  than a bound (measured before the fix: +661 MB for one, +1108 MB for four);
- one sequence-number bound for both codecs, a bounded forward jump, and a maintainer resync
  that lets a vehicle continue after a wrongly accepted far-future seq;
- a revoked token is cut off on an open WebSocket;
- garbage of every kind is a 4xx naming the problem (never a 500), over HTTP and over the
  WebSocket, which stays open and then takes a good batch;
- a WebSocket refused at the upgrade sees close code 1008 and the reason;
- a batch that finds no free decode slot gets 503 with ``Retry-After``.
"""

from __future__ import annotations

import functools
import io
import json
import random
import re
import threading

import httpx
import numpy as np
import pyarrow as pa
import pydantic
import pytest
import websockets.exceptions
import websockets.sync.client
from hypothesis import given, settings
from hypothesis import strategies as st

from articulation.batches import MAX_SEQ, Batch, Block, batch_from_arrow, batch_to_arrow, validate
from articulation.errors import DataError, ParameterError, SizeLimitError, StateError
from articulation.layout import default_layout
from articulation.service.auth import create_token
from articulation.service.codec import decode_json
from articulation.service.fleet import Fleet, resync_offline
from articulation.service.schemas import ARROW_MEDIA_TYPE, BatchIn
from articulation.service.store import Store
from articulation.signal.monitor import VehicleMonitor
from tests.service.conftest import fingerprint, make_settings, running_server, tokens_for
from tests.service.factories import make_batch

# adversarial bodies, sequence and resync attacks, servers in subprocesses: make test only
pytestmark = pytest.mark.slow

LAYOUT = default_layout()
JSON = {"content-type": "application/json"}
ARROW = {"content-type": ARROW_MEDIA_TYPE}
MiB = 2**20
#: Largest peak-memory rise of the server for the Arrow bomb, MiB (measured: 0; before: +1877).
BOMB_RISE_MIB = 100
#: Largest peak-memory rise for one / four concurrent maximal JSON bodies, MiB (measured after
#: the fix: +97..105 and +231..250; before: +661 and +1108).
ONE_JSON_RISE_MIB = 250
FOUR_JSON_RISE_MIB = 500


# -- helpers ----------------------------------------------------------------------------------


def _status_mib(pid: int, key: str) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1]) / 1024
    raise KeyError(key)


def _peak_rise_mib(pid: int, attack) -> float:
    """Rise of the process's peak resident memory over its current one while ``attack()``
    runs (the kernel's high-water mark, reset first: no sampling can miss the peak)."""
    base = _status_mib(pid, "VmRSS")
    with open(f"/proc/{pid}/clear_refs", "w") as f:
        f.write("5")
    attack()
    return _status_mib(pid, "VmHWM") - base


def arrow_stream(table: pa.Table, compression: str | None = None, batches=None) -> bytes:
    sink = io.BytesIO()
    options = pa.ipc.IpcWriteOptions(compression=compression)
    with pa.ipc.new_stream(sink, table.schema, options=options) as w:
        for b in batches if batches is not None else [table]:
            w.write(b)
    return sink.getvalue()


def _meta(seq="2", t0="2.0", t1="3.0"):
    return {"vehicle_id": "bus-1", "seq": seq, "t_start_s": t0, "t_end_s": t1}


def arrow_bomb(n_values: int) -> bytes:
    """A zstd Arrow batch of one channel holding ``n_values`` zeros. ``np.zeros`` pages are
    never touched, so building it costs the test little memory."""
    values = pa.ListArray.from_arrays(
        pa.array([0, n_values], type=pa.int32()), pa.array(np.zeros(n_values))
    )
    table = pa.table({"channel": pa.array(["angle.primary"]), "values": values})
    return arrow_stream(table.replace_schema_metadata(_meta()), "zstd")


def compressed(batch: Batch) -> bytes:
    """:func:`batch_to_arrow` with zstd buffers."""
    table = pa.ipc.open_stream(batch_to_arrow(batch)).read_all()
    return arrow_stream(table, "zstd")


def maximal_json_body(limit: int = 16 * MiB) -> bytes:
    """A batch-shaped JSON body of ``limit`` bytes at most, with as many numbers as fit."""
    head = (
        b'{"vehicle_id":"bus-1","seq":1,"t_start_s":0.0,"t_end_s":1.0,'
        b'"channels":{"angle.primary":{"values":['
    )
    tail = b"]}}}"
    n = (limit - len(head) - len(tail) + 1) // 2
    return head + b",".join([b"0"] * n) + tail


def post(url: str, tok, body: bytes, headers: dict, vehicle="bus-1", role="ingest"):
    return httpx.post(
        f"{url}/v1/vehicles/{vehicle}/batches",
        content=body,
        headers={**tok.h(role), **headers},
        timeout=120,
    )


def ws_url(base: str, vehicle="bus-1") -> str:
    return base.replace("http://", "ws://") + f"/v1/vehicles/{vehicle}/stream"


def renumbered(batch: Batch, seq: int) -> Batch:
    return Batch(batch.vehicle_id, seq, batch.t_start_s, batch.t_end_s, batch.blocks)


# -- 1. Arrow decompression bomb ----------------------------------------------------------------


@pytest.mark.slow  # a server with real timeouts / in a subprocess
def test_an_arrow_bomb_is_refused_before_it_is_decompressed(server_process):
    sp = server_process()
    tok = tokens_for(sp.data_dir)
    sp.start()
    # Warm the server's Arrow path (pyarrow, the zstd codec) with a good compressed batch.
    r = post(sp.url, tok, compressed(make_batch("bus-1", 0)), ARROW)
    assert r.status_code == 200 and r.json()["status"] == "accepted", r.text
    bomb = arrow_bomb(120_000_000)  # 960 MB of doubles
    assert len(bomb) < 64 * 1024
    answers = []
    rise = _peak_rise_mib(sp.proc.pid, lambda: answers.append(post(sp.url, tok, bomb, ARROW)))
    r = answers[0]
    assert r.status_code == 413, r.text
    assert r.json()["error"] == "too_large"
    assert "960000029 bytes" in r.json()["detail"] and "max_decoded_bytes" in r.json()["detail"]
    assert str(64 * MiB) in r.json()["detail"]
    print(f"arrow bomb: server peak memory rise {rise:.1f} MiB")
    assert rise < BOMB_RISE_MIB, f"server peak memory rose by {rise:.0f} MiB"
    v = httpx.get(f"{sp.url}/v1/vehicles/bus-1", headers=tok.h("read"), timeout=30).json()
    assert (v["n_batches"], v["last_seq"]) == (1, 0)


def test_an_arrow_body_is_one_schema_and_one_bounded_record_batch():
    b = make_batch("bus-1", 2, channels=["angle.primary"])
    table = pa.ipc.open_stream(batch_to_arrow(b)).read_all()
    rb = table.to_batches()[0]
    with pytest.raises(DataError, match="one schema and one record batch"):
        batch_from_arrow(arrow_stream(table, batches=[rb, rb]), LAYOUT)
    with pytest.raises(DataError, match="one schema and one record batch"):
        batch_from_arrow(arrow_stream(table, batches=[]), LAYOUT)
    coded = pa.table(
        {
            "channel": pa.array(["angle.primary"]).dictionary_encode(),
            "values": table.column("values"),
        }
    ).replace_schema_metadata(_meta())
    with pytest.raises(DataError, match="must be one schema and one record batch|must be string"):
        batch_from_arrow(arrow_stream(coded), LAYOUT)
    rows = pa.table(
        {
            "channel": pa.array([f"c{i}" for i in range(1001)]),
            "values": pa.array([[0.0]] * 1001, type=pa.list_(pa.float64())),
        }
    )
    with pytest.raises(DataError, match="at most 1000 rows"):
        batch_from_arrow(arrow_stream(rows.replace_schema_metadata(_meta())), LAYOUT)
    twice = pa.table(
        {
            "channel": pa.array(["angle.primary"] * 2),
            "values": pa.array([b.blocks["angle.primary"].values] * 2, type=pa.list_(pa.float64())),
        }
    )
    with pytest.raises(DataError, match="appears more than once"):
        batch_from_arrow(arrow_stream(twice.replace_schema_metadata(_meta())), LAYOUT)
    # A compressed batch within the limit decodes to exactly what was sent.
    back = batch_from_arrow(compressed(b), LAYOUT)
    np.testing.assert_array_equal(
        back.blocks["angle.primary"].values, b.blocks["angle.primary"].values
    )
    with pytest.raises(SizeLimitError, match="limit of 500 bytes"):  # 100 doubles and more
        batch_from_arrow(compressed(b), LAYOUT, max_decoded_bytes=500)


# -- 2. JSON memory amplification ---------------------------------------------------------------


@pytest.mark.slow  # a server with real timeouts / in a subprocess
def test_maximal_json_bodies_stay_within_a_memory_bound(server_process):
    """One and four concurrent 16 MiB bodies of 8.4 M numbers (refused after decoding: a
    batch of 1 s holds 100 samples of angle.primary): the server's peak memory rise stays
    under the bounds, with the default two decode slots."""
    sp = server_process()
    tok = tokens_for(sp.data_dir)
    sp.start()
    r = post(sp.url, tok, json.dumps(make_batch("bus-1", 0).to_dict()).encode(), JSON)
    assert r.status_code == 200, r.text
    body = maximal_json_body()
    assert len(body) <= 16 * MiB and body.count(b",") > 8_300_000

    def send(n: int) -> list:
        out: list = []
        threads = [
            threading.Thread(target=lambda: out.append(post(sp.url, tok, body, JSON)))
            for _ in range(n)
        ]
        for t in threads:
            t.start()
        for t in threads:
            t.join(600)
        return out

    answers: list = []
    one = _peak_rise_mib(sp.proc.pid, lambda: answers.extend(send(1)))
    four = _peak_rise_mib(sp.proc.pid, lambda: answers.extend(send(4)))
    assert len(answers) == 5
    for r in answers:
        assert r.status_code == 422 and r.json()["error"] == "invalid_input", r.text
        assert "expected 100 samples" in r.json()["detail"]
    print(f"maximal JSON: server peak memory rise {one:.0f} MiB for one, {four:.0f} MiB for four")
    assert one < ONE_JSON_RISE_MIB, f"one body raised the server's peak by {one:.0f} MiB"
    assert four < FOUR_JSON_RISE_MIB, f"four bodies raised the server's peak by {four:.0f} MiB"


def test_a_batch_that_finds_no_free_decode_slot_gets_503_with_retry_after(tmp_path):
    entered, release = threading.Event(), threading.Event()

    class HeldMonitor(VehicleMonitor):
        """Holds bus-1's first batch inside the monitor (and so its decode slot)."""

        def process(self, batch):
            if batch.vehicle_id == "bus-1" and batch.seq == 0:
                entered.set()
                release.wait(120)
            return super().process(batch)

    s = make_settings(tmp_path / "d", max_concurrent_decodes=1, decode_wait_s=0.3)
    with running_server(s, monitor_class=HeldMonitor) as (base, app, tok):
        first: list = []
        th = threading.Thread(
            target=lambda: first.append(
                post(base, tok, batch_to_arrow(make_batch("bus-1", 0)), ARROW)
            )
        )
        th.start()
        try:
            assert entered.wait(60)
            r = post(
                base, tok, batch_to_arrow(make_batch("bus-2", 0)), ARROW, "bus-2", "ingest_bus2"
            )
            assert r.status_code == 503 and r.headers["retry-after"] == "1", r.text
            assert r.json()["error"] == "unavailable"
            assert "max_concurrent_decodes" in r.json()["detail"]
            with websockets.sync.client.connect(
                ws_url(base, "bus-2"), additional_headers=tok.h("ingest_bus2")
            ) as ws:
                ws.send(batch_to_arrow(make_batch("bus-2", 0)))
                err = json.loads(ws.recv(timeout=30))
                assert (err["status"], err["retry_after_s"]) == (503, 1)
                release.set()
                th.join(60)
                ws.send(batch_to_arrow(make_batch("bus-2", 0)))  # the socket stayed open
                assert json.loads(ws.recv(timeout=60))["status"] == "accepted"
        finally:
            release.set()
            th.join(60)
        assert first[0].status_code == 200
        assert app.state.store.vehicle("bus-2").n_batches == 1


# -- 3. sequence numbers ------------------------------------------------------------------------


def test_both_codecs_hold_seq_to_the_same_bound(live_server):
    base, app, tok = live_server
    before = fingerprint(app, "bus-1")
    good = make_batch("bus-1", 0)
    for seq in (MAX_SEQ + 1, 2**63 - 1, 2**63, 10**31):
        d = good.to_dict()
        d["seq"] = seq
        r = post(base, tok, json.dumps(d).encode(), JSON)
        assert r.status_code == 422 and r.json()["error"] == "validation_error", r.text
        assert r.json()["detail"].startswith("body.seq:")
        assert str(MAX_SEQ) in r.json()["detail"]
        r = post(base, tok, batch_to_arrow(renumbered(good, seq)), ARROW)
        assert r.status_code == 422 and r.json()["error"] == "invalid_input", r.text
        assert f"[0, {MAX_SEQ}]" in r.json()["detail"]
    table = pa.ipc.open_stream(batch_to_arrow(good)).read_all()
    for text in ("1e31", "-1", " 7", "1_000", "0x10", ""):
        meta = {**_meta(seq=text, t0="0.0", t1="1.0")}
        r = post(base, tok, arrow_stream(table.replace_schema_metadata(meta)), ARROW)
        assert r.status_code == 422, r.text
        assert "'seq' must be a decimal integer" in r.json()["detail"]
    assert fingerprint(app, "bus-1") == before
    assert validate(renumbered(good, MAX_SEQ), LAYOUT).seq == MAX_SEQ


def test_a_forward_jump_past_max_seq_jump_is_refused_and_stores_nothing(tmp_path):
    with running_server(make_settings(tmp_path / "d", max_seq_jump=10)) as (base, app, tok):
        assert post(base, tok, batch_to_arrow(make_batch("bus-1", 0)), ARROW).status_code == 200
        before = fingerprint(app, "bus-1")
        for body, headers in (
            (batch_to_arrow(make_batch("bus-1", 11)), ARROW),
            (json.dumps(make_batch("bus-1", 11).to_dict()).encode(), JSON),
        ):
            r = post(base, tok, body, headers)
            assert r.status_code == 409 and r.json()["error"] == "conflict", r.text
            assert "lies 11 past the last accepted seq 0" in r.json()["detail"]
            assert "max_seq_jump (10)" in r.json()["detail"]
        assert fingerprint(app, "bus-1") == before
        r = post(base, tok, batch_to_arrow(make_batch("bus-1", 10)), ARROW)
        assert r.status_code == 200 and r.json()["gap"]["first_seq"] == 1, r.text
        assert r.json()["gap"]["last_seq"] == 9


def test_a_maintainer_resync_lets_a_vehicle_continue_after_a_far_future_seq(tmp_path):
    # The state of the issue: a permissive max_seq_jump lets a corrupted seq in.
    with running_server(make_settings(tmp_path / "d", max_seq_jump=MAX_SEQ)) as (base, app, tok):
        for seq in range(3):
            assert post(base, tok, batch_to_arrow(make_batch("bus-1", seq)), ARROW).is_success
        wrong = renumbered(make_batch("bus-1", 3), MAX_SEQ)  # batch 3 with a corrupted seq
        r = post(base, tok, batch_to_arrow(wrong), ARROW)
        assert r.json()["gap"] == {
            "first_seq": 3,
            "last_seq": MAX_SEQ - 1,
            "after_t_end_s": 3.0,
            "before_t_start_s": 3.0,
        }
        nxt = renumbered(make_batch("bus-1", 4), 4)
        r = post(base, tok, batch_to_arrow(nxt), ARROW)
        assert r.status_code == 409 and "recorded gap" in r.json()["detail"]

        url = f"{base}/v1/vehicles/bus-1/resync"
        body = {"next_seq": 3, "reason": "gateway sent a corrupted seq"}
        for role in ("ingest", "read"):
            assert httpx.post(url, json=body, headers=tok.h(role)).status_code == 403
        r = httpx.post(url, json={"next_seq": 3}, headers=tok.h("maintain"))
        assert r.status_code == 422 and "reason" in r.json()["detail"]
        r = httpx.post(
            url, json={"next_seq": MAX_SEQ + 1, "reason": "x"}, headers=tok.h("maintain")
        )
        assert r.status_code == 422
        r = httpx.post(url, json=body, headers=tok.h("maintain"), timeout=60)
        assert r.status_code == 200, r.text
        rec = r.json()
        assert (rec["who"], rec["reason"], rec["previous_last_seq"], rec["last_seq"]) == (
            "alice",
            body["reason"],
            MAX_SEQ,
            2,
        )
        assert [b["seq"] for b in rec["moved_batches"]] == [MAX_SEQ]
        assert [(g["first_seq"], g["last_seq"]) for g in rec["closed_gaps"]] == [(3, MAX_SEQ - 1)]
        assert rec["gap"] is None
        v = httpx.get(f"{base}/v1/vehicles/bus-1", headers=tok.h("read")).json()
        assert (v["last_seq"], v["n_gaps"], v["n_missing_batches"]) == (2, 0, 0)
        assert v["n_batches"] == 4  # the moved batch's data went through the monitor

        # The sender's numbering goes on at 3; its time follows the batch processed last.
        for seq in (3, 4):
            r = post(
                base, tok, batch_to_arrow(renumbered(make_batch("bus-1", seq + 1), seq)), ARROW
            )
            assert r.status_code == 200 and r.json()["status"] == "accepted", r.text
            assert r.json()["gap"] is None
        listing = httpx.get(f"{base}/v1/vehicles/bus-1/batches", headers=tok.h("read")).json()
        assert [b["seq"] for b in listing["batches"]] == [0, 1, 2, 3, 4]
        assert listing["gaps"] == []
        log = httpx.get(f"{base}/v1/vehicles/bus-1/resyncs", headers=tok.h("read")).json()
        assert [(x["who"], x["next_seq"]) for x in log["resyncs"]] == [("alice", 3)]
        assert log["resyncs"][0]["moved_batches"][0]["t_start_s"] == 3.0
        live = app.state.fleet.slot("bus-1").monitor
        from articulation.checkpoint import dumps

        assert app.state.store.checkpoint("bus-1") == dumps(live.state_dict())


def test_resync_offline_waits_for_the_service_to_stop(tmp_path):
    s = make_settings(tmp_path / "d")
    with running_server(s) as (base, app, tok):
        for seq in (0, 1, 5):
            assert post(base, tok, batch_to_arrow(make_batch("bus-1", seq)), ARROW).is_success
        with pytest.raises(StateError, match="POST /v1/vehicles/bus-1/resync"):
            resync_offline(s.data_dir, "bus-1", 2, who="cli", reason="client restarted")
    rec = resync_offline(s.data_dir, "bus-1", 3, who="cli", reason="client restarted")
    assert (rec.previous_last_seq, rec.last_seq) == (5, 2)
    assert [b.seq for b in rec.moved_batches] == [5]
    assert rec.gap is not None and (rec.gap.first_seq, rec.gap.last_seq) == (2, 2)
    with pytest.raises(DataError, match="reason"):
        resync_offline(s.data_dir, "bus-1", 3, who="cli", reason=" ")
    store = Store(s.db_path, synchronous="NORMAL")
    try:  # the vehicle goes on at 3, after the last batch processed (5, ending at 6 s)
        out = Fleet(store, LAYOUT).ingest("bus-1", renumbered(make_batch("bus-1", 6), 3))
        assert (out.status, out.gap) == ("accepted", None)
        assert [(g.first_seq, g.last_seq) for g in store.gaps("bus-1")] == [(2, 2)]
        assert store.resyncs("bus-1")[0].who == "cli"
    finally:
        store.close()


# -- 4. a revoked token on an open WebSocket ----------------------------------------------------


def test_a_revoked_token_is_cut_off_on_an_open_websocket(live_server):
    base, app, tok = live_server
    with websockets.sync.client.connect(
        ws_url(base), additional_headers=tok.h("ingest"), max_size=2**25
    ) as ws:
        ws.send(batch_to_arrow(make_batch("bus-1", 0)))
        assert json.loads(ws.recv(timeout=30))["status"] == "accepted"
        assert app.state.store.revoke_token("ingest-bus-1")
        ws.send(batch_to_arrow(make_batch("bus-1", 1)))
        with pytest.raises(websockets.exceptions.ConnectionClosedError) as exc:
            ws.recv(timeout=30)
    assert exc.value.rcvd.code == 1008
    assert "token no longer valid" in exc.value.rcvd.reason
    assert app.state.store.vehicle("bus-1").last_seq == 0


# -- 5. garbage: never a 500 --------------------------------------------------------------------

_SMALL = make_batch("bus-1", 2, channels=["angle.primary", "vehicle.speed", "angle.alignment"])
_VALID = batch_to_arrow(_SMALL)
_VALID_ZSTD = compressed(_SMALL)


def _flipped(data: bytes, flips) -> bytes:
    out = bytearray(data)
    for pos, bit in flips:
        out[pos % len(out)] ^= 1 << bit
    return bytes(out)


def _garbage():
    """Random bytes, truncations, bit flips and byte overwrites of valid Arrow batches."""
    valid = st.sampled_from([_VALID, _VALID_ZSTD])
    flips = st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 7)), min_size=1, max_size=4)
    return st.one_of(
        st.binary(max_size=600),
        st.tuples(valid, st.floats(0, 1, exclude_max=True)).map(
            lambda vf: vf[0][: int(vf[1] * len(vf[0]))]
        ),
        st.tuples(valid, flips).map(lambda vf: _flipped(*vf)),
        st.tuples(valid, st.integers(0, 10**6), st.binary(min_size=1, max_size=8)).map(
            lambda v: v[0][: v[1] % len(v[0])] + v[2] + v[0][v[1] % len(v[0]) + len(v[2]) :]
        ),
    )


@settings(max_examples=400, deadline=None)
@given(_garbage())
def test_the_arrow_decoder_refuses_garbage_with_a_data_error(data):
    try:
        batch = batch_from_arrow(data, LAYOUT)
    except DataError as exc:
        assert str(exc)
    else:  # a flip inside a sample value may still leave a valid batch
        assert validate(batch, LAYOUT) is not None


@functools.cache
def _bad_arrow_bodies() -> dict[str, bytes]:
    rng = random.Random(12)
    table = pa.ipc.open_stream(_VALID).read_all()
    out = {f"cut_{n}": _VALID[:n] for n in (0, 7, 8, 100, 400, len(_VALID) // 2, len(_VALID) - 1)}
    out.update({f"zstd_cut_{n}": _VALID_ZSTD[:n] for n in (300, len(_VALID_ZSTD) - 9)})
    out.update({f"random_{i}": rng.randbytes(rng.randrange(1, 2000)) for i in range(4)})
    out.update(
        {
            f"flip_{i}": _flipped(
                _VALID, [(rng.randrange(len(_VALID)), rng.randrange(8)) for _ in range(3)]
            )
            for i in range(8)
        }
    )
    out["seq_1e31"] = arrow_stream(table.replace_schema_metadata(_meta(seq="1e31")))
    out["seq_2_63"] = arrow_stream(table.replace_schema_metadata(_meta(seq=str(2**63))))
    out["t_not_a_number"] = arrow_stream(table.replace_schema_metadata(_meta(t0="soon")))
    out["two_batches"] = arrow_stream(table, batches=table.to_batches() * 2)
    out["bomb"] = arrow_bomb(20_000_000)
    return out


def test_malformed_arrow_over_http_is_a_4xx_naming_the_problem(live_server):
    base, app, tok = live_server
    wrong = {}
    for name, body in sorted(_bad_arrow_bodies().items()):
        r = post(base, tok, body, ARROW)
        if r.status_code == 200 and name.startswith("flip_"):
            continue  # a flip inside a sample value leaves a valid batch
        err = r.json()
        if not (
            400 <= r.status_code < 500
            and r.status_code != 404
            and len(err["detail"]) > 10
            and err["error"] in ("invalid_input", "too_large", "validation_error", "conflict")
        ):
            wrong[name] = (r.status_code, err)
    assert wrong == {}
    assert app.state.store.totals()["batches"] <= sum(
        n.startswith("flip_") for n in _bad_arrow_bodies()
    )


def test_the_websocket_answers_garbage_and_stays_open(live_server):
    base, app, tok = live_server
    with websockets.sync.client.connect(
        ws_url(base), additional_headers=tok.h("ingest"), max_size=2**25
    ) as ws:

        @settings(max_examples=60, deadline=None)
        @given(st.one_of(_garbage(), st.text(max_size=300)))
        def answers_and_stays_open(message):
            ws.send(message)
            err = json.loads(ws.recv(timeout=30))
            if err.get("status") in ("accepted", "duplicate"):  # a valid batch after all
                return
            assert 400 <= err["status"] < 500, err
            assert err["error"] and err["detail"]

        answers_and_stays_open()
        for text in (_bad_arrow_bodies()["seq_1e31"], _bad_arrow_bodies()["cut_100"]):
            ws.send(text)
            assert json.loads(ws.recv(timeout=30))["status"] == 422
        # Far past anything a bit flip of the valid batch (seq 2, [2, 3) s) can have let in.
        ws.send(batch_to_arrow(make_batch("bus-1", 10_000)))
        ack = json.loads(ws.recv(timeout=30))
        assert (ack["status"], ack["seq"]) == ("accepted", 10_000)


# -- the strict JSON decoder equals pydantic's --------------------------------------------------

_BASE_JSON = json.dumps(
    {
        "vehicle_id": "bus-1",
        "seq": 1,
        "t_start_s": 1.0,
        "t_end_s": 1.02,
        "channels": {
            "angle.primary": {"values": [0.5, -1.25], "valid": [True, False]},
            "angle.alignment": {"values": [1.01]},
            "vehicle.speed": {"values": [3.0]},
        },
    }
)
_TOKENS = [
    '"',
    "[",
    "]",
    "{",
    "}",
    ",",
    ":",
    "1",
    "0",
    ".",
    "e",
    "-",
    "true",
    "NaN",
    " ",
    "\\",
    "null",
    '"x"',
    "1e400",
    "\n",
    "[]",
    "é",
]


def _reference(body: bytes):
    """The decoding before issue 12: pydantic over the whole body, then validate."""
    m = BatchIn.model_validate_json(body)
    blocks = {
        c: Block(
            np.asarray(b.values, dtype=float),
            None if b.valid is None else np.asarray(b.valid, dtype=bool),
        )
        for c, b in m.channels.items()
    }
    return validate(Batch(m.vehicle_id, m.seq, m.t_start_s, m.t_end_s, blocks), LAYOUT)


def _outcome(decode, body: bytes):
    try:
        b = decode(body)
    except pydantic.ValidationError as exc:
        return "invalid", [(e["type"], e["loc"], e["msg"]) for e in exc.errors()]
    except DataError as exc:
        return "refused", str(exc)
    return "ok", {
        c: (v.values.tolist(), None if v.valid is None else v.valid.tolist())
        for c, v in b.blocks.items()
    }


def _position(msg: str) -> str:
    m = re.search(r"line \d+ column \d+", msg)
    return m.group() if m else msg


@settings(max_examples=600, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(0, 10**6), st.integers(0, 2), st.sampled_from(_TOKENS)),
        min_size=0,
        max_size=3,
    )
)
def test_the_json_decoder_says_what_pydantic_says(edits):
    """Random edits of a good body: the chunked decoder accepts the same bodies with the same
    values, and refuses the others with pydantic's first error (or, where pydantic lists
    several, one of them; a syntax error at the same place). Duplicate keys, which pydantic
    resolves silently, are refused."""
    text = _BASE_JSON
    for pos, op, tok in edits:
        p = pos % (len(text) + 1)
        text = (
            text[:p] + tok + text[p:],
            text[:p] + text[p + 2 :],
            text[:p] + tok + text[p + 1 :],
        )[op]
    body = text.encode()
    ours = _outcome(lambda b: decode_json(b, LAYOUT), body)
    ref = _outcome(_reference, body)
    if ours[0] == "refused" and "duplicate key" in ours[1]:
        return
    assert ours[0] == ref[0], (text, ours, ref)
    if ours[0] != "invalid":
        assert ours == ref, (text, ours, ref)
        return
    first, want = ours[1][0], ref[1][0]
    if first[0] == want[0] == "json_invalid":
        assert _position(first[2]) == _position(want[2]), (text, ours, ref)
    elif first != want:
        assert len(ref[1]) > 1 and first in ref[1], (text, ours, ref)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=1, max_size=300),
    st.sampled_from([", ", ",", ",\n  ", " ,\r\n"]),
    st.integers(1, 64),
)
def test_the_json_decoder_keeps_every_double_exactly(values, sep, chunk):
    """Any finite doubles, any JSON whitespace, chunks of any size: the same values as
    pydantic's parse, bit for bit."""
    k = len(values)
    d = {
        "vehicle_id": "bus-1",
        "seq": 1,
        "t_start_s": 0.0,
        "t_end_s": k / 100.0,
        "channels": {"angle.primary": {"values": "@"}},
    }
    body = json.dumps(d).replace('"@"', "[" + sep.join(repr(v) for v in values) + "]").encode()
    got = decode_json(body, LAYOUT, chunk_bytes=chunk).blocks["angle.primary"].values
    want = np.asarray(BatchIn.model_validate_json(body).channels["angle.primary"].values)
    assert got.tobytes() == want.tobytes()


@pytest.mark.parametrize("chunk", [0, -1, 1.5])
def test_a_json_chunk_size_that_is_not_a_positive_int_is_refused(chunk):
    with pytest.raises(ParameterError, match=f"chunk_bytes must be an int >= 1, was {chunk}"):
        decode_json(_BASE_JSON, LAYOUT, chunk_bytes=chunk)


def test_the_json_decoder_refuses_too_many_samples_too_many_tokens_and_duplicate_keys():
    body = maximal_json_body(1 * MiB)
    with pytest.raises(SizeLimitError, match="limit of 1048576 bytes"):
        decode_json(body, LAYOUT, max_decoded_bytes=MiB)
    keys = ",".join(f'"k{i}": 1' for i in range(70_000))
    with pytest.raises(DataError, match="at most 65536"):
        decode_json(("{" + keys + "}").encode(), LAYOUT)
    dup = _BASE_JSON.replace('"seq": 1,', '"seq": 1, "seq": 2,').encode()
    with pytest.raises(DataError, match="duplicate key 'seq'"):
        decode_json(dup, LAYOUT)


# -- 11. WebSocket refusals are close code 1008 with a reason ----------------------------------


@pytest.mark.parametrize(
    "who, reason",
    [
        ("none", "missing or invalid bearer token"),
        ("wrong", "missing or invalid bearer token"),
        ("read", "role 'read'"),
        ("other_vehicle", "may not send for vehicle 'bus-1'"),
        ("unknown_vehicle", "unknown vehicle 'bus-9'"),
    ],
)
def test_a_refused_websocket_sees_1008_and_the_reason(live_server, who, reason):
    base, app, tok = live_server
    vehicle = "bus-9" if who == "unknown_vehicle" else "bus-1"
    headers = {
        "none": {},
        "wrong": {"Authorization": "Bearer art_" + "x" * 43},
        "read": tok.h("read"),
        "other_vehicle": tok.h("ingest_bus2"),
        "unknown_vehicle": {
            "Authorization": "Bearer " + create_token(app.state.store, "ingest", "gw-9", ["bus-9"])
        },
    }[who]
    with websockets.sync.client.connect(ws_url(base, vehicle), additional_headers=headers) as ws:
        with pytest.raises(websockets.exceptions.ConnectionClosedError) as exc:
            ws.recv(timeout=30)
    assert exc.value.rcvd.code == 1008
    assert reason in exc.value.rcvd.reason
    assert app.state.store.totals()["batches"] == 0
