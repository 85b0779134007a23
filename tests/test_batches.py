"""The ingest batch contract: grid tiling, validation of every bad-input class, encodings."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from articulation.batches import (
    Batch,
    Block,
    batch_from_arrow,
    batch_from_dict,
    batch_to_arrow,
    concatenate,
    grid_range,
    is_seq,
    is_vehicle_id,
    validate,
)
from articulation.errors import DataError
from articulation.layout import default_layout

LAYOUT = default_layout()
RATES = sorted({c.rate_hz for c in LAYOUT.channels if c.rate_hz})


def make_batch(
    t0,
    t1,
    seq=0,
    channels=(
        "angle.primary",
        "pressure.left.chamber1",
        "temp.imu_front",
        "acc.bumper_left.rear.x",
    ),
):
    blocks = {}
    for cid in channels:
        ch = LAYOUT.channel(cid)
        k0, k1 = grid_range(t0, t1, ch.rate_hz)
        blocks[cid] = Block(np.sin(np.arange(k0, k1) * 0.01))
    blocks["angle.alignment"] = Block(np.array([t for t in (1.25, 3.5) if t0 <= t < t1]))
    return validate(Batch("bus-1", seq, t0, t1, blocks), LAYOUT)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(0.001, 7.999), min_size=1, max_size=6, unique=True), st.sampled_from(RATES)
)
def test_batches_tile_every_grid_without_gap_or_overlap(cuts, rate):
    edges = [0.0, *sorted(cuts), 8.0]
    ks = [grid_range(a, b, rate) for a, b in zip(edges, edges[1:], strict=False)]
    assert ks[0][0] == 0 and ks[-1][1] == math.ceil(8.0 * rate - 1e-9)
    for (_, k1), (k0, _) in zip(ks, ks[1:], strict=False):
        assert k1 == k0


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(0.01, 3.99), min_size=1, max_size=4, unique=True))
def test_split_batches_concatenate_to_the_whole(cuts):
    edges = [0.0, *sorted(cuts), 4.0]
    whole = make_batch(0.0, 4.0)
    parts = [make_batch(a, b, i) for i, (a, b) in enumerate(zip(edges, edges[1:], strict=False))]
    joined = concatenate(parts, LAYOUT)
    for cid, block in whole.blocks.items():
        np.testing.assert_array_equal(joined.blocks[cid].values, block.values)


def test_json_and_arrow_round_trips_keep_times_values_and_masks():
    b = make_batch(0.5, 2.5, seq=7)
    blocks = dict(b.blocks)
    blocks["angle.primary"] = Block(
        blocks["angle.primary"].values, np.arange(blocks["angle.primary"].values.size) % 3 != 0
    )
    b = validate(Batch(b.vehicle_id, b.seq, b.t_start_s, b.t_end_s, blocks), LAYOUT)
    for back in (batch_from_dict(b.to_dict()), batch_from_arrow(batch_to_arrow(b))):
        assert (back.vehicle_id, back.seq, back.t_start_s, back.t_end_s) == (
            b.vehicle_id,
            b.seq,
            b.t_start_s,
            b.t_end_s,
        )
        for cid, block in b.blocks.items():
            np.testing.assert_array_equal(back.blocks[cid].values, block.values)
            assert (back.blocks[cid].valid is None) == (block.valid is None)
        np.testing.assert_array_equal(
            back.blocks["angle.primary"].valid, blocks["angle.primary"].valid
        )


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d.update(vehicle_id="no spaces allowed"), "vehicle_id"),
        (lambda d: d.update(seq=-1), "seq"),
        (lambda d: d.update(t_end_s=0.1), "backwards"),
        (lambda d: d["channels"].update({"acc.nowhere.x": {"values": [1.0]}}), "unknown channel"),
        (lambda d: d["channels"]["angle.primary"]["values"].append(0.0), "expected 200 samples"),
        (
            lambda d: d["channels"]["angle.primary"]["values"].__setitem__(3, float("nan")),
            "not finite",
        ),
        (lambda d: d["channels"]["angle.alignment"].update(values=[3.5, 1.25]), "increasing"),
        (lambda d: d["channels"]["angle.alignment"].update(values=[9.0]), "lie in"),
        (lambda d: d["channels"]["angle.primary"].update(valid=[True]), "valid"),
        (lambda d: d["channels"]["angle.primary"].update(values="abc"), "numbers"),
        (lambda d: d.pop("seq"), "'seq' is missing"),
        (lambda d: d.update(t_end_s=1000.0), "at most"),
    ],
)
def test_every_bad_input_class_is_named(mutate, message):
    d = make_batch(0.5, 2.5).to_dict()
    mutate(d)
    with pytest.raises(DataError, match=message):
        batch_from_dict(d, LAYOUT)


def test_a_trailing_newline_is_no_vehicle_id_and_no_seq_as_in_json_schema():
    # Python's re lets "$" match before a final newline; pydantic (the JSON body, the path
    # parameters) does not, and the rule must answer the same in every layer.
    assert is_vehicle_id("bus-1") and not is_vehicle_id("bus-1\n") and not is_vehicle_id(7)
    d = make_batch(0.5, 2.5).to_dict()
    d["vehicle_id"] = "bus-1\n"
    with pytest.raises(DataError, match="vehicle_id must match"):
        batch_from_dict(d, LAYOUT)
    import pyarrow as pa

    table = pa.ipc.open_stream(batch_to_arrow(make_batch(0.5, 2.5, seq=7))).read_all()
    sink = pa.BufferOutputStream()
    table = table.replace_schema_metadata({**table.schema.metadata, b"seq": b"7\n"})
    with pa.ipc.new_stream(sink, table.schema) as writer:
        writer.write_table(table)
    with pytest.raises(DataError, match="'seq' must be a decimal integer"):
        batch_from_arrow(sink.getvalue().to_pybytes(), LAYOUT)


def test_a_seq_is_an_integer_in_zero_to_max_seq():
    assert is_seq(0) and is_seq(np.int64(5)) and is_seq(2**53 - 1)
    assert not any(is_seq(v) for v in (-1, 2**53, True, 1.0, "1", None))


def test_malformed_arrow_is_a_data_error():
    with pytest.raises(DataError, match="Arrow"):
        batch_from_arrow(b"not arrow at all", LAYOUT)
